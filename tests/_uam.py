"""Shared helpers of the uam_gym environment tests."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import uam_gym

ENV_IDS = uam_gym.ENV_IDS
#: The ids with an analytic law under the agent (the direct id commands the actuators).
LAW_IDS = tuple(i for i in ENV_IDS if uam_gym._config.ENV_MODES[i] != "direct")
#: Action dimension on the ideal actuation (the direct env's is the rotor count + 2 with
#: rotors).
ACT_DIM = {"uam_gym/UAMResidual-v0": 8, "uam_gym/UAMGains-v0": 3, "uam_gym/UAMDirect-v0": 8}


def short_randomized(duration: float = 0.3, **sim: Any) -> dict[str, Any]:
    """The randomized scenario cut to ``duration`` s (episodes end within a test)."""
    sc = uam_gym.default_scenario("randomized")
    sc["sim"]["duration"] = duration
    sc["sim"].update(sim)
    return sc


def actions(
    env_id: str, n_steps: int, n_envs: int, seed: int = 0, act_dim: int | None = None
) -> np.ndarray:
    """A fixed random action sequence, shape (n_steps, n_envs, act_dim), float32 (``act_dim``
    defaults to the id's on the ideal actuation)."""
    rng = np.random.default_rng(seed)
    dim = ACT_DIM[env_id] if act_dim is None else act_dim
    return rng.uniform(-1, 1, (n_steps, n_envs, dim)).astype(np.float32)


def assert_info_equal(a: dict[str, Any], b: dict[str, Any]) -> None:
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], np.ndarray):
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
        elif isinstance(a[k], dict):
            assert_info_equal(a[k], b[k])
        elif isinstance(a[k], float) and np.isnan(a[k]):
            assert np.isnan(b[k]), k
        else:
            assert a[k] == b[k], k


def assert_releases_the_interpreter(call: Callable[[], Any]) -> None:
    """``call`` (a long call into Rust, > 0.05 s) lets this thread run while it is inside:
    the binding released the GIL."""
    window: list[float] = []

    def work() -> None:
        t0 = time.perf_counter()
        call()
        window.extend([t0, time.perf_counter()])

    ticks = []
    worker = threading.Thread(target=work)
    worker.start()
    while worker.is_alive():
        ticks.append(time.perf_counter())
        time.sleep(0.001)
    worker.join()
    start, end = window
    assert end - start > 0.05
    # This thread kept running while the other was inside the Rust call.
    inside = [t for t in ticks if start + 0.02 < t < end - 0.01]
    assert len(inside) >= 5
