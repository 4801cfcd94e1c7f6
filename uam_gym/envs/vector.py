"""The vector environments: N copies stepped inside Rust in one call, in parallel, with the
interpreter released (``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")``).

Autoreset follows Gymnasium 1.x ``NEXT_STEP``: the step after an episode ends resets that
environment (reward 0, both flags false) instead of stepping it. Seeding follows Gymnasium's
convention: ``reset(seed=s)`` seeds environment k with ``s + k``, and environment k then runs
exactly as a single environment reset with seed ``s + k``, episode after episode.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import EnvSpec
from gymnasium.error import ClosedEnvironmentError
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from uam_gym import _config, _core
from uam_gym.envs import _episode
from uam_gym.envs.batch import (
    ACT_INFO_LAYOUT,
    INFO_KEYS,
    ROTOR_KEYS,
    Buffers,
    Members,
    SeedStreams,
    check_num_envs,
    seed_list,
)


def _fill_info(infos: dict[str, Any], extra: dict[str, Any], k: int) -> bool:
    """Member ``k``'s ``extra`` written into the arrays ``VectorEnv._add_info`` made for an
    earlier member, as ``_add_info`` writes them (value at ``k``, mask ``_key`` at ``k``);
    ``False`` if some key has no array yet (``_add_info`` must make it: what was written so far
    it writes again, to the same values)."""
    for key, value in extra.items():
        mask = infos.get(f"_{key}")
        if mask is None:
            return False
        if isinstance(value, dict):
            sub = infos.get(key)
            if not isinstance(sub, dict) or not _fill_info(sub, value, k):
                return False
        else:
            infos[key][k] = value
        mask[k] = True
    return True


class UAMVectorEnv(VectorEnv):
    """N aerial-manipulator environments stepped in parallel in Rust.

    Members behave exactly as the single environments (see ``uam_gym.envs.single.UAMResidualEnv``
    for spaces, reward, keywords); this class adds ``num_envs`` (an integer >= 1),
    ``max_episode_steps`` (the episode length in agent steps, as ``gym.make(id,
    max_episode_steps=N)`` gives each member of ``make_vec(..., vectorization_mode="sync")``;
    default the scenario's) and ``copy`` (default True: return copies of the preallocated
    output buffers, as ``SyncVectorEnv`` does; False returns the buffers themselves,
    overwritten by the next call).

    ``call`` / ``get_attr`` / ``set_attr`` work per member as in ``SyncVectorEnv``; members are
    rows of the Rust batch, not objects, and know ``MEMBER_ATTRS`` (``set_attr``:
    ``np_random``). After ``close()`` ``step`` and ``reset`` raise ``ClosedEnvironmentError``.

    ``info`` follows the Gymnasium vector convention: ``info["eps1"]`` is ``(N, 8)`` with the
    mask ``info["_eps1"]`` (likewise ``eps2``, ``d``, ``d_hat``, ``tau``, ``tau_applied``);
    ``info["saturated"]`` is ``(N,)`` bool; with rotors ``info["rotor_thrust"]`` and
    ``info["rotor_command"]`` are ``(N, R)`` float64, ``R`` the largest rotor count of the
    members reported (6 hexarotor, 4 quadrotor; at most ``_core.MAX_ROTORS``), zero-padded,
    their masks True for the members with rotors; on the quadrotor
    ``info["commanded_attitude"]`` is ``(N, 3)``. Without rotors (the ideal actuation) the
    rotor keys are absent, as in ``SyncVectorEnv``. At an episode's end ``info["metrics"]``
    and ``info["terminated_reason"]`` (with their masks) are set for the members that ended.
    Infos, observations and flags equal those of ``gym.make_vec(id, N,
    vectorization_mode="sync")`` bit for bit (a test checks it).

    ``reset(options=...)`` takes ``"scenario"`` (as the single environment) and Gymnasium's
    ``"reset_mask"``. The vector environment does not render. It pickles its configuration
    and seed streams, not its episodes: an unpickled copy must be ``reset()`` before
    stepping.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": [],
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }
    _mode: ClassVar[str]

    def __init__(self, num_envs: int = 1, *, copy: bool = True, **kwargs: Any) -> None:
        if kwargs.get("render_mode") is not None:
            raise _config.config_error(
                "render_mode", "the vector environment does not render: allowed None"
            )
        kwargs.pop("render_mode", None)
        num_envs = check_num_envs(num_envs)
        self._max_steps = _episode.check(kwargs.pop("max_episode_steps", None))
        self._settings = _config.settings(self._mode, kwargs)
        self._settings.scenario = self._episode_scenario(self._settings.scenario)
        self._core = _core.AgentBatch(
            self._settings.config, self._settings.scenario, int(num_envs)
        )
        self.num_envs = int(num_envs)
        self.copy = copy
        self.render_mode = None
        self.single_action_space = spaces.Box(-1.0, 1.0, (self._core.act_dim,), np.float32)
        self.single_observation_space = spaces.Box(
            -_core.OBS_CLIP, _core.OBS_CLIP, (self._core.obs_dim,), np.float32
        )
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._buf = Buffers.allocate(self.num_envs, self._core.obs_dim)
        self._privileged = bool(self._settings.config.to_dict()["privileged"])
        self._streams = SeedStreams(self.num_envs)
        self._autoreset = np.zeros(self.num_envs, np.bool_)
        self._n_autoreset = 0
        # The "_key" masks of a full step: the same read-only rows every step.
        self._all_present = np.ones((len(INFO_KEYS) + 1, self.num_envs), np.bool_)
        self._all_present.flags.writeable = False
        self._never_saturated = np.zeros(self.num_envs, np.bool_)
        self._never_saturated.flags.writeable = False
        self._members = Members(
            type(self).__name__,
            self._core,
            self._streams,
            (self.single_action_space, self.single_observation_space),
        )
        self._members.agent_period = self.agent_period
        self._members.max_episode_steps = self.max_episode_steps
        # Lend the actuation buffers only while some member can have rotors.
        self._actuated = bool(self._core.actuated)

    def _episode_scenario(self, scenario: Any) -> Any:
        # max_episode_steps sets the length of every episode (as a TimeLimit does for the
        # single environment, see uam_gym.envs._episode).
        if scenario is None or self._max_steps is None:
            return scenario
        return _episode.with_steps(self._settings.config, scenario, self._max_steps)

    @property  # type: ignore[override]
    def spec(self) -> EnvSpec | None:
        """The ``EnvSpec`` ``make_vec`` set, with ``max_episode_steps`` the episode's length."""
        return _episode.spec_with_length(self.__dict__.get("_spec"), self.max_episode_steps)

    @spec.setter
    def spec(self, value: EnvSpec | None) -> None:
        self._spec = value

    @property
    def agent_period(self) -> float:
        """Seconds of simulated time per step."""
        return self._settings.config.agent_period

    @property
    def max_episode_steps(self) -> int:
        """Agent steps of an episode of the base scenario (``max_episode_steps`` if given)."""
        return _episode.episode_steps(self._settings.config, self._settings.scenario)

    def _check_open(self) -> None:
        if self.closed:
            raise ClosedEnvironmentError(
                f"{type(self).__name__} is closed: create a new one to step or reset"
            )

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """Per member, as ``SyncVectorEnv.call``: the attribute ``name`` of each member, called
        with ``args``/``kwargs`` if it is callable. Members know ``MEMBER_ATTRS``."""
        results = []
        for k in range(self.num_envs):
            value = self._members.get(k, name)
            results.append(value(*args, **kwargs) if callable(value) else value)
        return tuple(results)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """Per member, as ``SyncVectorEnv.get_attr`` (which is ``call(name)``: methods are
        called)."""
        return self.call(name)

    def set_attr(self, name: str, values: list[Any] | tuple[Any, ...] | Any) -> None:
        """As ``SyncVectorEnv.set_attr``: a list or tuple gives one value per member, anything
        else is set on every member. Settable: ``SETTABLE_ATTRS``."""
        if not isinstance(values, list | tuple):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(
                "Values must be a list or tuple with length equal to the number of "
                f"environments. Got `{len(values)}` values for {self.num_envs} environments."
            )
        for k, value in enumerate(values):
            self._members.set(k, name, value)

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Resets every member (or those of ``options["reset_mask"]``); ``seed`` as in
        Gymnasium (``s`` gives member k the seed ``s + k``). ``options["scenario"]`` as in the
        single environment, for every member reset."""
        self._check_open()
        n = self.num_envs
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is not None:
            mask = np.asarray(mask)
            if mask.shape != (n,) or mask.dtype != np.bool_:
                raise ValueError(
                    f"options['reset_mask'] must be a bool array of shape ({n},), "
                    f"got {mask.dtype} {mask.shape}"
                )
        scenario = self._episode_scenario(_config.reset_scenario(self._settings, options))
        seeds = seed_list(seed, n)
        members = range(n) if mask is None else np.flatnonzero(mask)
        for k in members:
            self._streams.seed(int(k), seeds[k])
            self._streams.draw(int(k))
        self._core.reset(self._streams.seeds, mask, scenario, self._buf, actuation=True)
        self._actuated = bool(self._core.actuated)
        if mask is None:
            self._autoreset[:] = False
        else:
            self._autoreset[mask] = False
        self._n_autoreset = int(self._autoreset.sum())
        return self._result_obs(), self._infos(mask)

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Steps every member; a member whose episode ended at the previous step is reset
        instead (``NEXT_STEP``). Actions: shape ``(num_envs, act_dim)``, finite, clipped to
        ``[-1, 1]``."""
        self._check_open()
        b = self._buf
        if self._n_autoreset:
            for k in np.flatnonzero(self._autoreset):
                self._streams.draw(int(k))
        self._n_autoreset = self._core.step(
            actions, self._streams.seeds, self._autoreset, b, actuation=self._actuated
        )
        infos = self._infos(None)
        np.logical_or(b.terminated, b.truncated, out=self._autoreset)
        if self._n_autoreset:
            for k in np.flatnonzero(self._autoreset):
                end = self._core.take_end(int(k))
                if end is None:
                    continue
                reason, metrics = end
                extra: dict[str, Any] = {"metrics": metrics}
                if reason is not None:
                    extra["terminated_reason"] = reason
                # Gymnasium's _add_info builds the arrays at the first member with a key;
                # later members only fill their slots (its per-call cost, a fresh zero mask
                # per key, was a tenth of a step on levels where episodes end every few steps).
                if not _fill_info(infos, extra, int(k)):
                    infos = self._add_info(infos, extra, int(k))
        if self.copy:
            return (
                b.obs.copy(),
                b.reward.copy(),
                b.terminated.copy(),
                b.truncated.copy(),
                infos,
            )
        return b.obs, b.reward, b.terminated, b.truncated, infos

    def _result_obs(self) -> np.ndarray:
        return self._buf.obs.copy() if self.copy else self._buf.obs

    def _infos(self, mask: np.ndarray | None) -> dict[str, Any]:
        b = self._buf
        if mask is None:
            present = self._all_present
        else:
            present = np.empty((len(INFO_KEYS) + 1, self.num_envs), np.bool_)
            present[:] = mask
        info = b.info.transpose(1, 0, 2).copy()
        rc = b.rule_count.copy()
        if mask is not None:
            info[:, ~mask] = 0.0
            rc[~mask] = 0
        infos: dict[str, Any] = {}
        for row, key in enumerate(INFO_KEYS):
            infos[key] = info[row]
            infos[f"_{key}"] = present[row]
        infos["rule_count"] = rc
        infos["_rule_count"] = present[-1]
        if self._privileged:
            priv = b.privileged.copy()
            if mask is not None:
                priv[~mask] = 0.0
            infos["privileged"] = priv
            infos["_privileged"] = present[-1]
        if self._actuated:
            self._actuation_infos(infos, mask, present[-1])
        else:
            # The ideal actuation never saturates: a shared read-only row, as the masks.
            infos["saturated"] = self._never_saturated
            infos["_saturated"] = present[-1]
        return infos

    def _actuation_infos(
        self, infos: dict[str, Any], mask: np.ndarray | None, present: np.ndarray
    ) -> None:
        # saturated: every member; the rotor keys for the members with rotors, sized by the
        # largest rotor count (zero-padded); commanded_attitude for the quadrotor members.
        b = self._buf
        flags = b.actuation_flags
        saturated = flags[:, 2] != 0
        rotors = flags[:, 0]
        has = rotors > 0
        if mask is not None:
            saturated &= mask
            has &= mask
        infos["saturated"] = saturated
        infos["_saturated"] = present
        if not has.any():
            return
        width = int(rotors[has].max())
        block = b.actuation.copy()
        block[~has] = 0.0
        for key in ROTOR_KEYS:
            lo = ACT_INFO_LAYOUT[key][0]
            infos[key] = block[:, lo : lo + width]
            infos[f"_{key}"] = has
        attitude = has & (flags[:, 1] != 0)
        if attitude.any():
            lo, hi = ACT_INFO_LAYOUT["commanded_attitude"]
            infos["commanded_attitude"] = block[:, lo:hi]
            infos["_commanded_attitude"] = attitude


class UAMResidualVectorEnv(UAMVectorEnv):
    """Vector ``uam_gym/UAMResidual-v0`` (see ``UAMResidualEnv`` and ``UAMVectorEnv``)."""

    _mode = "residual"


class UAMGainsVectorEnv(UAMVectorEnv):
    """Vector ``uam_gym/UAMGains-v0`` (see ``UAMGainsEnv`` and ``UAMVectorEnv``)."""

    _mode = "gains"


class UAMDirectVectorEnv(UAMVectorEnv):
    """Vector ``uam_gym/UAMDirect-v0`` (see ``UAMDirectEnv`` and ``UAMVectorEnv``)."""

    _mode = "direct"
