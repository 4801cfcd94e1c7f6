"""Smoke training: SB3 PPO for a few hundred steps on each env, through gym.make and through
the Rust-batched VecEnv adapter."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from _uam import ENV_IDS, short_randomized
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor

from uam_gym.sb3 import UAMSB3VecEnv

torch.set_num_threads(1)
PPO_KW = {"n_steps": 64, "batch_size": 64, "n_epochs": 1, "seed": 0, "device": "cpu"}


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_ppo_trains_through_gym_make(env_id):
    env = gym.make(env_id, scenario=short_randomized(1.0))
    model = PPO("MlpPolicy", env, **PPO_KW).learn(256)
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert env.action_space.contains(np.clip(action, -1, 1))


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_ppo_trains_through_the_vector_adapter(env_id):
    venv = VecMonitor(UAMSB3VecEnv(env_id, num_envs=4, seed=0, scenario=short_randomized(0.5)))
    model = PPO("MlpPolicy", venv, **PPO_KW).learn(512)
    assert model.num_timesteps >= 512
    # Episodes of 50 steps ended during training and were logged by the monitor.
    assert len(model.ep_info_buffer) >= 4
