"""Type stubs of the Rust extension ``uam_gym._core`` (``rust_env/src/python.rs``); checked
against the built module by ``mypy.stubtest`` in the tests."""

import os
from collections.abc import Sequence
from typing import Any, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "ACTION_DIMS",
    "ACTION_MODES",
    "ACT_FLAGS",
    "ACT_INFO_LAYOUT",
    "ACT_INFO_LEN",
    "BATCH_OUTPUTS",
    "DEFAULT_ACTION_HISTORY_ACTUATED",
    "DEFAULT_AGENT_CONFIG",
    "DEFAULT_AUTHORITY",
    "DEFAULT_GAIN_RANGE",
    "DEFAULT_GAMMA",
    "DEFAULT_LAW_GAINS",
    "DEFAULT_REWARD_WEIGHTS",
    "DIRECT_FORCE_BOX",
    "DISTURBANCE_FAMILIES",
    "D_HAT_SCALE",
    "EPISODE_STEPS",
    "EPS1_SCALE",
    "EPS2_SCALE",
    "ERR_CLIP",
    "ESTIMATORS",
    "HARDWARE_REWARD_WEIGHTS",
    "INFO_KEYS",
    "INFO_ROWS",
    "LAWS",
    "LEGACY_REWARD_WEIGHTS",
    "LEVEL_AUTHORITY",
    "MAX_ACTION_HISTORY",
    "MAX_ROTORS",
    "NDOF",
    "OBS_ACTUATION_LEN",
    "OBS_ATTITUDE_LEN",
    "OBS_BUFFERS",
    "OBS_CLIP",
    "OBS_DIM",
    "OBS_LAYOUT",
    "PAPER_BODIES",
    "PAPER_GAINS",
    "PAPER_GAMMA",
    "POST_TA",
    "PRESETS",
    "PRIV_LAYOUT",
    "PRIV_LEN",
    "REFERENCE_PATH_SAMPLES",
    "STATE_NAMES",
    "AgentBatch",
    "AgentConfig",
    "AgentEnv",
    "ConfigError",
    "Scenario",
    "__version__",
    "coriolis",
    "default_scenario",
    "energy",
    "forward_dynamics",
    "gravity",
    "law_gap",
    "mass_matrix",
    "reproduce",
    "rotor_geometry",
    "rotor_open_loop",
    "run_scenario",
]

__version__: str
OBS_DIM: int
OBS_LAYOUT: dict[str, tuple[int, int]]
INFO_ROWS: int
INFO_KEYS: list[str]
NDOF: int
MAX_ROTORS: int
ACT_INFO_LEN: int
ACT_FLAGS: int
ACT_INFO_LAYOUT: dict[str, tuple[int, int]]
STATE_NAMES: list[str]
EPS1_SCALE: float
EPS2_SCALE: float
D_HAT_SCALE: float
OBS_CLIP: float
ERR_CLIP: float
ACTION_MODES: list[str]
ACTION_DIMS: dict[str, int]
DEFAULT_AUTHORITY: list[float]
DEFAULT_GAIN_RANGE: list[list[float]]
DEFAULT_REWARD_WEIGHTS: dict[str, float | str]
LEGACY_REWARD_WEIGHTS: dict[str, float | str]
HARDWARE_REWARD_WEIGHTS: dict[str, float | str]
LEVEL_AUTHORITY: dict[str, list[float]]
DIRECT_FORCE_BOX: list[float]
OBS_ACTUATION_LEN: int
OBS_ATTITUDE_LEN: int
MAX_ACTION_HISTORY: int
DEFAULT_ACTION_HISTORY_ACTUATED: int
PRIV_LAYOUT: dict[str, tuple[int, int]]
PRIV_LEN: int
OBS_BUFFERS: list[str]
DEFAULT_AGENT_CONFIG: dict[str, Any]
EPISODE_STEPS: int
#: The batch's output buffers: (name, dtype, shape per environment, when lent).
BATCH_OUTPUTS: list[tuple[str, str, list[int], str]]
REFERENCE_PATH_SAMPLES: int
ESTIMATORS: list[str]
POST_TA: list[str]
LAWS: list[str]
DEFAULT_LAW_GAINS: dict[str, dict[str, Any]]
PRESETS: list[str]
DISTURBANCE_FAMILIES: list[str]
PAPER_GAINS: dict[str, Any]
PAPER_BODIES: dict[str, Any]
PAPER_GAMMA: list[float]
DEFAULT_GAMMA: list[float]

class ConfigError(ValueError):
    """An invalid setting; the message starts with the value's location."""

    loc: tuple[str | int, ...]
    field: str

