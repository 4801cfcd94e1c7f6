"""The environments: the single environment (:mod:`~uam_gym.envs.single`), the vector
environment stepped in Rust (:mod:`~uam_gym.envs.vector`) over the batch plumbing
(:mod:`~uam_gym.envs.batch`), the Stable-Baselines3 adapter (:mod:`~uam_gym.envs.sb3`, needs
``stable-baselines3``) and the renderer (:mod:`~uam_gym.envs.render`)."""

from uam_gym.envs.single import UAMDirectEnv, UAMEnv, UAMGainsEnv, UAMResidualEnv
from uam_gym.envs.vector import (
    UAMDirectVectorEnv,
    UAMGainsVectorEnv,
    UAMResidualVectorEnv,
    UAMVectorEnv,
)

__all__ = [
    "UAMDirectEnv",
    "UAMDirectVectorEnv",
    "UAMEnv",
    "UAMGainsEnv",
    "UAMGainsVectorEnv",
    "UAMResidualEnv",
    "UAMResidualVectorEnv",
    "UAMVectorEnv",
]
