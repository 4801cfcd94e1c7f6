"""The graded suite (README, "The suite"): every level is a preset of the core that both
environments, ``make_vec`` and the CLI accept by name, runs seeded and bit-identically, and
carries the settings the README's table states."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
from _uam import ENV_IDS, actions

from uam_gym import _core, cli
from uam_gym._config import SCENARIOS

LEVELS = ("actuated", "realistic", "underactuated", "hard")


def preset(name: str) -> dict:
    return json.loads(_core.default_scenario(name))


def test_the_suite_levels_are_presets_everywhere():
    assert tuple(_core.PRESETS) == SCENARIOS == cli.SCENARIOS
    assert _core.PRESETS[:2] == ["paper", "randomized"]
    assert set(LEVELS) <= set(_core.PRESETS)


@pytest.mark.parametrize("level", LEVELS)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_every_level_runs_in_both_envs_seeded(env_id, level):
    dim = gym.make(env_id, scenario=level).action_space.shape[0]
    acts = actions(env_id, 30, 1, seed=1, act_dim=dim)[:, 0]
    runs = []
    for _ in range(2):
        env = gym.make(env_id, scenario=level)
        obs, _ = env.reset(seed=11)
        seq = [np.append(obs, 0.0)]
        for a in acts:
            obs, r, term, trunc, _ = env.step(a)
            seq.append(np.append(obs, r))
            if term or trunc:
                break
        runs.append(np.array(seq))
        assert env.unwrapped.scenario()["name"] == level
    np.testing.assert_array_equal(runs[0], runs[1])


@pytest.mark.parametrize("level", LEVELS)
def test_make_vec_takes_every_level_as_single_envs_seeded_s_plus_k(level):
    env_id = ENV_IDS[0]
    venv = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point",
                        scenario=level)
    obs, _ = venv.reset(seed=5)
    acts = actions(env_id, 5, 2, seed=2)
    vec = [venv.step(a)[0] for a in acts]
    for k in range(2):
        env = gym.make(env_id, scenario=level)
        o, _ = env.reset(seed=5 + k)
        np.testing.assert_array_equal(o, obs[k])
        for t, a in enumerate(acts):
            o = env.step(a[k])[0]
            np.testing.assert_array_equal(o, vec[t][k])


def test_the_levels_carry_the_tables_settings():
    rnd, real = preset("randomized"), preset("realistic")
    act, under, hard = preset("actuated"), preset("underactuated"), preset("hard")
    assert real["actuation"]["model"] == "hexarotor"
    assert under["actuation"]["model"] == "quadrotor"
    assert act["actuation"]["model"] == "hexarotor"
    assert real["actuation"]["motor_time_constant_s"] == 0.03
    assert act["actuation"]["motor_time_constant_s"] == 0.01
    assert real["actuation"]["servo_time_constant_s"] == 0.02
    assert real["sensing"]["latency_s"] == 0.01 and act["sensing"]["latency_s"] == 0.0
    # Thrust-to-weight about 2 on both vehicles (paper bodies, 2.2 kg).
    w = sum(real["model"][k] for k in ("m_u", "m_1", "m_2")) * real["model"]["g"]
    hexa = 6 * real["actuation"]["thrust_max_n"] * np.cos(np.radians(20.0)) / w
    quad = 4 * under["actuation"]["thrust_max_n"] / w
    assert 1.9 < hexa < 2.3 and 1.9 < quad < 2.3
    # The start: on the reference, with the randomised offsets.
    assert real["initial"]["xi"][6:] == [1.0, -0.5]
    assert real["initial"]["xi_offset"] == rnd["initial"]["xi_offset"]
    # The randomised families, stronger gusts on the hard level.
    for fam in ("multisine", "gusts", "noise", "mismatch"):
        assert real["disturbance"][fam] == rnd["disturbance"][fam]
    g, g0 = hard["disturbance"]["gusts"], rnd["disturbance"]["gusts"]
    assert g["rate_hz"] == pytest.approx(3 * g0["rate_hz"])
    assert g["magnitude"] == [[3 * lo, 3 * hi] for lo, hi in g0["magnitude"]]


@pytest.mark.parametrize("level", LEVELS)
def test_a_partial_dict_merges_onto_the_level(level):
    sc = _core.Scenario({"name": level, "sim": {"duration": 1.0}}).to_dict()
    want = preset(level)
    want["sim"]["duration"] = 1.0
    assert sc == want


@pytest.mark.parametrize(
    ("scenario", "field"),
    [
        ({"name": "hard", "disturbance": {"payload": {"mass_kg": [0.1, 9.0]}}},
         "disturbance.payload.mass_kg[1]"),
        ({"name": "hard", "disturbance": {"payload": {"time_s": [-1.0, 2.0]}}},
         "disturbance.payload.time_s[0]"),
        ({"name": "hard", "actuation": {"rotor_fault": {"efficiency": [0.5, 1.5]}}},
         "actuation.rotor_fault.efficiency[1]"),
        ({"name": "hard", "actuation": {"model": "ideal"}}, "actuation.rotor_fault"),
        ({"name": "realistic", "sensing": {"noise": {"xi_std": [-1.0] * 8}}},
         "sensing.noise.xi_std[0]"),
        ({"name": "realistic", "model": {"m_tip": -0.1}}, "model.m_tip"),
        ({"name": "randomized", "disturbance": {"sensor_noise": None}},
         "disturbance.sensor_noise"),
    ],
)
def test_bad_values_of_the_new_fields_name_them(scenario, field):
    with pytest.raises(_core.ConfigError) as e:
        gym.make(ENV_IDS[1], scenario=scenario)
    assert e.value.field == field, str(e.value)


def test_sensing_noise_merges_and_switches_off_from_python():
    sc = _core.Scenario({"name": "randomized", "sensing": {"noise": None}}).to_dict()
    assert "noise" not in sc["sensing"] and sc["disturbance"]["gusts"] is not None
    sc = _core.Scenario({"name": "realistic", "sensing": {"noise": {"xi_std": [0.0] * 8}}})
    noise = sc.to_dict()["sensing"]["noise"]
    assert noise["xi_std"] == [0.0] * 8
    assert noise["xi_dot_std"] == preset("realistic")["sensing"]["noise"]["xi_dot_std"]


def test_a_tip_payload_steps_gravity_by_m_g_times_the_tip_height_gradient():
    # At a level attitude the tip's height is z + r_0z - l_1 cos q1 - l_2 cos(q1 + q2), so a
    # point mass m adds m g [0, 0, 1, b_y, -b_x, 0, l_1 s1 + l_2 s12, l_2 s12] (b: the tip in
    # body axes; rolling about x lifts it by b_y, pitching about y by -b_x).
    from uam_gym.plant import PAPER_PARAMS, gravity

    m, q1, q2 = 0.25, 0.6, -0.9
    p = PAPER_PARAMS
    xi = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, q1, q2])
    s1, s12 = np.sin(q1), np.sin(q1 + q2)
    bx = p["r_0"][0] - p["l_1"] * s1 - p["l_2"] * s12
    want = m * p["g"] * np.array([0, 0, 1, p["r_0"][1], -bx, 0, p["l_1"] * s1 + p["l_2"] * s12,
                                  p["l_2"] * s12])
    np.testing.assert_allclose(gravity(xi, {"m_tip": m}) - gravity(xi), want, atol=1e-12)
