"""A Stable-Baselines3 ``VecEnv`` over the Rust batch (needs ``stable-baselines3``).

SB3's semantics: an environment whose episode ends is reset in the same step; its last
observation is in ``infos[k]["terminal_observation"]`` and ``infos[k]["TimeLimit.truncated"]``
tells a time limit from a divergence. ``infos[k]`` has the single environment's keys, the
actuation's included (``tau_applied``, ``saturated``, and with rotors ``rotor_thrust``,
``rotor_command``, ``commanded_attitude``; see ``uam_gym.envs.single.UAMResidualEnv``). Seeds
follow SB3: ``venv.seed(s)`` then ``reset()`` seeds environment k with ``s + k``, and the
run is bit-identical to ``DummyVecEnv([lambda: gym.make(id) for _ in range(n)])`` seeded the
same way::

    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor  # logs ep_rew_mean
    from uam_gym.sb3 import UAMSB3VecEnv

    venv = UAMSB3VecEnv("uam_gym/UAMResidual-v0", num_envs=16, seed=0)
    PPO("MlpPolicy", VecMonitor(venv), n_steps=64).learn(100_000)  # 16 x 64 steps per update

Episodes end only on truncation or divergence (4000 steps by default), so PPO's ``n_steps``
times ``num_envs`` is what one update collects.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ClosedEnvironmentError
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from uam_gym import _config, _core
from uam_gym._config import ENV_MODES
from uam_gym.envs import _episode
from uam_gym.envs.batch import INFO_KEYS, Buffers, Members, SeedStreams, check_num_envs


class UAMSB3VecEnv(VecEnv):
    """``num_envs`` environments of ``env_id`` (a registered ``uam_gym`` id) with the
    environments' keywords, stepped in parallel in Rust. ``seed`` (optional) is applied as
    ``venv.seed(seed)`` would be.

    ``max_episode_steps`` (optional) sets the episode length in agent steps, as
    ``gym.make(env_id, max_episode_steps=N)`` does for each member of a ``DummyVecEnv``.

    Observations, rewards (float32), dones and infos equal ``DummyVecEnv``'s; one difference:
    after a same-step reset ``reset_infos[k]`` is ``{}`` (``DummyVecEnv`` keeps the new
    episode's reset info there). Members are rows of the Rust batch, not objects:
    ``get_attr`` / ``env_method`` know ``uam_gym.envs.batch.MEMBER_ATTRS`` (``env_method`` of a
    non-callable attribute returns it), ``set_attr`` sets ``np_random``; others raise
    ``AttributeError``. ``env_is_wrapped`` is False (members are not wrapped). Stepping or
    resetting after ``close()`` raises ``gymnasium.error.ClosedEnvironmentError``.
    """

    def __init__(
        self, env_id: str, num_envs: int = 1, seed: int | None = None, **kwargs: Any
    ) -> None:
        if env_id not in ENV_MODES:
            raise _config.config_error(
                "env_id", f"got {env_id!r}: allowed {', '.join(repr(m) for m in ENV_MODES)}"
            )
        num_envs = check_num_envs(num_envs)
        self._max_steps = _episode.check(kwargs.pop("max_episode_steps", None))
        self.env_id = env_id
        self._settings = _config.settings(ENV_MODES[env_id], kwargs)
        self._settings.scenario = self._episode_scenario(self._settings.scenario)
        self._core = _core.AgentBatch(
            self._settings.config, self._settings.scenario, int(num_envs)
        )
        n = int(num_envs)
        self._buf = Buffers.allocate(n, self._core.obs_dim)
        self._privileged = bool(self._settings.config.to_dict()["privileged"])
        self._streams = SeedStreams(n)
        self._next_seeds = np.zeros(n, np.uint64)
        self._actions: np.ndarray | None = None
        self.render_mode = None
        obs_space = spaces.Box(-_core.OBS_CLIP, _core.OBS_CLIP, (self._core.obs_dim,),
                               np.float32)
        act_space = spaces.Box(-1.0, 1.0, (self._core.act_dim,), np.float32)
        self.closed = False
        self._members = Members(
            type(self).__name__, self._core, self._streams, (act_space, obs_space)
        )
        self._members.agent_period = self._settings.config.agent_period
        self._members.max_episode_steps = _episode.episode_steps(
            self._settings.config, self._settings.scenario
        )
        # Lend the actuation buffers only while some member can have rotors.
        self._actuated = bool(self._core.actuated)
        super().__init__(n, obs_space, act_space)
        if seed is not None:
            self.seed(seed)

    def interface(self) -> dict[str, Any]:
        """The configuration resolved on the base scenario (the core's ``interface``)."""
        return self._core.interface()

    def _episode_scenario(self, scenario: Any) -> Any:
        if scenario is None or self._max_steps is None:
            return scenario
        return _episode.with_steps(self._settings.config, scenario, self._max_steps)

    def _check_open(self) -> None:
        if self.closed:
            raise ClosedEnvironmentError(
                f"{type(self).__name__} is closed: create a new one to step or reset"
            )

    def reset(self) -> VecEnvObs:
        self._check_open()
        b = self._buf
        groups: dict[int, tuple[Any, list[int]]] = {}
        for k in range(self.num_envs):
            self._streams.seed(k, self._seeds[k])
            self._streams.draw(k)
            # Known now, used (and drawn) when this episode ends: the number a single
            # environment's next reset() draws. Peeked, so that np_random stays where a single
            # environment's is.
            self._next_seeds[k] = self._streams.peek(k)
            scenario = self._episode_scenario(
                _config.reset_scenario(self._settings, self._options[k] or None)
            )
            # Scenarios are not hashable; named ones are cached, so identity groups them.
            groups.setdefault(id(scenario), (scenario, []))[1].append(k)
        for scenario, members in groups.values():
            mask = np.zeros(self.num_envs, np.bool_)
            mask[members] = True
            self._core.reset(self._streams.seeds, mask, scenario, b, actuation=True)
        self._actuated = bool(self._core.actuated)
        info = b.info.copy()
        rc = b.rule_count.tolist()
        self.reset_infos = [
            {
                **{key: info[k, row] for row, key in enumerate(INFO_KEYS)},
                "rule_count": rc[k],
                **b.member_actuation(k, self._actuated),
            }
            for k in range(self.num_envs)
        ]
        if self._privileged:
            for k, d in enumerate(self.reset_infos):
                d["privileged"] = b.privileged[k].copy()
        self._reset_seeds()
        self._reset_options()
        return b.obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._check_open()
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        self._check_open()
        b = self._buf
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        actions, self._actions = self._actions, None
        n_ended = self._core.step(actions, self._next_seeds, None, b, actuation=self._actuated)
        term, trunc = b.terminated, b.truncated
        dones = term | trunc
        # Per key, the members' rows as views of one copy (numpy's own iteration: a third
        # cheaper at N = 1024 than indexing member by member).
        info = b.info.copy()
        columns = [list(info[:, row]) for row in range(len(INFO_KEYS))]
        rc = b.rule_count.tolist()
        time_limit = (trunc & ~term).tolist()
        infos: list[dict[str, Any]] = []
        for *rows, count, limit in zip(*columns, rc, time_limit, strict=True):
            d = dict(zip(INFO_KEYS, rows, strict=True))
            d["rule_count"] = count
            d["saturated"] = False
            d["TimeLimit.truncated"] = limit
            infos.append(d)
        if self._actuated:
            for k, d in enumerate(infos):
                d.update(b.member_actuation(k, True))
        if self._privileged:
            priv = b.privileged.copy()
            for k, d in enumerate(infos):
                d["privileged"] = priv[k]
        for k in np.flatnonzero(dones) if n_ended else ():
            k = int(k)
            end = self._core.take_end(k)
            if end is not None:
                reason, metrics = end
                if reason is not None:
                    infos[k]["terminated_reason"] = reason
                infos[k]["metrics"] = metrics
            infos[k]["terminal_observation"] = b.final_obs[k].copy()
            self.reset_infos[k] = {}
            self._streams.draw(k)  # the seed the core just reset member k with
            self._next_seeds[k] = self._streams.peek(k)
        return b.obs.copy(), b.reward.astype(np.float32), dones, infos

    def close(self) -> None:
        self.closed = True

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        return list(self._get_indices(indices))

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Per member of ``indices``, as ``DummyVecEnv.get_attr``."""
        return [self._members.get(k, attr_name) for k in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Sets ``value`` on every member of ``indices``, as ``DummyVecEnv.set_attr``."""
        for k in self._indices(indices):
            self._members.set(k, attr_name, value)
            self._next_seeds[k] = self._streams.peek(k)  # from the new generator

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        """Per member of ``indices``: the attribute called with the arguments if callable."""
        out = []
        for k in self._indices(indices):
            value = self._members.get(k, method_name)
            out.append(value(*method_args, **method_kwargs) if callable(value) else value)
        return out

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]