def mass_matrix(
    xi: npt.ArrayLike, params: dict[str, Any] | None = None
) -> npt.NDArray[np.float64]: ...
def coriolis(
    xi: npt.ArrayLike, xi_dot: npt.ArrayLike, params: dict[str, Any] | None = None
) -> npt.NDArray[np.float64]: ...
def gravity(xi: npt.ArrayLike, params: dict[str, Any] | None = None) -> npt.NDArray[np.float64]: ...
def energy(
    xi: npt.ArrayLike, xi_dot: npt.ArrayLike, params: dict[str, Any] | None = None
) -> float: ...
def forward_dynamics(
    xi: npt.ArrayLike,
    xi_dot: npt.ArrayLike,
    f: npt.ArrayLike,
    params: dict[str, Any] | None = None,
) -> npt.NDArray[np.float64]: ...
def default_scenario(name: str) -> str: ...
def law_gap(
    scenario: Scenario | str | dict[str, Any], seed: int, base: str = "paper", from_t: float = 0.0
) -> dict[str, Any]: ...
def rotor_geometry(scenario: Scenario | str | dict[str, Any]) -> dict[str, Any]: ...
def run_scenario(
    scenario: Scenario | str | dict[str, Any], seed: int | None = None
) -> dict[str, Any]: ...
def rotor_open_loop(
    scenario: Scenario | str | dict[str, Any],
    rotor_commands: npt.ArrayLike,
    servo_commands: npt.ArrayLike,
    seed: int | None = None,
) -> dict[str, Any]: ...
def reproduce(
    out: str | os.PathLike[str] | None = None,
    *,
    duration: float | None = None,
    s_hold: float | None = None,
    post_ta: str | None = None,
    estimators: Sequence[str] | None = None,
    scenario: Scenario | dict[str, Any] | str | os.PathLike[str] | None = None,
) -> dict[str, Any]: ...

@final
class Scenario:
    def __new__(
        cls,
        spec: Scenario | str | dict[str, Any] | None = None,
        overlay: dict[str, Any] | None = None,
    ) -> Scenario: ...
    def to_dict(self) -> dict[str, Any]: ...
    def to_json(self) -> str: ...
    def to_toml(self) -> str: ...
    @property
    def name(self) -> str: ...
    @property
    def seed(self) -> int: ...
    @property
    def duration(self) -> float: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    def __eq__(self, value: object, /) -> bool: ...

@final
class AgentConfig:
    def __new__(cls, settings: AgentConfig | dict[str, Any] | None = None) -> AgentConfig: ...
    def to_dict(self) -> dict[str, Any]: ...
    @property
    def agent_period(self) -> float: ...
    @property
    def mode(self) -> str: ...
    @property
    def act_dim(self) -> int | None: ...
    def interface(self, scenario: _ScenarioLike) -> dict[str, Any]: ...
    def substeps(self, scenario: _ScenarioLike) -> int: ...
    def episode_steps(self, scenario: _ScenarioLike) -> int: ...
    def episode_duration(self, scenario: _ScenarioLike, steps: int) -> float: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    def __eq__(self, value: object, /) -> bool: ...

_ScenarioLike = Scenario | str | dict[str, Any]
_ConfigLike = AgentConfig | dict[str, Any]
# The batch's output buffers: an object with one attribute per entry of BATCH_OUTPUTS
# (uam_gym.envs.batch.Buffers).
_BatchBuffers = Any

@final
class AgentEnv:
    def __new__(cls, config: _ConfigLike, scenario: _ScenarioLike) -> AgentEnv: ...
    @property
    def act_dim(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    def interface(self) -> dict[str, Any]: ...
    @property
    def substeps(self) -> int: ...
    @property
    def episode_steps(self) -> int: ...
    @property
    def t(self) -> float: ...
    @property
    def seed(self) -> int: ...
    @property
    def config(self) -> AgentConfig: ...
    def reset(
        self, seed: int, scenario: _ScenarioLike | None = None
    ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]: ...
    def step(
        self, action: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, Any]]: ...
    def metrics(self) -> dict[str, Any]: ...
    def xi(self) -> npt.NDArray[np.float64]: ...
    def xi_dot(self) -> npt.NDArray[np.float64]: ...
    def body_params(self) -> dict[str, Any]: ...
    def reference_path(self, n: int = ...) -> npt.NDArray[np.float64]: ...
    def scenario(self) -> Scenario: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    @staticmethod
    def _restore(
        config: _ConfigLike,
        base: _ScenarioLike,
        current: _ScenarioLike | None,
        seed: int,
        started: bool,
        actions: list[float],
    ) -> AgentEnv: ...

@final
class AgentBatch:
    def __new__(cls, config: _ConfigLike, scenario: _ScenarioLike, num_envs: int) -> AgentBatch: ...
    def __len__(self) -> int: ...
    @property
    def act_dim(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    def interface(self) -> dict[str, Any]: ...
    @property
    def episode_steps(self) -> int: ...
    @property
    def actuated(self) -> bool: ...
    @property
    def config(self) -> AgentConfig: ...
    def reset(
        self,
        seeds: npt.NDArray[np.uint64],
        mask: npt.NDArray[np.bool_] | None,
        scenario: _ScenarioLike | None,
        out: _BatchBuffers,
        actuation: bool = False,
    ) -> None: ...
    def step(
        self,
        actions: npt.ArrayLike,
        seeds: npt.NDArray[np.uint64],
        mask: npt.NDArray[np.bool_] | None,
        out: _BatchBuffers,
        actuation: bool = False,
    ) -> int: ...
    def take_end(self, k: int) -> tuple[str | None, dict[str, Any]] | None: ...
    def xi(self, k: int) -> npt.NDArray[np.float64]: ...
    def seed(self, k: int) -> int: ...
    def xi_dot(self, k: int) -> npt.NDArray[np.float64]: ...
    def t(self, k: int) -> float: ...
    def body_params(self, k: int) -> dict[str, Any]: ...
    def scenario(self, k: int) -> Scenario: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
