"""``uam_gym.sb3.UAMSB3VecEnv``: the Stable-Baselines3 ``VecEnv`` (:mod:`uam_gym.envs.sb3`)."""

from uam_gym.envs.sb3 import UAMSB3VecEnv

__all__ = ["UAMSB3VecEnv"]
