"""Episode length in agent steps, and ``max_episode_steps``.

An episode lasts the scenario's ``sim.duration``: ``AgentConfig.episode_steps(scenario)``
agent steps of ``AgentConfig.substeps(scenario)`` physics steps each (the core's arithmetic;
the last one shorter if they do not divide). ``max_episode_steps = N`` sets the episode to
``N`` agent steps: the core then runs a scenario of duration ``N * agent_period``, so that its
own truncation, ``info["metrics"]`` and the progress observation ``t / T`` all fall on the
TimeLimit's step, shorter or longer than the scenario's own length.

A single environment from ``gym.make(id, max_episode_steps=N)`` never sees ``N`` (Gymnasium
keeps it for its ``TimeLimit`` wrapper); ``time_limit_of`` finds it on the call stack of
``reset``, inside the running ``TimeLimit.reset``.
"""

from __future__ import annotations

import dataclasses
import sys
from typing import Any

import numpy as np
from gymnasium.envs.registration import EnvSpec
from gymnasium.wrappers import TimeLimit

from uam_gym import _config, _core

_TIME_LIMIT_RESET = TimeLimit.reset.__code__


def episode_steps(config: _core.AgentConfig, scenario: _core.Scenario) -> int:
    """Agent steps of an episode of ``scenario`` (its own duration)."""
    return int(config.episode_steps(scenario))


def with_steps(config: _core.AgentConfig, scenario: _core.Scenario, n: int) -> _core.Scenario:
    """``scenario`` lasting exactly ``n`` agent steps (itself if it already does)."""
    if config.episode_steps(scenario) == n:
        return scenario
    return _core.Scenario(scenario, {"sim": {"duration": config.episode_duration(scenario, n)}})


def spec_with_length(spec: EnvSpec | None, steps: int) -> EnvSpec | None:
    """The ``EnvSpec`` ``gym.make`` / ``make_vec`` set, with ``max_episode_steps`` filled in
    from the episode's length when no ``TimeLimit`` gives it (``TimeAwareObservation`` and
    users read it)."""
    if spec is None or spec.max_episode_steps is not None:
        return spec
    return dataclasses.replace(spec, max_episode_steps=steps)


def check(value: Any) -> int | None:
    """A ``max_episode_steps`` keyword: an integer >= 1, or None / -1 for the scenario's own
    length (Gymnasium's ``make`` reads -1 as "no TimeLimit")."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise _config.config_error(
            "max_episode_steps",
            f"got {value!r}: allowed an integer >= 1 (or None, -1: the scenario's length)",
        )
    if value == -1:
        return None
    if value < 1:
        raise _config.config_error(
            "max_episode_steps",
            f"= {value} is out of range: allowed [1, inf) (or None, -1: the scenario's length)",
        )
    return int(value)


def time_limit_of(env: Any) -> int | None:
    """The smallest ``max_episode_steps`` of the ``TimeLimit`` wrappers of ``env`` whose
    ``reset`` is running (None if there is none): called from ``env.reset``."""
    found: int | None = None
    frame = sys._getframe(1)
    while frame is not None:
        if frame.f_code is _TIME_LIMIT_RESET:
            wrapper = frame.f_locals.get("self")
            if isinstance(wrapper, TimeLimit) and wrapper.unwrapped is env:
                n = int(wrapper._max_episode_steps)
                found = n if found is None else min(found, n)
        frame = frame.f_back
    return found
