"""The baselines shipped inside the package, by name: the trained policies, the tuned gains
and the default training configs (package data under ``uam_gym/data/``; how each was made is
in ``baselines/README.md`` of the source tree).

>>> from uam_gym import baselines
>>> sorted(baselines.shipped())
['gains-ppo', 'ppo-config', 'ppo-law-config', 'ppo-suite-config', 'residual-ppo',
 'rllib-ppo-config', 'sac-config', 'sac-suite-config', 'td3-config', 'tuned']
>>> baselines.path("residual-ppo").name
'residual_ppo.zip'

The names ``tuned``, ``residual-ppo`` and ``gains-ppo`` are also controller specs of
``uam-gym evaluate``; ``ALGO-config`` is the default ``--config`` of ``uam-gym train --algo
ALGO``, which takes any shipped config by name (:func:`config_file`); rl-zoo3's
``--conf-file`` takes them as ``uam_gym.training.zoo.NAME`` (:mod:`uam_gym.training.zoo`);
``rllib-ppo-config`` is RLlib's PPO config (:func:`uam_gym.training.rllib.ppo_config`).

**Per level.** A controller name of ``uam-gym evaluate`` is a *method* (``tuned``,
``residual-ppo``, ``gains-ppo``, ``sac-residual``, ...) resolved for the level (scenario
preset) being evaluated: :func:`for_level` gives each method's files, one per training seed,
so a method shipped with seeds 0, 1, 2 is one controller of three policies. The files are

- ``data/levels/<level>/<method>/s<seed>.zip`` (an SB3 policy; ``s<seed>.json`` beside it is
  its training record, not a member), or ``data/levels/<level>/tuned[-LAW]/<tag>.json``
  (gains of ``uam-gym tune [--law LAW]``): found by listing the folder, so a level's
  baselines are added by adding files, no code;
- for ``paper`` and ``randomized``, also the original baselines of :data:`FILES` (trained and
  tuned on ``randomized``; the ``paper`` level is its deterministic run on the same plant).

>>> sorted(baselines.for_level("randomized"))
['gains-ppo', 'residual-ppo', 'tuned']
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
    "ppo-suite-config": "configs/ppo_suite.yml",
    "sac-suite-config": "configs/sac_suite.yml",
    "ppo-law-config": "configs/ppo_law.yml",
    "rllib-ppo-config": "configs/rllib_ppo.yml",
}
"""Name → file under ``uam_gym/data/``."""

CONTROLLERS = ("tuned", "residual-ppo", "gains-ppo")
"""The names that are controllers of ``uam-gym evaluate``."""

LEGACY_LEVELS = ("paper", "randomized")
"""The levels the baselines of :data:`FILES` belong to: method -> (training-seed tag, name)."""
_LEGACY = {"tuned": (("", "tuned"),), "residual-ppo": (("s0", "residual-ppo"),),
           "gains-ppo": (("s0", "gains-ppo"),)}

_files = contextlib.ExitStack()
atexit.register(_files.close)


def path(name: str) -> Path:
    """The file of the shipped baseline ``name`` (one of :data:`FILES`), as a real path.

    Raises ``KeyError`` naming the allowed names for an unknown one.
    """
    if name not in FILES:
        raise KeyError(f"no shipped baseline {name!r}: allowed {', '.join(FILES)}")
    res = importlib.resources.files("uam_gym").joinpath("data", *FILES[name].split("/"))
    return _real(res)


def _real(res) -> Path:
    """A real path of a package resource (a zipped install: extracted once, for the life of
    the process)."""
    if isinstance(res, Path):
        return res
    return Path(_files.enter_context(importlib.resources.as_file(res)))


def for_level(level: str) -> dict[str, list[tuple[str, Path]]]:
    """The shipped baselines of ``level``: method -> ``[(tag, file), ...]``, one entry per
    training seed (tag ``s<seed>``; ``""`` for a method with one file and no seed), sorted by
    tag. Empty for a level without any."""
    out: dict[str, list[tuple[str, Path]]] = {}
    if level in LEGACY_LEVELS:
        for method, members in _LEGACY.items():
            out[method] = [(tag, path(name)) for tag, name in members]
    folder = importlib.resources.files("uam_gym").joinpath("data", "levels", level)
    if folder.is_dir():
        for method_dir in sorted(folder.iterdir(), key=lambda p: p.name):
            if not method_dir.is_dir():
                continue
            ext = ".json" if method_dir.name.startswith("tuned") else ".zip"
            files = sorted((f for f in method_dir.iterdir() if f.name.endswith(ext)),
                           key=lambda f: f.name)
            if files:
                out[method_dir.name] = [(f.name[: -len(ext)], _real(f)) for f in files]
    return out


def config(algo: str) -> Path:
    """The default rl-zoo3 YAML of ``algo`` (``ppo``, ``sac``, ``td3``)."""
    return path(f"{algo}-config")


def configs() -> tuple[str, ...]:
    """The names of the shipped configs, as :func:`config_file` takes them (``ppo``,
    ``ppo-suite``, ...; each also with its ``-config`` suffix)."""
    return tuple(n.removesuffix("-config") for n in FILES if n.endswith("-config"))


def config_file(name: str | Path) -> Path:
    """A config by shipped name (``ppo-suite`` or ``ppo-suite-config``: :func:`configs`) or
    by path: what ``uam-gym train --config`` takes. ``FileNotFoundError`` names both kinds."""
    text = str(name)
    for key in (text, f"{text}-config"):
        if key.endswith("-config") and key in FILES:
            return path(key)
    p = Path(name)
    if p.is_file():
        return p
    raise FileNotFoundError(f"config {text!r} not found: allowed a YAML file or a shipped "
                            f"config ({', '.join(configs())})")


def shipped() -> dict[str, Path]:
    """Every shipped baseline, name → path."""
    return {name: path(name) for name in FILES}
