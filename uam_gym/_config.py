"""The package's names and defaults, and the keyword routing.

Every name list and default the Python layer uses is here, read from ``_core`` where the core
has it (the levels, estimators, post-``t_a`` modes, state names, action modes and their
dimensions), so that nothing is typed twice.

Keyword routing: which environment keyword goes into which part of the scenario or the
agent configuration. The Rust core reads the result once into its typed structs and
validates it once; its ``ConfigError`` (a ``ValueError``) carries ``.loc`` (a tuple such as
``("controller", "t_a")``) and ``.field`` (``"controller.t_a"``) and states the allowed range.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from uam_gym import _core
from uam_gym._core import ConfigError

#: The levels (scenario presets): the paper, its randomised family, the graded suite.
SCENARIOS: tuple[str, ...] = tuple(_core.PRESETS)
#: The levels ``uam-gym evaluate`` runs by default.
DEFAULT_LEVELS: tuple[str, ...] = ("paper", "randomized")
ESTIMATORS: tuple[str, ...] = tuple(_core.ESTIMATORS)
POST_TA: tuple[str, ...] = tuple(_core.POST_TA)
#: The control laws (``scenario["controller"]["law"]``, keyword ``controller``), the default
#: (the paper's) first.
LAWS: tuple[str, ...] = tuple(_core.LAWS)
#: The generalised coordinates, in the order of every per-state array.
STATES: tuple[str, ...] = tuple(_core.STATE_NAMES)

RESIDUAL_ID = "uam_gym/UAMResidual-v0"
GAINS_ID = "uam_gym/UAMGains-v0"
DIRECT_ID = "uam_gym/UAMDirect-v0"
#: The registered environment ids and the core's action mode of each.
ENV_MODES: dict[str, str] = {RESIDUAL_ID: "residual", GAINS_ID: "gains", DIRECT_ID: "direct"}
ENV_IDS: tuple[str, ...] = tuple(ENV_MODES)
#: The environment id of each action mode (``uam-gym train --env``).
MODE_IDS: dict[str, str] = {m: i for i, m in ENV_MODES.items()}
#: The environment whose action space has each dimension, for an SB3 policy without a
#: training record naming its ``env_id`` (the residual and gains ids: the direct one's
#: dimension is the scenario's).
ID_OF_ACTION_DIM: dict[int, str] = {int(_core.ACTION_DIMS[m]): i for i, m in ENV_MODES.items()
                                    if m in _core.ACTION_DIMS}

#: The Stable-Baselines3 algorithms of training and of the policies evaluated.
ALGOS = ("ppo", "sac", "td3")

#: Install commands of the optional extras, for the messages that name them.
RL_EXTRA = "pip install 'uam-gym[rl]'"
RAY_EXTRA = "pip install 'uam-gym[ray]'"
RLLIB_EXTRA = "pip install 'uam-gym[rllib]'"


class MissingExtra(RuntimeError):
    """An optional dependency (Ray, RLlib) is not installed: the message names the extra to
    install."""

#: Samples of the desired path that the rendered frame draws.
PATH_SAMPLES: int = _core.REFERENCE_PATH_SAMPLES

#: Keywords every environment takes (besides ``render_mode``).
COMMON_KEYWORDS = (
    "scenario",
    "controller",
    "estimator",
    "post_ta",
    "disturbance",
    "reward_weights",
    "agent_period",
    "observe_actuation",
    "action_history",
    "attitude_matrix",
    "privileged",
)
#: The extra keyword of each action mode.
MODE_KEYWORDS = {"residual": ("authority",), "gains": ("gain_range",), "direct": ()}
#: Keywords that go into the agent configuration (under the same name).
AGENT_KEYWORDS = ("agent_period", "reward_weights", "authority", "gain_range",
                  "observe_actuation", "action_history", "attitude_matrix", "privileged")
#: The observation keywords, and the values that give the observation of the policies
#: trained before they existed (36 entries on every level): a training record without
#: them is evaluated with these.
OBSERVATION_KEYWORDS: dict[str, Any] = {"observe_actuation": False, "action_history": 0,
                                        "attitude_matrix": False}


def config_error(field: str, message: str) -> ConfigError:
    """A ``ConfigError`` about a keyword, in the core's format ``"field: message"``."""
    err = ConfigError(f"{field}: {message}")
    err.field = field  # type: ignore[attr-defined]
    err.loc = (field,)  # type: ignore[attr-defined]
    return err


def check_keywords(given: Mapping[str, Any], allowed: Sequence[str]) -> None:
    """Raises ``ConfigError`` for a keyword not in ``allowed``."""
    for name in given:
        if name not in allowed:
            shown = ", ".join(repr(n) for n in allowed)
            raise config_error(name, f"unknown keyword: allowed {shown}")


def default_scenario(name: str) -> dict[str, Any]:
    """A fresh dict of the named preset (one of :data:`SCENARIOS`)."""
    return _core.Scenario(name).to_dict()


def t_a(level: str) -> float:
    """The controller's arbitrary time ``t_a`` (s) of a level."""
    return float(_core.Scenario(level).to_dict()["controller"]["t_a"])


