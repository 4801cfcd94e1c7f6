"""Registration, the Gymnasium and SB3 env checkers, spaces, info, episode ends, rendering."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from _uam import ACT_DIM, ENV_IDS, short_randomized
from gymnasium.utils.env_checker import check_env as gym_check_env

import uam_gym


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_env_checker_passes_without_warnings(env_id):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make(env_id, render_mode="rgb_array")
        gym_check_env(env.unwrapped)
        gym_check_env(gym.make(env_id).unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_env_checker_passes_without_warnings(env_id):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(gym.make(env_id).unwrapped, warn=True)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_registered_with_entry_point_and_vector_entry_point(env_id):
    spec = gym.spec(env_id)
    assert spec.entry_point.startswith("uam_gym.envs.single:")
    assert spec.vector_entry_point.startswith("uam_gym.envs.vector:")
    env = gym.make(env_id)
    assert env.action_space == gym.spaces.Box(-1, 1, (ACT_DIM[env_id],), np.float32)
    assert env.observation_space == gym.spaces.Box(-10, 10, (36,), np.float32)
    assert env.unwrapped.__doc__.count("## ") >= 8  # the Gymnasium doc sections


def test_docstrings_have_the_gymnasium_sections():
    for cls in (uam_gym.UAMResidualEnv, uam_gym.UAMGainsEnv):
        for section in (
            "Description",
            "Action Space",
            "Observation Space",
            "Rewards",
            "Starting State",
            "Episode End",
            "Arguments",
            "Version History",
        ):
            assert f"## {section}" in cls.__doc__, (cls, section)


def test_info_carries_the_errors_disturbance_estimate_and_control_in_si():
    env = gym.make("uam_gym/UAMResidual-v0")
    obs, info = env.reset(seed=3)
    # The ideal actuation: no rotor keys (tests/test_actuation_info.py has the others).
    assert set(info) == {"eps1", "eps2", "d", "d_hat", "tau", "tau_applied", "rule_count"} | {
        "saturated"
    }
    np.testing.assert_array_equal(info["tau"], np.zeros(8))
    # The observation is the documented symlog of the SI errors.
    np.testing.assert_allclose(
        obs[:8], np.sign(info["eps1"]) * np.log1p(np.abs(info["eps1"]) / 0.01), rtol=1e-6
    )
    obs, reward, terminated, truncated, info = env.step(np.zeros(8, np.float32))
    assert not (terminated or truncated)
    for key in ("eps1", "eps2", "d", "d_hat", "tau", "tau_applied"):
        assert info[key].shape == (8,) and info[key].dtype == np.float64
    assert np.all(info["tau"] != 0)
    assert info["rule_count"] >= 25
    np.testing.assert_allclose(
        obs[16:24], np.sign(info["d_hat"]) * np.log1p(np.abs(info["d_hat"]) / 0.1), rtol=1e-5
    )
    w = uam_gym._core.DEFAULT_REWARD_WEIGHTS
    expected = -(w["eps1"] * np.sum(info["eps1"] ** 2) + w["eps2"] * np.sum(info["eps2"] ** 2))
    assert reward == pytest.approx(expected, rel=1e-12)
    assert "metrics" not in info and "terminated_reason" not in info


def test_truncation_at_the_scenario_duration_reports_the_metrics():
    env = gym.make("uam_gym/UAMResidual-v0", scenario=short_randomized(0.1))
    env.reset(seed=0)
    for step in range(10):
        _, _, terminated, truncated, info = env.step(np.zeros(8, np.float32))
        assert not terminated
        assert truncated == (step == 9)
    m = info["metrics"]
    assert m["t_end"] == pytest.approx(0.1)
    assert m["terminated"] is None
    assert set(m["estimation_rmse"]) == {"x", "y", "z", "phi", "theta", "psi", "q1", "q2"}
    assert "terminated_reason" not in info


def test_default_episode_is_40_s_of_4000_agent_steps():
    env = gym.make("uam_gym/UAMGains-v0", scenario="paper")
    env.reset(seed=0)
    n = 0
    while True:
        n += 1
        _, _, terminated, truncated, info = env.step(np.zeros(3, np.float32))
        if terminated or truncated:
            break
    assert (n, truncated, info["metrics"]["t_end"]) == (4000, True, pytest.approx(40.0))


def test_divergence_terminates_with_a_reason_and_a_finite_observation():
    # A 0.5-m (or rad) error bound, and q1 starts 1 rad from its reference.
    sc = short_randomized(1.0, max_abs_error=0.5)
    env = gym.make("uam_gym/UAMResidual-v0", scenario=sc)
    env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(np.ones(8, np.float32))
    assert terminated and not truncated
    assert info["terminated_reason"] == "error_bound"
    assert info["metrics"]["terminated"] == "error_bound"
    assert np.all(np.isfinite(obs)) and np.isfinite(reward)
    assert reward < -100  # the termination penalty
    with pytest.raises(RuntimeError, match="reset"):
        env.unwrapped.step(np.zeros(8, np.float32))


def test_attitude_divergence_is_named():
    env = gym.make(
        "uam_gym/UAMResidual-v0",
        scenario="paper",
        estimator="none",
        authority=[1, 1, 1, 1, 50, 1, 1, 1],
    )
    env.reset(seed=0)
    a = np.zeros(8, np.float32)
    a[4] = 1.0
    for _ in range(4000):
        _, _, terminated, truncated, info = env.step(a)
        if terminated or truncated:
            break
    assert terminated and info["terminated_reason"] == "attitude_singularity"


def test_reward_weights_and_agent_period_apply():
    env = gym.make(
        "uam_gym/UAMResidual-v0",
        scenario="paper",
        reward_weights={"eps1": 0.0, "eps2": 0.0, "action": 1.0},
        agent_period=0.05,
    )
    env.reset(seed=0)
    a = np.full(8, 0.5, np.float32)
    _, reward, _, _, _ = env.step(a)
    assert reward == pytest.approx(-8 * 0.25)
    assert env.unwrapped.t == pytest.approx(0.05)
    assert env.metadata["render_fps"] == 20


def test_out_of_space_actions_are_clipped():
    runs = []
    for a in (np.ones(8), np.full(8, 7.0)):
        env = gym.make("uam_gym/UAMResidual-v0", scenario="paper")
        env.reset(seed=0)
        runs.append(env.step(a.astype(np.float32)))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    # The effort term sees the clipped action too.
    assert runs[0][1] == runs[1][1]


def test_render_draws_the_current_state():
    env = gym.make("uam_gym/UAMResidual-v0", render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    for _ in range(50):
        env.step(np.zeros(8, np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert not np.array_equal(first, frame)
    assert uam_gym.UAMResidualEnv().render() is None  # no render_mode
    path = env.unwrapped.reference_path(50)
    assert path.shape == (50, 3)
    assert path[-1, 2] == pytest.approx(40.0)  # z_d = t


def test_reset_options_run_one_episode_of_the_paper():
    env = gym.make("uam_gym/UAMResidual-v0")
    env.reset(seed=0, options={"scenario": "paper"})
    assert env.unwrapped.scenario()["name"] == "paper"
    np.testing.assert_array_equal(env.unwrapped.state()[0], np.zeros(8))
    env.reset(seed=0)
    assert env.unwrapped.scenario()["name"] == "randomized"
    assert env.unwrapped.body_params() != uam_gym.plant.PAPER_PARAMS  # mismatch drawn
