"""``--conf-file uam_gym.training.zoo.ppo_law``: the shipped ``ppo-law-config``."""

from uam_gym.training.zoo import hyperparams as _read

hyperparams = _read("ppo-law")
