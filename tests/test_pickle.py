"""Environments pickle (SubprocVecEnv, checkpoints): a single environment is restored
mid-episode exactly (its episode is replayed from the seed and the recorded actions)."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest
from _uam import ENV_IDS, actions, assert_info_equal, short_randomized


def continue_(env, acts):
    out = []
    for a in acts:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, term, trunc, info))
        if term or trunc:
            out.append(env.reset())
            break
    return out


def assert_same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1:-1] == y[1:-1]
        assert_info_equal(x[-1], y[-1])


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_a_pickled_env_continues_its_episode_exactly(env_id):
    env = gym.make(env_id, scenario=short_randomized(0.5))
    env.reset(seed=5)
    acts = actions(env_id, 60, 1, seed=2)[:, 0]
    for a in acts[:23]:
        env.step(a)
    copy = pickle.loads(pickle.dumps(env))
    assert copy.unwrapped.t == pytest.approx(0.23)
    # Both continue identically, across the episode end and into the next reset
    # (np_random travelled too).
    assert_same(continue_(env, acts[23:]), continue_(copy, acts[23:]))


def test_pickling_keeps_a_one_off_scenario_and_an_unstarted_env():
    env = gym.make(ENV_IDS[0])
    fresh = pickle.loads(pickle.dumps(env))
    fresh.reset(seed=1)
    env.reset(seed=1, options={"scenario": "paper"})
    env.step(np.zeros(8, np.float32))
    copy = pickle.loads(pickle.dumps(env))
    assert copy.unwrapped.scenario()["name"] == "paper"
    assert_same(continue_(env, np.zeros((5, 8), np.float32)), continue_(copy, np.zeros((5, 8))))


def test_the_vector_env_pickles_its_configuration():
    venv = gym.make_vec(ENV_IDS[1], 3, vectorization_mode="vector_entry_point", estimator="tsk")
    venv.reset(seed=0)
    copy = pickle.loads(pickle.dumps(venv.unwrapped))
    a, b = venv.reset(seed=4), copy.reset(seed=4)
    np.testing.assert_array_equal(a[0], b[0])
    acts = actions(ENV_IDS[1], 3, 3)
    for x in acts:
        np.testing.assert_array_equal(venv.step(x)[0], copy.step(x)[0])


def test_subproc_vec_env_runs_the_registered_envs():
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    kw = {"scenario": short_randomized(0.05)}
    # "module:id" makes gym.make import uam_gym (and so register the ids) in the workers.
    fns = [lambda: gym.make(f"uam_gym:{ENV_IDS[0]}", **kw) for _ in range(2)]
    sub, dummy = SubprocVecEnv(fns), DummyVecEnv(fns)
    try:
        sub.seed(3)
        dummy.seed(3)
        np.testing.assert_array_equal(sub.reset(), dummy.reset())
        for a in actions(ENV_IDS[0], 8, 2):
            x, y = sub.step(a), dummy.step(a)
            np.testing.assert_array_equal(x[0], y[0])
            np.testing.assert_array_equal(x[1].astype(np.float32), y[1])  # Dummy: float32
    finally:
        sub.close()
