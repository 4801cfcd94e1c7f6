"""Seeding: a seed fixes an episode; single, Gymnasium-vector and SB3-vector runs agree bit
for bit (member k of a vector seeded s == a single env seeded s + k), across resets."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from _uam import (
    ENV_IDS,
    actions,
    assert_info_equal,
    assert_releases_the_interpreter,
    short_randomized,
)
from stable_baselines3.common.vec_env import DummyVecEnv

from uam_gym.sb3 import UAMSB3VecEnv

N_ENVS = 3
DURATION = 0.15  # 15 agent steps: the runs below cross two episode ends


def rollout(env_id, seed, n_steps, **kw):
    env = gym.make(env_id, **kw)
    obs, info = env.reset(seed=seed)
    out = [(obs, info)]
    acts = actions(env_id, n_steps, 1, seed=seed)[:, 0]
    for a in acts:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, term, trunc, info))
        if term or trunc:
            break
    return out


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_the_same_seed_gives_the_same_episode(env_id):
    a = rollout(env_id, 42, 60)
    b = rollout(env_id, 42, 60)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1:-1] == y[1:-1]
        assert_info_equal(x[-1], y[-1])


def test_different_seeds_draw_different_disturbances_and_starts():
    a, b = rollout(ENV_IDS[0], 1, 5), rollout(ENV_IDS[0], 2, 5)
    assert not np.array_equal(a[0][0], b[0][0])  # initial offsets
    assert not np.array_equal(a[-1][-1]["d"], b[-1][-1]["d"])  # disturbance
    env = gym.make(ENV_IDS[0])
    env.reset(seed=1)
    first = env.unwrapped.episode_seed
    env.reset()
    assert env.unwrapped.episode_seed != first  # the next episode, from np_random


def single_runs(env_id, seed, acts, **kw):
    """Member k's trajectory stepped alone, with SB3-style resets."""
    out = []
    for k in range(acts.shape[1]):
        env = gym.make(env_id, **kw)
        obs, _ = env.reset(seed=seed + k)
        rows = []
        for a in acts[:, k]:
            nobs, r, term, trunc, info = env.step(a)
            rows.append((nobs, r, term, trunc, info))
            if term or trunc:
                env.reset()
        out.append((obs, rows))
    return out


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_vector_equals_sync_vector_env_and_single_envs(env_id):
    kw = {"scenario": short_randomized(DURATION)}
    n_steps = 40
    acts = actions(env_id, n_steps, N_ENVS, seed=5)
    ours = gym.make_vec(env_id, N_ENVS, vectorization_mode="vector_entry_point", **kw)
    sync = gym.make_vec(env_id, N_ENVS, vectorization_mode="sync", **kw)
    assert isinstance(ours, gym.vector.VectorEnv)
    assert ours.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    o1, i1 = ours.reset(seed=7)
    o2, i2 = sync.reset(seed=7)
    np.testing.assert_array_equal(o1, o2)
    assert_info_equal(i1, i2)
    ended = 0
    for a in acts:
        r1, r2 = ours.step(a), sync.step(a)
        for x, y in zip(r1[:4], r2[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        assert_info_equal(r1[4], r2[4])
        ended += int(np.sum(r1[2] | r1[3]))
    assert ended >= 2 * N_ENVS  # every member truncated twice (a random schedule may diverge)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_adapter_equals_dummy_vec_env(env_id):
    kw = {"scenario": short_randomized(DURATION)}
    acts = actions(env_id, 40, N_ENVS, seed=9)
    ours = UAMSB3VecEnv(env_id, N_ENVS, **kw)
    dummy = DummyVecEnv([lambda: gym.make(env_id, **kw) for _ in range(N_ENVS)])
    ours.seed(11)
    dummy.seed(11)
    np.testing.assert_array_equal(ours.reset(), dummy.reset())
    terminal = 0
    for a in acts:
        o1, r1, d1, infos1 = ours.step(a)
        o2, r2, d2, infos2 = dummy.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        assert r1.dtype == r2.dtype
        np.testing.assert_array_equal(d1, d2)
        for x, y in zip(infos1, infos2, strict=True):
            assert_info_equal(x, y)
            terminal += "terminal_observation" in x
    assert terminal == 2 * N_ENVS


def test_sb3_adapter_reports_divergence_as_not_a_time_limit():
    kw = {"scenario": short_randomized(1.0, max_abs_error=0.5)}
    ours = UAMSB3VecEnv(ENV_IDS[0], 2, seed=0, **kw)
    dummy = DummyVecEnv([lambda: gym.make(ENV_IDS[0], **kw) for _ in range(2)])
    dummy.seed(0)
    np.testing.assert_array_equal(ours.reset(), dummy.reset())
    a = np.zeros((2, 8), np.float32)
    o1, r1, d1, infos1 = ours.step(a)
    o2, r2, d2, infos2 = dummy.step(a)
    assert d1.all()
    np.testing.assert_array_equal(d1, d2)
    np.testing.assert_array_equal(r1, r2)
    for x, y in zip(infos1, infos2, strict=True):
        assert x["TimeLimit.truncated"] is False
        assert x["terminated_reason"] == "error_bound"
        assert_info_equal(x, y)
    np.testing.assert_array_equal(o1, o2)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_vector_member_k_is_the_single_env_seeded_s_plus_k(env_id):
    kw = {"scenario": short_randomized(DURATION)}
    acts = actions(env_id, 35, N_ENVS, seed=1)
    singles = single_runs(env_id, 100, acts, **kw)
    venv = UAMSB3VecEnv(env_id, N_ENVS, seed=100, **kw)
    obs = venv.reset()
    for k in range(N_ENVS):
        np.testing.assert_array_equal(obs[k], singles[k][0])
    for t, a in enumerate(acts):
        _, rewards, dones, infos = venv.step(a)
        for k in range(N_ENVS):
            nobs, r, term, trunc, info = singles[k][1][t]
            assert np.float32(r) == rewards[k]
            assert dones[k] == (term or trunc)
            if dones[k]:
                np.testing.assert_array_equal(infos[k]["terminal_observation"], nobs)
            np.testing.assert_array_equal(infos[k]["eps1"], info["eps1"])


def test_vector_masked_reset_and_buffers():
    env_id = ENV_IDS[0]
    venv = gym.make_vec(env_id, 4, vectorization_mode="vector_entry_point")
    sync = gym.make_vec(env_id, 4, vectorization_mode="sync")
    for v in (venv, sync):
        v.reset(seed=3)
        v.step(np.zeros((4, 8), np.float32))
    mask = np.array([False, True, False, True])
    o1, i1 = venv.reset(seed=20, options={"reset_mask": mask})
    o2, i2 = sync.reset(seed=20, options={"reset_mask": mask})
    np.testing.assert_array_equal(o1, o2)
    assert_info_equal(i1, i2)
    # copy=False hands out the preallocated buffer itself.
    raw = gym.make_vec(env_id, 2, vectorization_mode="vector_entry_point", copy=False)
    first, _ = raw.reset(seed=0)
    second, *_ = raw.step(np.zeros((2, 8), np.float32))
    assert first is second


def test_the_vector_step_releases_the_interpreter():
    from uam_gym import UAMResidualVectorEnv

    # Twenty seconds of simulated time per step for 16 members (320k physics steps): a long
    # call into Rust.
    venv = UAMResidualVectorEnv(num_envs=16, scenario="paper", agent_period=20.0)
    venv.reset(seed=0)
    assert_releases_the_interpreter(lambda: venv.step(np.zeros((16, 8), np.float32)))

