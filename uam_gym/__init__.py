"""uam-gym: Gymnasium environments for an unmanned aerial manipulator (a quadrotor carrying
a two-joint arm) under lumped disturbance, with the paper's arbitrary-time controller and
TSK/K-FRI disturbance estimator simulated by a Rust core.

``import uam_gym`` registers

- ``uam_gym/UAMResidual-v0``: the agent adds a residual generalised force to the controller;
- ``uam_gym/UAMGains-v0``: the agent schedules the controller's gains.

Both have a ``vector_entry_point`` (``gym.make_vec(id, num_envs=N,
vectorization_mode="vector_entry_point")`` steps N environments in parallel in Rust);
``uam_gym.sb3.UAMSB3VecEnv`` is the Stable-Baselines3 counterpart; ``uam_gym.baselines`` gives
the shipped policies, tuned gains and training configs by name.
"""

from __future__ import annotations

import gymnasium as gym

from uam_gym import baselines, plant
from uam_gym._config import default_scenario
from uam_gym._core import ConfigError
from uam_gym.envs import UAMEnv, UAMGainsEnv, UAMResidualEnv
from uam_gym.vector import UAMGainsVectorEnv, UAMResidualVectorEnv, UAMVectorEnv

__all__ = [
    "ENV_IDS",
    "ConfigError",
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

#: The registered environment ids.
ENV_IDS = ("uam_gym/UAMResidual-v0", "uam_gym/UAMGains-v0")

_ENTRY_POINTS = {
    "uam_gym/UAMResidual-v0": (
        "uam_gym.envs:UAMResidualEnv",
        "uam_gym.vector:UAMResidualVectorEnv",
    ),
    "uam_gym/UAMGains-v0": ("uam_gym.envs:UAMGainsEnv", "uam_gym.vector:UAMGainsVectorEnv"),
}

for _id, (_entry, _vector) in _ENTRY_POINTS.items():
    if _id not in gym.registry:
        gym.register(id=_id, entry_point=_entry, vector_entry_point=_vector)
