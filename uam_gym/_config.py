"""The environments' keywords: checked here for names and types, turned into the scenario JSON
and agent configuration of the Rust core, which validates every value (its ``ConfigError``
names the field and the allowed range)."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import numpy as np

from uam_gym import _core
from uam_gym._core import ConfigError

SCENARIOS = ("paper", "randomized")
ESTIMATORS = ("kfri", "tsk", "none", "oracle")
POST_TA = ("hold", "literal")
DISTURBANCE_FAMILIES = ("multisine", "gusts", "noise", "mismatch", "sensor_noise")

#: Keywords every environment takes (besides ``render_mode``).
COMMON_KEYWORDS = (
    "scenario",
    "estimator",
    "post_ta",
    "disturbance",
    "reward_weights",
    "agent_period",
)
#: The extra keyword of each action mode.
MODE_KEYWORDS = {"residual": ("authority",), "gains": ("gain_range",)}


def config_error(field: str, message: str, *, full: str | None = None) -> ConfigError:
    """A ``ConfigError`` in the core's format, ``"field: message"`` (or ``full``), with
    ``.field`` set."""
    err = ConfigError(full if full is not None else f"{field}: {message}")
    err.field = field  # type: ignore[attr-defined]
    return err


def _allowed(names: Sequence[str]) -> str:
    return ", ".join(repr(n) for n in names)


def check_keywords(given: Mapping[str, Any], allowed: Sequence[str]) -> None:
    """Raises ``ConfigError`` (a ``ValueError``) for a keyword not in ``allowed``."""
    for name in given:
        if name not in allowed:
            raise config_error(name, f"unknown keyword: allowed {_allowed(allowed)}")


def _choice(field: str, value: Any, choices: Sequence[str]) -> str:
    if not isinstance(value, str) or value not in choices:
        raise config_error(field, f"got {value!r}: allowed {_allowed(choices)}")
    return value


@cache
def _default(name: str) -> str:
    return _core.default_scenario(name)


def default_scenario(name: str) -> dict[str, Any]:
    """A fresh dict of the named scenario (``"paper"`` or ``"randomized"``)."""
    return json.loads(_default(_choice("scenario", name, SCENARIOS)))


@cache
def _schema() -> dict[str, Any]:
    # The randomized scenario lists every field, every disturbance family included.
    return json.loads(_default("randomized"))


def _jsonable(value: Any, path: str) -> Any:
    """``value`` with numpy arrays and scalars made plain Python, non-finite floats refused
    (JSON cannot carry them; the message is the core's ``NotFinite``)."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, Mapping):
        return {k: _jsonable(v, f"{path}.{k}" if path else str(k)) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v, f"{path}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, float) and not math.isfinite(value):
        shown = "NaN" if math.isnan(value) else str(value)  # as the core prints it
        raise config_error(
            path, "", full=f"{path} = {shown} is not finite: allowed a finite number"
        )
    return value


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _check(value: Any, template: Any, path: str, nullable: bool = False) -> Any:
    """Checks names and types of ``value`` against ``template`` (same structure as the
    core's JSON); returns it with integral floats made ints where the core wants ints."""
    if value is None and nullable:
        return None
    if isinstance(template, dict):
        if not isinstance(value, Mapping):
            raise config_error(
                path, f"got {type(value).__name__}: allowed a dict with keys {_allowed(template)}"
            )
        out = {}
        for k, v in value.items():
            sub = f"{path}.{k}" if path else str(k)
            if k not in template:
                raise config_error(sub, f"unknown field: allowed {_allowed(template)}")
            fam = path.endswith("disturbance") and k in DISTURBANCE_FAMILIES
            out[k] = _check(v, template[k], sub, nullable=fam)
        return out
    if isinstance(template, list):
        if not isinstance(value, list):
            raise config_error(path, f"got {type(value).__name__}: allowed a list")
        # Arrays of numbers or of arrays are fixed-size in the core ([f64; 8], [[f64; 2]; 8]);
        # lists of tables (the fuzzy sets) are not.
        fixed = template and not any(isinstance(t, dict) for t in template)
        if fixed and len(value) != len(template):
            raise config_error(path, f"has {len(value)} entries: allowed {len(template)}")
        elem = template[0] if template else None
        return [_check(v, elem, f"{path}[{i}]") for i, v in enumerate(value)]
    if isinstance(template, bool):
        if not isinstance(value, bool):
            raise config_error(path, f"got {value!r}: allowed true or false")
        return value
    if isinstance(template, int):
        if _is_number(value) and float(value).is_integer():
            return int(value)
        raise config_error(path, f"got {value!r}: allowed an integer")
    if isinstance(template, float):
        if not _is_number(value):
            raise config_error(path, f"got {value!r}: allowed a number")
        return value
    if isinstance(template, str):
        if not isinstance(value, str):
            raise config_error(path, f"got {value!r}: allowed a string")
        return value
    return value


def _merge(base: dict[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """Deep merge: dicts merge key by key, anything else (None included) replaces."""
    out = dict(base)
    for k, v in override.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out


def build_scenario(
    scenario: Any,
    estimator: str | None = None,
    post_ta: str | None = None,
    disturbance: Mapping[str, Any] | None = None,
) -> str:
    """The scenario JSON for the keywords, validated by the core.

    ``scenario`` is ``"paper"``, ``"randomized"`` or a dict in the core's schema (a partial
    one is completed with the paper's values, as a scenario file is). ``estimator`` and
    ``post_ta`` replace the scenario's own when given; ``disturbance`` is deep-merged into its
    disturbance section (a family set to ``None`` is switched off).
    """
    if isinstance(scenario, str):
        sc = default_scenario(scenario)
    elif isinstance(scenario, Mapping):
        # Paths inside a scenario dict are the core's (``sim.dt``), as in a scenario file.
        sc = _check(_jsonable(scenario, ""), _schema(), "")
    else:
        raise config_error(
            "scenario",
            f"got {type(scenario).__name__}: allowed {_allowed(SCENARIOS)} or a scenario dict",
        )
    if estimator is not None:
        sc.setdefault("estimator", {})["kind"] = _choice("estimator", estimator, ESTIMATORS)
    if post_ta is not None:
        sc.setdefault("controller", {})["post_ta"] = _choice("post_ta", post_ta, POST_TA)
    if disturbance is not None:
        if not isinstance(disturbance, Mapping):
            raise config_error(
                "disturbance",
                f"got {type(disturbance).__name__}: allowed a dict of families "
                f"({_allowed(('paper', *DISTURBANCE_FAMILIES))})",
            )
        dist = _check(
            _jsonable(disturbance, "disturbance"), _schema()["disturbance"], "disturbance"
        )
        sc["disturbance"] = _merge(sc.get("disturbance", {}), dist)
    return _core.validate_scenario(json.dumps(sc))


@dataclass
class Settings:
    """Everything an environment is built from, as plain data (it pickles)."""

    mode: str
    config_json: str
    scenario_json: str
    keywords: dict[str, Any]
    _named: dict[str, str] = field(default_factory=dict, repr=False)

    def scenario_for(self, name: Any) -> str:
        """The scenario JSON of a reset option ``{"scenario": name}``: that scenario with
        this environment's ``estimator``, ``post_ta`` and ``disturbance`` keywords (named
        scenarios are built once)."""
        if isinstance(name, str) and name in self._named:
            return self._named[name]
        kw = self.keywords
        json_text = build_scenario(
            name, kw.get("estimator"), kw.get("post_ta"), kw.get("disturbance")
        )
        if isinstance(name, str):
            self._named[name] = json_text
        return json_text


def settings(mode: str, kwargs: Mapping[str, Any], extra: Sequence[str] = ()) -> Settings:
    """Checks the keywords of an environment of ``mode`` and builds its settings."""
    allowed = (*COMMON_KEYWORDS, *MODE_KEYWORDS[mode], *extra)
    check_keywords(kwargs, allowed)
    scenario_json = build_scenario(
        kwargs.get("scenario", "randomized"),
        kwargs.get("estimator"),
        kwargs.get("post_ta"),
        kwargs.get("disturbance"),
    )
    period = kwargs.get("agent_period", 0.01)
    config_json = _core.make_agent_config(
        mode,
        period,
        authority=kwargs.get("authority"),
        gain_range=kwargs.get("gain_range"),
        reward_weights=kwargs.get("reward_weights"),
    )
    keywords = {k: kwargs[k] for k in ("estimator", "post_ta", "disturbance") if k in kwargs}
    return Settings(mode, config_json, scenario_json, keywords)


def reset_scenario(settings: Settings, options: Mapping[str, Any] | None) -> str | None:
    """The scenario JSON a reset's ``options`` ask for, or None for the base scenario."""
    if not options:
        return None
    if not isinstance(options, Mapping):
        raise config_error("options", f"got {type(options).__name__}: allowed a dict")
    check_keywords(options, ("scenario",))
    if "scenario" not in options:
        return None
    return settings.scenario_for(options["scenario"])
