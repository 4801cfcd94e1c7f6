"""Type stubs of the Rust extension ``uam_gym._core`` (``rust_env/src/python.rs``); checked
against the built module by ``mypy.stubtest`` in the tests."""

import os
from collections.abc import Sequence
from typing import Any, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "DEFAULT_AUTHORITY",
    "DEFAULT_GAIN_RANGE",
    "DEFAULT_REWARD_WEIGHTS",
    "D_HAT_SCALE",
    "EPS1_SCALE",
    "EPS2_SCALE",
    "ERR_CLIP",
    "INFO_ROWS",
    "NDOF",
    "OBS_CLIP",
    "OBS_DIM",
    "STATE_NAMES",
    "AgentBatch",
    "AgentEnv",
    "ConfigError",
    "__version__",
    "coriolis",
    "default_scenario",
    "energy",
    "forward_dynamics",
    "gravity",
    "make_agent_config",
    "mass_matrix",
    "reproduce",
    "run_scenario",
    "validate_scenario",
]

__version__: str
OBS_DIM: int
INFO_ROWS: int
NDOF: int
EPS1_SCALE: float
EPS2_SCALE: float
D_HAT_SCALE: float
OBS_CLIP: float
ERR_CLIP: float
DEFAULT_AUTHORITY: list[float]
DEFAULT_GAIN_RANGE: list[float]
DEFAULT_REWARD_WEIGHTS: dict[str, float]
STATE_NAMES: list[str]

class ConfigError(ValueError):
    """An invalid configuration value; the message starts with the dotted field path."""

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
def validate_scenario(json: str) -> str: ...
def run_scenario(json: str, seed: int | None = None) -> dict[str, Any]: ...
def reproduce(
    out: str | os.PathLike[str] | None = None,
    *,
    duration: float | None = None,
    s_hold: float | None = None,
    post_ta: str | None = None,
    estimators: Sequence[str] | None = None,
    scenario: dict[str, Any] | str | os.PathLike[str] | None = None,
) -> dict[str, Any]: ...
def make_agent_config(
    mode: str,
    agent_period: Any,
    authority: Any = None,
    gain_range: Any = None,
    reward_weights: Any = None,
) -> str: ...

@final
class AgentEnv:
    def __new__(cls, config_json: str, scenario_json: str) -> AgentEnv: ...
    @property
    def act_dim(self) -> int: ...
    @property
    def substeps(self) -> int: ...
    @property
    def t(self) -> float: ...
    @property
    def seed(self) -> int: ...
    def reset(
        self, seed: int, scenario_json: str | None = None
    ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]: ...
    def step(
        self, action: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, Any]]: ...
    def metrics(self) -> dict[str, Any]: ...
    def xi(self) -> npt.NDArray[np.float64]: ...
    def xi_dot(self) -> npt.NDArray[np.float64]: ...
    def body_params(self) -> dict[str, Any]: ...
    def reference_path(self, n: int = 200) -> npt.NDArray[np.float64]: ...
    def scenario_json(self) -> str: ...
    def config_json(self) -> str: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    @staticmethod
    def _restore(
        config_json: str,
        base_json: str,
        current_json: str | None,
        seed: int,
        started: bool,
        actions: list[float],
    ) -> AgentEnv: ...

@final
class AgentBatch:
    def __new__(cls, config_json: str, scenario_json: str, num_envs: int) -> AgentBatch: ...
    def __len__(self) -> int: ...
    @property
    def act_dim(self) -> int: ...
    def reset(
        self,
        seeds: npt.NDArray[np.uint64],
        mask: npt.NDArray[np.bool_] | None,
        scenario_json: str | None,
        obs: npt.NDArray[np.float32],
        reward: npt.NDArray[np.float64],
        terminated: npt.NDArray[np.bool_],
        truncated: npt.NDArray[np.bool_],
        info: npt.NDArray[np.float64],
        rule_count: npt.NDArray[np.int64],
    ) -> None: ...
    def step(
        self,
        actions: npt.ArrayLike,
        seeds: npt.NDArray[np.uint64],
        mask: npt.NDArray[np.bool_] | None,
        obs: npt.NDArray[np.float32],
        reward: npt.NDArray[np.float64],
        terminated: npt.NDArray[np.bool_],
        truncated: npt.NDArray[np.bool_],
        info: npt.NDArray[np.float64],
        rule_count: npt.NDArray[np.int64],
        final_obs: npt.NDArray[np.float32] | None = None,
    ) -> int: ...
    def take_end(self, k: int) -> tuple[str | None, dict[str, Any]] | None: ...
    def xi(self, k: int) -> npt.NDArray[np.float64]: ...
    def seed(self, k: int) -> int: ...
    def xi_dot(self, k: int) -> npt.NDArray[np.float64]: ...
    def t(self, k: int) -> float: ...
    def body_params(self, k: int) -> dict[str, Any]: ...
    def scenario_json(self, k: int) -> str: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
