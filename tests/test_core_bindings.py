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


def _open_loop_scenario(model: str = "quadrotor") -> dict:
    sc = json.loads(_core.default_scenario("paper"))
    sc["actuation"]["model"] = model
    if model == "quadrotor":
        sc["actuation"].update(thrust_max_n=12.0, tilt_deg=0.0)
    sc["disturbance"] = {"paper": False}
    return sc


def test_rotor_open_loop_runs_the_commands_and_reports_the_limits():
    """The shapes, the clamped commands (before the lag) and hover at rest; the physics is
    checked against MuJoCo in tests/test_mujoco_rotors.py."""
    sc = _open_loop_scenario()
    n = 50
    hover = 2.2 * 9.8 / 4
    rotor = np.full((n, 4), hover)
    servo = np.zeros((n, 2))
    out = _core.rotor_open_loop(sc, rotor, servo)
    assert out["terminated"] is None
    assert out["t"].shape == (n + 1,) and out["t"][-1] == pytest.approx(n * 1e-3)
    assert out["xi"].shape == out["xi_dot"].shape == (n + 1, 8)
    assert out["thrust"].shape == (n + 1, 4) and out["applied"].shape == (n, 4)
    assert out["servo_torque"].shape == (n + 1, 2) and out["tau_applied"].shape == (n, 8)
    assert out["saturated"].dtype == bool and not out["saturated"].any()
    assert np.abs(out["xi"]).max() < 1e-12 and np.abs(out["xi_dot"]).max() < 1e-12
    np.testing.assert_array_equal(out["thrust"], hover)
    # Beyond the limits: the command is clamped, the motor state never leaves [0, 12] N.
    rotor[10:20] = 30.0
    rotor[30:40] = -5.0
    servo[:, 0] = 10.0
    out = _core.rotor_open_loop(sc, rotor, servo)
    assert out["saturated"].all()
    assert out["thrust"].min() >= 0.0 and out["thrust"].max() <= 12.0
    lim = sc["actuation"]["servo_torque_max_nm"]
    np.testing.assert_array_equal(out["servo_torque"][:, 0], lim)


def test_rotor_open_loop_names_bad_input():
    sc = _open_loop_scenario()
    ok = np.ones((3, 4)), np.zeros((3, 2))
    with pytest.raises(_core.ConfigError, match=r"actuation\.model") as e:
        _core.rotor_open_loop(_open_loop_scenario("ideal"), *ok)
    assert e.value.loc == ("actuation", "model")
    with pytest.raises(ValueError, match=r"rotor_commands: has shape \(3, 6\)"):
        _core.rotor_open_loop(sc, np.ones((3, 6)), ok[1])
    with pytest.raises(ValueError, match=r"servo_commands: has shape \(2, 2\)"):
        _core.rotor_open_loop(sc, ok[0], np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"rotor_commands: has shape \(0, 4\)"):
        _core.rotor_open_loop(sc, np.ones((0, 4)), np.zeros((0, 2)))
    bad = ok[0].copy()
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"rotor_commands\[2, 1\]") as e:
        _core.rotor_open_loop(sc, bad, ok[1])
    assert e.value.loc == ("rotor_commands", 2, 1)
    with pytest.raises(ValueError, match="servo_commands"):
        _core.rotor_open_loop(sc, ok[0], [["a", "b"]] * 3)
    with pytest.raises(_core.ConfigError, match="thrust_max_n"):
        _core.rotor_open_loop({**sc, "actuation": {"model": "quadrotor", "thrust_max_n": 1.0}}, *ok)
