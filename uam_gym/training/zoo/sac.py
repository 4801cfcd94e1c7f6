"""``--conf-file uam_gym.training.zoo.sac``: the shipped ``sac-config``."""

from uam_gym.training.zoo import hyperparams as _read

hyperparams = _read("sac")
