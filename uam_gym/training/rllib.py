"""RLlib on the uam_gym environments (new API stack); also ``uam_gym.rllib``.

>>> from uam_gym import rllib
>>> rllib.register()                       # doctest: +SKIP
>>> algo = rllib.ppo_config().build_algo()  # doctest: +SKIP
>>> algo.train()                            # doctest: +SKIP

:func:`register` registers both environment ids with ``ray.tune.registry.register_env``. The
creator builds one environment for RLlib's ``sync`` vectorisation, or, when RLlib asks for
``num_envs`` (``gym_env_vectorize_mode="vector_entry_point"``, as the shipped config does),
the Rust batch itself (``gym.make_vec(..., vectorization_mode="vector_entry_point")``:
Gymnasium 1.x next-step autoreset, which RLlib's env runner expects). The env config is the
environments' keywords plus ``transient_weight`` (see :class:`SteadyStateReward`); RLlib's
``worker_index`` and friends are dropped.

:func:`ppo_config` reads the shipped ``rllib-ppo-config`` (``uam_gym/data/configs/
rllib_ppo.yml``: ``env``, ``log_std_init`` (:func:`initial_log_std`) and otherwise each key a
``PPOConfig`` method, its value that method's keywords).

Needs the rllib extra (``pip install 'uam-gym[rllib]'``: Ray with RLlib, and torch). RLlib
pins gymnasium exactly (Ray 2.61: ``gymnasium==1.2.2``), so that extra moves gymnasium to that
version; the ``ray`` extra (evaluation and tuning on Ray) leaves it alone. Without the extra
these functions raise :class:`uam_gym._config.MissingExtra`, one line naming it.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from uam_gym import _core, baselines
from uam_gym._config import ENV_IDS, RLLIB_EXTRA, MissingExtra

TIME_TO_GO: int = _core.OBS_LAYOUT["time_to_go"][0]
# EnvContext's own keys (not the environments').
_RLLIB_KEYS = ("worker_index", "num_workers", "vector_index", "remote", "num_envs")


def _import(module: str) -> Any:
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise MissingExtra(f"RLlib needs the rllib extra ({RLLIB_EXTRA}): {e}") from None


class SteadyStateReward(gym.vector.VectorWrapper):
    """:class:`uam_gym.training.train.SteadyStateReward` for a Gymnasium vector env: the reward is
    weighted by ``transient_weight`` while the time to go to ``t_a`` is positive and the step
    did not terminate (a termination keeps its full penalty)."""

    def __init__(self, env: gym.vector.VectorEnv, transient_weight: float) -> None:
        super().__init__(env)
        self.transient_weight = float(transient_weight)

    def step(self, actions):
        obs, reward, term, trunc, info = self.env.step(actions)
        # Next-step autoreset: a done step's obs is its last one, so obs is the step's own.
        weight = np.where((obs[:, TIME_TO_GO] > 0.0) & ~term, self.transient_weight, 1.0)
        return obs, reward * weight, term, trunc, info


def make_env(env_id: str, config: Mapping[str, Any] | None = None) -> Any:
    """What :func:`register`'s creator returns for an RLlib env config: the Rust batch of
    ``config["num_envs"]`` envs, or one env (then ``transient_weight`` must be absent or 1:
    the reweighting is a vector wrapper)."""
    import uam_gym  # noqa: F401  (registers the ids in this worker)

    kwargs = {k: v for k, v in dict(config or {}).items() if k not in _RLLIB_KEYS}
    weight = float(kwargs.pop("transient_weight", 1.0))
    num_envs = (config or {}).get("num_envs")
    if num_envs is None:
        if weight != 1.0:
            raise ValueError(f"transient_weight = {weight} needs gym_env_vectorize_mode="
                             "'vector_entry_point' (it reweights the Rust batch)")
        return gym.make(env_id, **kwargs)
    env = gym.make_vec(env_id, num_envs=int(num_envs), vectorization_mode="vector_entry_point",
                       **kwargs)
    return env if weight == 1.0 else SteadyStateReward(env, weight)


def register() -> list[str]:
    """Registers :data:`uam_gym.ENV_IDS` with RLlib (``register_env``); returns the ids."""
    registry = _import("ray.tune.registry")
    for env_id in ENV_IDS:
        registry.register_env(env_id, lambda config, _id=env_id: make_env(_id, config))
    return list(ENV_IDS)


def initial_log_std(value: float) -> Any:
    """An ``on_algorithm_init`` callback that starts the policy's free log-std at ``value``
    (SB3's ``log_std_init``; needs ``model_config.free_log_std``) on the learners and the env
    runners. RLlib's default starts at 0: a standard deviation of 1, i.e. the whole residual
    authority, at which randomised episodes end by divergence (rllib_ppo.yml: measured)."""
    value = float(value)

    def fill(learner: Any) -> None:
        import torch

        with torch.no_grad():
            for mid in learner.module.keys():
                for name, p in learner.module[mid].named_parameters():
                    if name.endswith("log_std"):
                        p.fill_(value)

    def on_algorithm_init(algorithm: Any, **_: Any) -> None:
        algorithm.learner_group.foreach_learner(fill)
        algorithm.env_runner_group.sync_weights(
            from_worker_or_learner_group=algorithm.learner_group, inference_only=True,
            timeout_seconds=60.0)

    return on_algorithm_init


def load_config(path: str | Path | None = None) -> dict[str, Any]:
    """The sections of an RLlib config file (default: the shipped ``rllib-ppo-config``)."""
    import yaml

    p = Path(path) if path is not None else baselines.path("rllib-ppo-config")
    data = yaml.safe_load(p.read_text())
    if not isinstance(data, dict) or "env" not in data:
        raise ValueError(f"{p}: not an RLlib config (a mapping with 'env' and PPOConfig "
                         "method sections)")
    return data


def ppo_config(path: str | Path | None = None,
               overrides: Mapping[str, Mapping[str, Any]] | None = None) -> Any:
    """A ``PPOConfig`` from a config file (default: the shipped one), each section applied as
    ``config.<section>(**keywords)``; ``overrides`` (same shape) are merged over the file's.
    Registers the environments first."""
    ppo = _import("ray.rllib.algorithms.ppo")
    register()
    data = load_config(path)
    for section, kw in (overrides or {}).items():
        data[section] = {**data.get(section, {}), **kw}
    env = data.pop("env")
    env_section = dict(data.pop("environment", {}))
    log_std = data.pop("log_std_init", None)
    cfg = ppo.PPOConfig().environment(env=env, **env_section)
    if log_std is not None:
        cfg = cfg.callbacks(on_algorithm_init=initial_log_std(log_std))
    for section, kw in data.items():
        method = getattr(cfg, section, None)
        if not callable(method):
            raise ValueError(f"unknown PPOConfig section {section!r} in the RLlib config")
        cfg = method(**dict(kw or {}))
    return cfg
