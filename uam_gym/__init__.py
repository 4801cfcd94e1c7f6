"""uam-gym: Gymnasium environments for an unmanned aerial manipulator (a quadrotor carrying
a two-joint arm) under lumped disturbance, with the paper's arbitrary-time controller and
TSK/K-FRI disturbance estimator simulated by a Rust core.

``import uam_gym`` registers

- ``uam_gym/UAMResidual-v0``: the agent adds a residual generalised force to the controller;
- ``uam_gym/UAMGains-v0``: the agent schedules the controller's gains;
- ``uam_gym/UAMDirect-v0``: the agent commands the actuators (rotor thrusts and servo
  torques; on the ideal plant the generalised force), no control law underneath.

All have a ``vector_entry_point`` (``gym.make_vec(id, num_envs=N,
vectorization_mode="vector_entry_point")`` steps N environments in parallel in Rust);
``uam_gym.sb3.UAMSB3VecEnv`` is the Stable-Baselines3 counterpart (:mod:`uam_gym.envs.sb3`);
``uam_gym.baselines`` gives the shipped policies, tuned gains and training configs by name.
The package's rooms: :mod:`uam_gym.envs`, :mod:`uam_gym.evaluation`, :mod:`uam_gym.training`;
the command line is :mod:`uam_gym.cli`.
"""

from __future__ import annotations

import gymnasium as gym

from uam_gym import baselines, plant
from uam_gym._config import DIRECT_ID, ENV_IDS, GAINS_ID, RESIDUAL_ID, default_scenario
from uam_gym._core import ConfigError
from uam_gym.envs import (
    UAMDirectEnv,
    UAMDirectVectorEnv,
    UAMEnv,
    UAMGainsEnv,
    UAMGainsVectorEnv,
    UAMResidualEnv,
    UAMResidualVectorEnv,
    UAMVectorEnv,
)

__all__ = [
    "ENV_IDS",
    "ConfigError",
    "UAMDirectEnv",
    "UAMDirectVectorEnv",
    "UAMEnv",
    "UAMGainsEnv",
    "UAMGainsVectorEnv",
    "UAMResidualEnv",
    "UAMResidualVectorEnv",
    "UAMVectorEnv",
    "baselines",
    "default_scenario",
    "plant",
]
__version__ = "0.1.0"

_ENTRY_POINTS = {
    RESIDUAL_ID: ("uam_gym.envs.single:UAMResidualEnv", "uam_gym.envs.vector:UAMResidualVectorEnv"),
    GAINS_ID: ("uam_gym.envs.single:UAMGainsEnv", "uam_gym.envs.vector:UAMGainsVectorEnv"),
    DIRECT_ID: ("uam_gym.envs.single:UAMDirectEnv", "uam_gym.envs.vector:UAMDirectVectorEnv"),
}

for _id, (_entry, _vector) in _ENTRY_POINTS.items():
    if _id not in gym.registry:
        gym.register(id=_id, entry_point=_entry, vector_entry_point=_vector)
