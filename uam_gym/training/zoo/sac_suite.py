"""``--conf-file uam_gym.training.zoo.sac_suite``: the shipped ``sac-suite-config``."""

from uam_gym.training.zoo import hyperparams as _read

hyperparams = _read("sac-suite")
