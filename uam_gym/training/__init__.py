"""Learning and tuning on the environments: Stable-Baselines3 training from rl-zoo3 configs
(:mod:`~uam_gym.training.train`, ``uam-gym train``), Optuna tuning of the analytic
controller's gains (:mod:`~uam_gym.training.tune`, ``uam-gym tune``) and RLlib
(:mod:`~uam_gym.training.rllib`, also ``uam_gym.rllib``). Each needs its extra; nothing is
imported here."""
