"""``--conf-file uam_gym.training.zoo.ppo``: the shipped ``ppo-config``."""

from uam_gym.training.zoo import hyperparams as _read

hyperparams = _read("ppo")
