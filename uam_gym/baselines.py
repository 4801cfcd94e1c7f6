"""The baselines shipped inside the package, by name: the trained policies, the tuned gains
and the default training configs (package data under ``uam_gym/data/``; how each was made is
in ``baselines/README.md`` of the source tree).

>>> from uam_gym import baselines
>>> sorted(baselines.shipped())
['gains-ppo', 'ppo-config', 'residual-ppo', 'rllib-ppo-config', 'sac-config', 'td3-config',
 'tuned']
>>> baselines.path("residual-ppo").name
'residual_ppo.zip'

The names ``tuned``, ``residual-ppo`` and ``gains-ppo`` are also controller specs of
``uam-gym evaluate``; ``ALGO-config`` is the default ``--config`` of ``uam-gym train --algo
ALGO`` and an rl-zoo3 ``--conf-file``; ``rllib-ppo-config`` is RLlib's PPO config
(:func:`uam_gym.rllib.ppo_config`).
"""

from __future__ import annotations

import atexit
import contextlib
import importlib.resources
from pathlib import Path

FILES = {
    "tuned": "tuned/best.json",
    "residual-ppo": "policies/residual_ppo.zip",
    "gains-ppo": "policies/gains_ppo.zip",
    "ppo-config": "configs/ppo.yml",
    "sac-config": "configs/sac.yml",
    "td3-config": "configs/td3.yml",
    "rllib-ppo-config": "configs/rllib_ppo.yml",
}
"""Name → file under ``uam_gym/data/``."""

CONTROLLERS = ("tuned", "residual-ppo", "gains-ppo")
"""The names that are controllers of ``uam-gym evaluate``."""

_files = contextlib.ExitStack()
atexit.register(_files.close)


def path(name: str) -> Path:
    """The file of the shipped baseline ``name`` (one of :data:`FILES`), as a real path.

    Raises ``KeyError`` naming the allowed names for an unknown one.
    """
    if name not in FILES:
        raise KeyError(f"no shipped baseline {name!r}: allowed {', '.join(FILES)}")
    res = importlib.resources.files("uam_gym").joinpath("data", *FILES[name].split("/"))
    if isinstance(res, Path):
        return res
    # A zipped install: extract once, for the life of the process.
    return Path(_files.enter_context(importlib.resources.as_file(res)))


def config(algo: str) -> Path:
    """The default rl-zoo3 YAML of ``algo`` (``ppo``, ``sac``, ``td3``)."""
    return path(f"{algo}-config")


def shipped() -> dict[str, Path]:
    """Every shipped baseline, name → path."""
    return {name: path(name) for name in FILES}
