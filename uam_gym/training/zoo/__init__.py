"""The shipped training configs as rl-zoo3 reads a config from a package: ``--conf-file
uam_gym.training.zoo.NAME`` imports ``NAME`` and reads its ``hyperparams``, so the configs
work from an installed wheel, where there is no checkout path to give::

    python -m rl_zoo3.train --algo ppo --env uam_gym/UAMResidual-v0 --gym-packages uam_gym \\
        --conf-file uam_gym.training.zoo.ppo_suite

One module per shipped config (:func:`uam_gym.baselines.configs`, ``-`` spelled ``_``).
"""

from __future__ import annotations

from typing import Any

import yaml

from uam_gym import baselines


def hyperparams(name: str) -> dict[str, Any]:
    """The shipped config ``name`` (``ppo-suite``, ...) as rl-zoo3's ``hyperparams``."""
    return yaml.safe_load(baselines.config_file(name).read_text())
