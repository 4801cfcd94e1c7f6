"""The extension module's contract: the typed stub matches it, the plant functions return
arrays for given bodies, and the default scenarios are the documented ones."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from uam_gym import _core, plant


def test_the_stub_matches_the_extension():
    pytest.importorskip("mypy")
    res = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "uam_gym._core"], capture_output=True, text=True
    )
    assert res.returncode == 0, res.stdout + res.stderr


def test_equations_of_motion_close_for_given_bodies():
    rng = np.random.default_rng(0)
    params = {"m_u": 2.0, "l_2": 0.3, "r_0": [0.01, 0.0, -0.04]}
    for _ in range(5):
        xi, xi_dot, f = rng.normal(size=(3, 8)) * 0.5
        m = plant.mass_matrix(xi, params)
        assert m.shape == (8, 8)
        np.testing.assert_allclose(m, m.T, atol=1e-14)
        acc = plant.forward_dynamics(xi, xi_dot, f, params)
        residual = m @ acc + plant.coriolis(xi, xi_dot, params) + plant.gravity(xi, params) - f
        np.testing.assert_allclose(residual, 0.0, atol=1e-10)
    # Total weight of the given bodies, N.
    assert plant.gravity(np.zeros(8), params)[2] == pytest.approx((2.0 + 0.7) * 9.8)
    assert plant.energy(np.zeros(8), np.zeros(8)) == pytest.approx(
        9.8 * (0.35 * -0.15 + 0.35 * -0.35)
    )


def test_default_scenarios_and_a_bare_run():
    paper = json.loads(_core.default_scenario("paper"))
    randomized = json.loads(_core.default_scenario("randomized"))
    assert paper["disturbance"] == {"paper": True}
    assert set(randomized["disturbance"]) == {
        "paper", "multisine", "gusts", "noise", "mismatch",
    }  # fmt: skip
    hard = json.loads(_core.default_scenario("hard"))
    assert set(hard["disturbance"]) == set(_core.DISTURBANCE_FAMILIES)
    # The sensor noise acts on what the controller sees, not on the plant: sensing.noise.
    assert randomized["sensing"]["noise"] == {"xi_std": [1e-3] * 8, "xi_dot_std": [5e-3] * 8}
    assert "noise" not in paper["sensing"]
    paper["sim"]["duration"] = 0.5
    m = _core.run_scenario(paper)
    assert m["t_end"] == pytest.approx(0.5)
    assert list(m["estimation_rmse"]) == _core.STATE_NAMES
    assert _core.Scenario(paper).to_dict() == paper