def overlay(estimator: Any = None, post_ta: Any = None, disturbance: Any = None,
            controller: Any = None) -> dict[str, Any]:
    """Where the keywords go in the scenario: ``controller`` -> ``controller.law``,
    ``estimator`` -> ``estimator.kind``, ``post_ta`` -> ``controller.post_ta``,
    ``disturbance`` deep-merged into ``disturbance`` (a family set to ``None`` is switched
    off)."""
    out: dict[str, Any] = {}
    if estimator is not None:
        out["estimator"] = {"kind": estimator}
    if post_ta is not None:
        out["controller"] = {"post_ta": post_ta}
    if controller is not None:
        out.setdefault("controller", {})["law"] = controller
    if disturbance is not None:
        out["disturbance"] = disturbance
    return out


#: The ``actuation`` fields each model leaves unused (docs of ``uam_env::actuation``): the
#: ideal model has no rotors, the hexarotor no attitude command, the quadrotor no tilt.
UNUSED_ACTUATION: dict[str, tuple[str, ...]] = {
    "hexarotor": ("attitude_filter_omega_rad_s", "tilt_limit_deg"),
    "quadrotor": ("tilt_deg",),
}


def _unused_actuation(given: Any, built: _core.Scenario) -> list[str]:
    """The ``actuation`` fields of a user's scenario dict that ``built``'s model does not use
    and whose value differs from the preset it was merged onto (a full dict of a preset, as
    ``to_dict`` gives, is not a mistake)."""
    if not isinstance(given, Mapping) or not isinstance(given.get("actuation"), Mapping):
        return []
    act = built.to_dict()["actuation"]
    base = _core.Scenario(built.name).to_dict()["actuation"]
    unused = UNUSED_ACTUATION.get(act["model"])
    if unused is None:  # ideal: every field but the model
        unused = tuple(k for k in act if k != "model")
    return [k for k in given["actuation"] if k in unused and act[k] != base.get(k)]


def build_scenario(
    scenario: Any, estimator: Any = None, post_ta: Any = None, disturbance: Any = None,
    controller: Any = None,
) -> _core.Scenario:
    """The validated scenario of the keywords. ``scenario`` is a preset name, a scenario
    dict (partial: merged onto the preset its ``"name"`` selects, ``"paper"`` without a
    ``"name"``; a name that is not a preset is a ``ConfigError``) or a ``_core.Scenario``.
    A changed ``actuation`` field the model does not use is a ``UserWarning``."""
    built = _core.Scenario(scenario,
                           overlay(estimator, post_ta, disturbance, controller) or None)
    unused = _unused_actuation(scenario, built)
    if unused:
        model = built.to_dict()["actuation"]["model"]
        warnings.warn(f"scenario.actuation: {', '.join(unused)} unused by model {model!r} "
                      "(the setting has no effect)", UserWarning, stacklevel=4)
    return built


@dataclass
class Settings:
    """Everything an environment is built from (it pickles)."""

    mode: str
    config: _core.AgentConfig
    scenario: _core.Scenario
    keywords: dict[str, Any]
    _named: dict[str, _core.Scenario] = field(default_factory=dict, repr=False)

    def scenario_for(self, name: Any) -> _core.Scenario:
        """The scenario of a reset option ``{"scenario": name}``: that scenario with this
        environment's ``controller``, ``estimator``, ``post_ta`` and ``disturbance`` keywords
        (named scenarios are built once)."""
        if isinstance(name, str) and name in self._named:
            return self._named[name]
        kw = self.keywords
        sc = build_scenario(name, kw.get("estimator"), kw.get("post_ta"), kw.get("disturbance"),
                            kw.get("controller"))
        if isinstance(name, str):
            self._named[name] = sc
        return sc


def settings(mode: str, kwargs: Mapping[str, Any], extra: Sequence[str] = ()) -> Settings:
    """Checks the keyword names of an environment of ``mode`` and builds its settings."""
    check_keywords(kwargs, (*COMMON_KEYWORDS, *MODE_KEYWORDS[mode], *extra))
    scenario = build_scenario(
        kwargs.get("scenario", "randomized"),
        kwargs.get("estimator"),
        kwargs.get("post_ta"),
        kwargs.get("disturbance"),
        kwargs.get("controller"),
    )
    agent = {k: kwargs[k] for k in AGENT_KEYWORDS if kwargs.get(k) is not None}
    config = _core.AgentConfig({"mode": mode, **agent})
    keywords = {k: kwargs[k] for k in ("controller", "estimator", "post_ta", "disturbance")
                if k in kwargs}
    return Settings(mode, config, scenario, keywords)


def reset_scenario(settings: Settings, options: Mapping[str, Any] | None) -> _core.Scenario | None:
    """The scenario a reset's ``options`` ask for, or None for the base scenario."""
    if not options:
        return None
    if not isinstance(options, Mapping):
        raise config_error("options", f"got {type(options).__name__}: allowed a dict")
    check_keywords(options, ("scenario",))
    if "scenario" not in options:
        return None
    return settings.scenario_for(options["scenario"])
