"""The settings contract at the Python-Rust boundary: settings are read once by the core
into its typed structs, every error carries its location as data (``.loc``) and its class
follows who is at fault, and every shared name and number comes from ``_core``."""

from __future__ import annotations

import math
import pickle

import gymnasium as gym
import numpy as np
import pytest
from _uam import ENV_IDS

from uam_gym import ConfigError, _core

RES, GAINS, _DIRECT = ENV_IDS


@pytest.mark.parametrize(
    ("kwargs", "loc"),
    [
        # A wrong type deep in a scenario dict.
        ({"scenario": {"controller": {"t_a": "x"}}}, ("controller", "t_a")),
        # An unknown nested key.
        ({"scenario": {"disturbance": {"gusts": {"rate": 1}}}}, ("disturbance", "gusts", "rate")),
        # A NaN in a nested list (numpy arrays are read as lists).
        (
            {"scenario": {"initial": {"xi_dot": np.array([0, 0, 0, 0, 0, 0, 0, math.nan])}}},
            ("initial", "xi_dot", 7),
        ),
        # Two indices deep.
        (
            {"disturbance": {"multisine": {"amplitude": [[0, 1]] * 7 + [[0, math.inf]]}}},
            ("disturbance", "multisine", "amplitude", 7, 1),
        ),
        # A keyword routed into the scenario reports where it landed.
        ({"estimator": "kfr"}, ("estimator", "kind")),
        ({"scenario": {"seed": -1}}, ("seed",)),
        ({"reward_weights": {"eps1": -1}}, ("reward_weights", "eps1")),
    ],
)
def test_settings_errors_are_config_errors_with_their_loc(kwargs, loc):
    with pytest.raises(ConfigError) as err:
        gym.make(RES, **kwargs)
    assert err.value.loc == loc
    # One text form: keys dotted, consecutive indices in one bracket.
    keys = [p for p in loc if isinstance(p, str)]
    assert err.value.field.startswith(".".join(keys[:1]))
    assert str(err.value).startswith(err.value.field)
    if len(loc) == 5:
        assert err.value.field == "disturbance.multisine.amplitude[7, 1]"


def test_a_negative_seed_names_the_field_and_range():
    with pytest.raises(ConfigError, match=r"^seed: got -1: allowed an integer in \[0, 2\^64 - 1\]"):
        _core.Scenario({"seed": -1})


def test_bad_actions_are_plain_value_errors_with_their_loc():
    env = gym.make(RES).unwrapped
    env.reset(seed=0)
    a = np.zeros(8)
    a[5] = math.nan
    with pytest.raises(ValueError) as err:
        env.step(a)
    assert not isinstance(err.value, ConfigError)
    assert err.value.loc == ("action", 5)
    assert err.value.field == "action[5]"
    venv = gym.make_vec(RES, 3, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    acts = np.zeros((3, 8))
    acts[2, 5] = math.inf
    with pytest.raises(ValueError) as err:
        venv.step(acts)
    assert not isinstance(err.value, ConfigError)
    assert err.value.loc == ("actions", 2, 5)
    assert str(err.value).startswith("actions[2, 5] = inf is not finite")


def test_a_partial_scenario_merges_onto_the_preset_its_name_selects():
    randomized = _core.Scenario("randomized").to_dict()
    sc = _core.Scenario({"name": "randomized", "sim": {"duration": 5.0}}).to_dict()
    assert sc["sim"]["duration"] == 5.0
    assert sc["disturbance"] == randomized["disturbance"]
    assert sc["initial"] == randomized["initial"]
    # No name: the paper's preset.
    sc = _core.Scenario({"sim": {"duration": 5.0}}).to_dict()
    assert sc["disturbance"] == {"paper": True}
    # Nested tables merge key by key; None switches a family off.
    sc = _core.Scenario(
        {"name": "randomized", "disturbance": {"gusts": {"rate_hz": 0.5}, "noise": None}}
    ).to_dict()
    assert sc["disturbance"]["gusts"] == {**randomized["disturbance"]["gusts"], "rate_hz": 0.5}
    assert "noise" not in sc["disturbance"]


def test_a_scenario_is_validated_once_by_construction():
    # `_core.Scenario` is validated when it is built and cannot be changed afterwards (it is
    # frozen; `to_dict` returns a copy). Environments, batches and runs take it as is: the
    # Rust types (`ValidScenario`) give them no way to hold an unchecked one, and no path
    # behind them validates again. So an invalid scenario fails here, once ...
    with pytest.raises(ConfigError):
        _core.Scenario({"sim": {"dt": -1}})
    sc = _core.Scenario("paper")
    d = sc.to_dict()
    d["sim"]["dt"] = -1.0  # ... and editing the copy does not reach the object.
    env = _core.AgentEnv({"mode": "residual"}, sc)
    assert env.scenario() == sc
    assert env.scenario().to_dict()["sim"]["dt"] == 1e-3
    with pytest.raises(AttributeError):
        sc.name = "other"  # type: ignore[misc]
    # It pickles by value (and is validated again on the way back, a new construction).
    assert pickle.loads(pickle.dumps(sc)) == sc


def test_names_and_numbers_come_from_the_core():
    layout = _core.OBS_LAYOUT
    assert list(layout) == ["eps1", "eps2", "d_hat", "time_to_go", "progress", "phases"]
    stops = [0] + [stop for _, stop in layout.values()]
    assert [start for start, _ in layout.values()] == stops[:-1]
    assert stops[-1] == _core.OBS_DIM
    env = gym.make(GAINS, scenario="paper").unwrapped
    obs, _ = env.reset(seed=0)
    t2g = layout["time_to_go"][0]
    assert obs[t2g] == 1.0  # t = t_0
    assert env._core.episode_steps == _core.EPISODE_STEPS == round(40.0 / 0.01)
    assert _core.ESTIMATORS[0] == "kfri" and "oracle" in _core.ESTIMATORS
    assert _core.POST_TA == ["hold", "literal"]
    assert _core.PRESETS == ["paper", "randomized", "delayed", "limited", "actuated", "realistic",
                             "underactuated", "hard"]
    assert _core.PAPER_GAINS["rho_1"] == 3.5 and _core.PAPER_GAINS["t_a"] == 3.0
    assert _core.PAPER_BODIES["m_u"] == 1.5


def test_metrics_use_none_for_missing_figures_never_nan():
    # A run that ends before t_a has no steady state.
    m = _core.run_scenario({"sim": {"duration": 1.0}})
    assert set(m["steady_state_rmse"].values()) == {None}
    for v in m.values():
        vals = v.values() if isinstance(v, dict) else [v]
        assert not any(isinstance(x, float) and math.isnan(x) for x in vals)


@pytest.mark.parametrize("corner", [(a, b, c) for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)])
def test_the_gain_box_corners_survive_the_paper_scenario(corner):
    # The default gain box is bounded by what the controller survives (K-FRI, the default
    # estimator): each corner held for the whole 40-s paper episode runs to the end.
    env = _core.AgentEnv({"mode": "gains"}, "paper")
    env.reset(0)
    a = np.array(corner, float)
    for _ in range(env.episode_steps):
        _, _, terminated, truncated, info = env.step(a)
        assert not terminated, (corner, env.t, info.get("terminated_reason"))
        if truncated:
            break
    assert truncated and env.t == pytest.approx(40.0)
