"""The batch plumbing shared by the vector environments (Gymnasium's and SB3's) and the
benchmark: the named output buffers of ``_core.AgentBatch`` (:class:`Buffers`), one seed
stream per member (:class:`SeedStreams`) and the members' attributes (:class:`Members`).

The buffers are declared once, in the core (``_core.BATCH_OUTPUTS``: name, dtype, shape per
member, when lent); :class:`Buffers` allocates them from that declaration and checks at
construction that its fields are the core's, and the batch reads them from it by name.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.utils import seeding

from uam_gym import _config, _core

INFO_KEYS: tuple[str, ...] = tuple(_core.INFO_KEYS)
#: The actuation info block's slices (``rotor_thrust``, ``rotor_command``,
#: ``commanded_attitude``); the rotor slices hold ``MAX_ROTORS`` entries, cut to the count.
ACT_INFO_LAYOUT: dict[str, tuple[int, int]] = dict(_core.ACT_INFO_LAYOUT)
ROTOR_KEYS = ("rotor_thrust", "rotor_command")
OBS_BUFFERS: tuple[str, ...] = tuple(_core.OBS_BUFFERS)


def _draw(rng: np.random.Generator) -> int:
    # The same draw as UAMEnv.reset, so that vector member k == single env seeded s + k.
    return int(rng.integers(2**63))


@dataclasses.dataclass(eq=False)
class Buffers:
    """The preallocated outputs of a Rust batch (C-contiguous, reused every call), one
    field per entry of ``_core.BATCH_OUTPUTS``; ``AgentBatch.reset`` / ``step`` take the
    object and write into its fields by name."""

    obs: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    info: np.ndarray
    rule_count: np.ndarray
    #: The last observation of an episode that ended in a same-step (SB3) step.
    final_obs: np.ndarray
    #: Written only when lent (some member has rotors): the ideal path copies nothing.
    actuation: np.ndarray
    actuation_flags: np.ndarray
    #: Written only when the configuration asks for it (``privileged=True``).
    privileged: np.ndarray

    def __post_init__(self) -> None:
        names = tuple(f.name for f in dataclasses.fields(self))
        core = tuple(name for name, *_ in _core.BATCH_OUTPUTS)
        if names != core:
            raise TypeError(f"Buffers has the fields {names}; the core's batch writes {core}")

    @classmethod
    def allocate(cls, n: int, obs_dim: int = _core.OBS_DIM) -> Buffers:
        """Zeroed buffers for ``n`` members, of the core's dtypes and shapes; the rows of
        ``_core.OBS_BUFFERS`` hold ``obs_dim`` entries (the batch's ``obs_dim``)."""
        return cls(**{name: np.zeros((n, *([obs_dim] if name in OBS_BUFFERS else shape)),
                                     np.dtype(dtype))
                      for name, dtype, shape, _ in _core.BATCH_OUTPUTS})

    def member_actuation(self, k: int, actuated: bool) -> dict[str, Any]:
        """Member k's actuation keys as the single environment's ``info`` has them."""
        if not actuated:
            return {"saturated": False}
        rotors, attitude, saturated = self.actuation_flags[k].tolist()
        out: dict[str, Any] = {"saturated": bool(saturated)}
        if rotors:
            row = self.actuation[k]
            for key in ROTOR_KEYS:
                lo = ACT_INFO_LAYOUT[key][0]
                out[key] = row[lo : lo + rotors].copy()
            if attitude:
                lo, hi = ACT_INFO_LAYOUT["commanded_attitude"]
                out["commanded_attitude"] = row[lo:hi].copy()
        return out


class SeedStreams:
    """One generator per member, as each single environment has its ``np_random``, and the
    seeds drawn from them (``seeds``: the batch's input, each member's next episode)."""

    def __init__(self, n: int) -> None:
        self.rngs: list[np.random.Generator | None] = [None] * n
        self.seeds = np.zeros(n, np.uint64)

    def seed(self, k: int, seed: int | None) -> None:
        if seed is not None or self.rngs[k] is None:
            self.rngs[k] = seeding.np_random(seed)[0]

    def generator(self, k: int) -> np.random.Generator:
        """Member k's generator (created unseeded on first use, as ``Env.np_random``)."""
        rng = self.rngs[k]
        if rng is None:
            rng = self.rngs[k] = seeding.np_random()[0]
        return rng

    def draw(self, k: int) -> int:
        """Member k's next episode seed, drawn into ``seeds[k]``."""
        seed = self.seeds[k] = _draw(self.generator(k))
        return seed

    def peek(self, k: int) -> int:
        """The number the next ``draw(k)`` will return, without drawing it."""
        rng = self.generator(k)
        bits = type(rng.bit_generator)()
        bits.state = rng.bit_generator.state
        return _draw(np.random.Generator(bits))


def check_num_envs(num_envs: Any) -> int:
    """``num_envs`` as an int, or a ``ConfigError`` naming it."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer):
        raise _config.config_error("num_envs", f"got {num_envs!r}: allowed an integer >= 1")
    if num_envs < 1:
        # The core's message (it would refuse 0 itself; a negative count cannot reach it).
        raise _config.config_error(
            "num_envs", f"a batch needs at least one environment: allowed >= 1, got {num_envs}"
        )
    return int(num_envs)


#: What ``get_attr`` / ``call`` (SB3: ``get_attr`` / ``env_method``) read of a member. Members
#: are rows of the Rust batch, not environment objects: these are the single environment's
#: attributes and methods the batch holds per member.
MEMBER_ATTRS = (
    "action_space",
    "agent_period",
    "body_params",
    "episode_seed",
    "max_episode_steps",
    "np_random",
    "observation_space",
    "render_mode",
    "scenario",
    "state",
    "t",
)
#: What ``set_attr`` writes (a member's generator, as ``env.np_random = g`` does).
SETTABLE_ATTRS = ("np_random",)


class Members:
    """Per-member attributes of a batch (shared by the Gymnasium and SB3 vector envs)."""

    def __init__(self, owner: str, core: Any, streams: SeedStreams, spaces_: tuple) -> None:
        self.owner = owner
        self.core = core
        self.streams = streams
        self.action_space, self.observation_space = spaces_
        self.agent_period = 0.0
        self.max_episode_steps = 0

    def get(self, k: int, name: str) -> Any:
        if name == "np_random":
            return self.streams.generator(k)
        if name == "episode_seed":
            return int(self.core.seed(k))
        if name == "render_mode":
            return None
        if name == "t":
            return float(self.core.t(k))
        # Methods, as the single environment's (bound to member k).
        if name == "state":
            return lambda: (self.core.xi(k), self.core.xi_dot(k))
        if name == "body_params":
            return lambda: self.core.body_params(k)
        if name == "scenario":
            return lambda: self.core.scenario(k).to_dict()
        if name in MEMBER_ATTRS:
            return getattr(self, name)
        raise AttributeError(
            f"{self.owner} members have no attribute {name!r}: allowed "
            f"{', '.join(repr(a) for a in MEMBER_ATTRS)}"
        )

    def set(self, k: int, name: str, value: Any) -> None:
        if name not in SETTABLE_ATTRS:
            raise AttributeError(
                f"{self.owner} members cannot set {name!r}: allowed "
                f"{', '.join(repr(a) for a in SETTABLE_ATTRS)}"
            )
        if not isinstance(value, np.random.Generator):
            raise ValueError(f"np_random: got {type(value).__name__}: allowed a numpy Generator")
        self.streams.rngs[k] = value


def seed_list(seed: int | Sequence[int | None] | None, n: int) -> list[int | None]:
    """Gymnasium's vector seeding: None, an int ``s`` (member k gets ``s + k``) or a list."""
    if seed is None:
        return [None] * n
    if isinstance(seed, int | np.integer):
        return [int(seed) + k for k in range(n)]
    seeds = list(seed)
    if len(seeds) != n:
        raise ValueError(
            f"seed: a list of seeds must have num_envs = {n} entries, got {len(seeds)}"
        )
    return seeds
