"""``uam_gym.rllib``: RLlib on the uam_gym environments (:mod:`uam_gym.training.rllib`)."""

from uam_gym.training.rllib import (
    TIME_TO_GO,
    SteadyStateReward,
    initial_log_std,
    load_config,
    make_env,
    ppo_config,
    register,
)

__all__ = [
    "TIME_TO_GO",
    "SteadyStateReward",
    "initial_log_std",
    "load_config",
    "make_env",
    "ppo_config",
    "register",
]
