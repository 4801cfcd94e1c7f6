"""``--conf-file uam_gym.training.zoo.ppo_suite``: the shipped ``ppo-suite-config``."""

from uam_gym.training.zoo import hyperparams as _read

hyperparams = _read("ppo-suite")
