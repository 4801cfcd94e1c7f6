"""``--conf-file uam_gym.training.zoo.td3``: the shipped ``td3-config``."""

from uam_gym.training.zoo import hyperparams as _read

hyperparams = _read("td3")
