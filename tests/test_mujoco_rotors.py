"""Rotor model cross-check: our rotors, motors and servos against MuJoCo's actuators, open loop.

MuJoCo gets the vehicle of tests/test_mujoco.py (same MJCF builder and coordinate map) plus,
written here from docs/model.md and ``rust_env/src/actuation/rotors.rs``'s documented geometry
(not from our code):

- one ``site`` per rotor at its hub, its z axis the rotor's thrust axis, driven by a
  ``general`` actuator with ``gear = [0, 0, 1, 0, 0, -spin * kappa]`` in the site frame (thrust
  along the axis, the drag torque about it against the spin), ``dyntype="filter"`` with
  ``dynprm = motor_time_constant_s`` (MuJoCo's first-order actuator state) and
  ``ctrlrange = [0, thrust_max_n]``;
- the two arm servos as joint actuators with the same filter (``servo_time_constant_s``),
  ``ctrlrange = forcerange = ±servo_torque_max_nm``; gravity as ours, no contacts.

Both run the same open-loop commands (hover thrust plus a sine per rotor, every rotor above
``thrust_max_n`` for 50 ms and below 0 for 50 ms, sine servo torques beyond a reduced
``servo_torque_max_nm``), held over 1-ms control periods, for 1 s from a moving, tilted state,
for the hexarotor and the quadrotor presets. Both clamp the *command* before the lag (MuJoCo
its ``ctrl``, ours ``Actuator::command_rotors`` as the allocation's output), so the limits
agree by construction; ``saturated`` is checked against the commands.

What agrees to what, and why (numbers measured here, on 2 cores, mujoco 4.0.1):

1. **The wrench**, at any state with any thrusts: MuJoCo's ``J' qfrc_actuator`` equals our
   ``tau_applied`` to 1e-12 relative (measured 5e-16): geometry, spins, ``kappa``, the maps
   ``R f_b`` and ``W' tau_b``. Free of discretisation; a 1 % error in ``kappa`` gives 5e-6.
2. **The motor and servo states** at every physics step: MuJoCo's RK4 advances the filter by
   the degree-4 Taylor polynomial of ``exp(-dt/T)``, ours exactly, so they differ by at most
   ``(dt/T)^4 / 120 * max|command - state|`` (the per-step defect ``r^5/120`` summed by the
   stable filter, ``r = dt/T``): bound 1.2e-7 N for the rotors at 1 ms, measured 1.8e-8 N
   (hexarotor) and 2.6e-8 N (quadrotor), servos 6.8e-10 N m; a 1 % error in
   ``motor_time_constant_s`` moves the thrust by ~2e-2 N. (``dyntype="filterexact"`` is *not*
   exact under RK4: MuJoCo multiplies the RK4-averaged ``act_dot`` by the exact step factor,
   ``mj_nextActivation``, which makes the filter first order: measured 2.9e-2 N at 1 ms.)
3. **The trajectories** (p, ZYX Euler angles from MuJoCo's quaternion, joints, and their
   rates) agree at **second order in dt**: like MuJoCo, ours applies the body-fixed rotor
   wrench at every RK4 stage's attitude (``Actuator::tau_at``); what remains is that ours holds
   each motor's and servo's exact step *mean* over the step while MuJoCo integrates the filter
   states inside RK4. MuJoCo itself is converged (1.6e-9 between 1 ms and 0.25 ms). Measured
   max differences at 1 ms, hexarotor / quadrotor: p 1.3e-6 / 8.5e-7 m, Euler angles 1.5e-6 /
   1.4e-6 rad, joints 5.2e-5 / 5.0e-5 rad, p_dot 8.1e-6 / 5.5e-6 m/s, Euler rates 1.6e-5 /
   1.6e-5 rad/s, joint rates 6.6e-4 / 6.3e-4 rad/s, a quarter of that at each halving of ``dt``
   (ratios 4.00 over 1, 0.5, 0.25 ms). (Before the wrench was mapped per stage, it was held at
   the step's initial attitude: first order, 3.2e-3 m and 4.3e-3 rad at 1 ms.) ``RAW_TOL`` is
   1.5x the measured difference at 1 ms; the test checks it and the order.
4. **Margin**: at 0.25 ms, against ``RAW_TOL / 16`` (the tolerance at second order), MuJoCo
   with a 1 % error in ``torque_coefficient_m`` deviates from ours by 1500x (hexarotor, p) and
   2000x (quadrotor, Euler angles), in ``motor_time_constant_s`` by 6500x and 10000x (the
   measured ratios to our difference, divided by 1.5); the test requires ``MARGIN = 5``.

Run with ``-s`` to see the measured numbers.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from test_mujoco import euler_rate_matrix, jacobian, mjcf, quat_zyx  # noqa: E402

from uam_gym import _core  # noqa: E402

CONTROL_PERIOD = 1e-3
N_UPDATES = 1000  # 1 s
DTS = (1e-3, 5e-4, 2.5e-4)
SERVO_TORQUE_MAX = 0.03  # N m: reduced so that the sine commands reach it
# Quantities compared: (name, array, column slice).
QUANTITIES = [
    ("p", "xi", slice(0, 3)),
    ("eta", "xi", slice(3, 6)),
    ("q", "xi", slice(6, 8)),
    ("p_dot", "xi_dot", slice(0, 3)),
    ("eta_dot", "xi_dot", slice(3, 6)),
    ("q_dot", "xi_dot", slice(6, 8)),
]
# Second-order agreement at 1 ms: 1.5x the measured max difference (module docstring, item 3).
RAW_TOL = {
    "hexarotor": {
        "p": 2.0e-6,
        "eta": 2.2e-6,
        "q": 7.8e-5,
        "p_dot": 1.2e-5,
        "eta_dot": 2.3e-5,
        "q_dot": 9.8e-4,
    },
    "quadrotor": {
        "p": 1.3e-6,
        "eta": 2.1e-6,
        "q": 7.4e-5,
        "p_dot": 8.2e-6,
        "eta_dot": 2.4e-5,
        "q_dot": 9.4e-4,
    },
}
MARGIN = 5.0

XI0 = np.array([0.1, -0.2, 1.0, 0.05, -0.04, 0.3, 0.2, -0.1])
XI_DOT0 = np.array([0.2, -0.1, 0.05, 0.1, -0.2, 0.3, 0.5, -0.4])


# --- the rotor geometry, from the documentation ---------------------------------------------


def rotor_geometry(act: dict) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """``(position, unit axis, spin)`` per rotor, body axes, as docs/model.md describes them.

    Hexarotor: arm ``i`` at azimuth ``60° i``, axis ``e_z`` turned by ``(-1)^i tilt`` about the
    arm (``cos a e_z + sin a (d x e_z)``), spin ``(-1)^i``. Quadrotor: X layout at ``45° + 90°
    i``, axes ``e_z``, spins ``+, -, +, -``.
    """
    arm, ez = act["arm_length_m"], np.array([0.0, 0.0, 1.0])
    out = []
    if act["model"] == "hexarotor":
        tilt = math.radians(act["tilt_deg"])
        for i in range(6):
            az, sign = math.pi / 3 * i, (-1.0) ** i
            d = np.array([math.cos(az), math.sin(az), 0.0])
            a = sign * tilt
            out.append((arm * d, math.cos(a) * ez + math.sin(a) * np.cross(d, ez), sign))
    else:
        for i in range(4):
            az = math.pi / 4 * (2 * i + 1)
            out.append((arm * np.array([math.cos(az), math.sin(az), 0.0]), ez, (-1.0) ** i))
    return out


def _v(*xs: float) -> str:
    return " ".join(repr(float(x)) for x in xs)


def rotor_mjcf(p: dict, act: dict, dt: float, kappa_scale=1.0, time_constant_scale=1.0) -> str:
    """The vehicle with rotor and servo actuators (module docstring)."""
    kappa = act["torque_coefficient_m"] * kappa_scale
    t_m = act["motor_time_constant_s"] * time_constant_scale
    t_s, tau_max = act["servo_time_constant_s"], act["servo_torque_max_nm"]
    sites, actuators = [], []
    for i, (pos, axis, spin) in enumerate(rotor_geometry(act)):
        sites.append(f'<site name="rotor{i}" pos="{_v(*pos)}" zaxis="{_v(*axis)}"/>')
        actuators.append(
            f'<general site="rotor{i}" gear="{_v(0, 0, 1, 0, 0, -spin * kappa)}" '
            f'dyntype="filter" dynprm="{_v(t_m)}" gainprm="1" '
            f'ctrllimited="true" ctrlrange="{_v(0, act["thrust_max_n"])}"/>'
        )
    for j in (1, 2):
        actuators.append(
            f'<general joint="q{j}" dyntype="filter" dynprm="{_v(t_s)}" gainprm="1" '
            f'ctrllimited="true" ctrlrange="{_v(-tau_max, tau_max)}" '
            f'forcelimited="true" forcerange="{_v(-tau_max, tau_max)}"/>'
        )
    return mjcf(
        p,
        option=f'timestep="{_v(dt)}" integrator="RK4"',
        base="\n".join(sites),
        actuators="\n".join(actuators),
    )


def zyx_from_quat(q: np.ndarray) -> np.ndarray:
    """``(phi, theta, psi)`` with ``R = Rz(psi) Ry(theta) Rx(phi)`` of the unit quaternion."""
    w, x, y, z = q
    return np.array(
        [
            math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
            math.asin(min(1.0, max(-1.0, 2 * (w * y - z * x)))),
            math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)),
        ]
    )


class MuJoCoRotors:
    """The vehicle with rotors in MuJoCo, read back in our coordinates."""

    def __init__(self, p: dict, act: dict, dt: float, **scales: float):
        self.model = mujoco.MjModel.from_xml_string(rotor_mjcf(p, act, dt, **scales))
        self.data = mujoco.MjData(self.model)
        self.n = len(rotor_geometry(act))

    def set_state(self, xi: np.ndarray, xi_dot: np.ndarray, act: np.ndarray) -> None:
        d = self.data
        d.qpos[:3], d.qpos[3:7], d.qpos[7:9] = xi[:3], quat_zyx(*xi[3:6]), xi[6:8]
        d.qvel[:] = jacobian(xi) @ xi_dot
        d.act[:] = act
        mujoco.mj_forward(self.model, d)

    def coordinates(self) -> tuple[np.ndarray, np.ndarray]:
        d = self.data
        eta = zyx_from_quat(d.qpos[3:7])
        xi = np.concatenate([d.qpos[:3], eta, d.qpos[7:9]])
        eta_dot = np.linalg.solve(euler_rate_matrix(eta[0], eta[1]), d.qvel[3:6])
        return xi, np.concatenate([d.qvel[:3], eta_dot, d.qvel[6:8]])

    def run(self, xi0, xi_dot0, rotor_cmd, servo_cmd, divisor: int) -> dict[str, np.ndarray]:
        """Commands held for ``divisor`` steps each; the actuator states start at the first
        (clamped) command, as ours do."""
        lo, hi = self.model.actuator_ctrlrange.T
        first = np.concatenate([rotor_cmd[0], servo_cmd[0]])
        self.set_state(xi0, xi_dot0, np.clip(first, lo, hi))
        rows = [(*self.coordinates(), self.data.act.copy())]
        for k in range(len(rotor_cmd) * divisor):
            self.data.ctrl[: self.n] = rotor_cmd[k // divisor]
            self.data.ctrl[self.n :] = servo_cmd[k // divisor]
            mujoco.mj_step(self.model, self.data)
            rows.append((*self.coordinates(), self.data.act.copy()))
        xi, xi_dot, act = (np.array(c) for c in zip(*rows, strict=True))
        return {"xi": xi, "xi_dot": xi_dot, "thrust": act[:, : self.n], "servo": act[:, self.n :]}


# --- the scenario and the commands ----------------------------------------------------------


def scenario(model: str, dt: float) -> dict:
    """The paper's bodies with the preset rotors, no disturbance, from a moving tilted state."""
    sc = _core.Scenario("paper").to_dict()
    act = dict(sc["actuation"], model=model, servo_torque_max_nm=SERVO_TORQUE_MAX)
    if model == "quadrotor":  # ActuationConfig::quadrotor(): 12 N rotors, untilted
        act.update(thrust_max_n=12.0, tilt_deg=0.0)
    divisor = round(CONTROL_PERIOD / dt)
    sc.update(
        actuation=act,
        disturbance={"paper": False},
        sim=dict(sc["sim"], dt=dt, control_divisor=divisor),
        initial=dict(sc["initial"], xi=XI0.tolist(), xi_dot=XI_DOT0.tolist()),
    )
    return sc


def commands(sc: dict, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Hover thrust plus a sine per rotor, all rotors above the limit over (0.30, 0.35) s and
    below 0 over (0.60, 0.65) s; servo sines of 1.5x the torque limit."""
    act, p = sc["actuation"], sc["model"]
    geometry = rotor_geometry(act)
    hover = (p["m_u"] + p["m_1"] + p["m_2"]) * p["g"] / sum(a[2] for _, a, _ in geometry)
    t = np.arange(N_UPDATES) * CONTROL_PERIOD
    rng = np.random.default_rng(seed)
    n = len(geometry)
    amp, freq, phase = rng.uniform(0.2, 0.5, n), rng.uniform(1, 6, n), rng.uniform(0, 6.3, n)
    rotor = hover + amp * np.sin(2 * np.pi * freq * t[:, None] + phase)
    rotor[(t > 0.3) & (t < 0.35)] = act["thrust_max_n"] + 3.0
    rotor[(t > 0.6) & (t < 0.65)] = -1.0
    lim = 1.5 * act["servo_torque_max_nm"]
    servo = np.stack([lim * np.sin(2 * np.pi * 1.5 * t), -lim * np.sin(2 * np.pi * 2.5 * t + 1)], 1)
    return rotor, servo


MODELS = ["hexarotor", "quadrotor"]


@pytest.fixture(scope="module", params=MODELS)
def runs(request):
    """Ours and MuJoCo's runs at every ``dt`` of ``DTS``, for one geometry."""
    model = request.param
    out = {"model": model}
    for dt in DTS:
        sc = scenario(model, dt)
        rotor, servo = commands(sc)
        ours = _core.rotor_open_loop(sc, rotor, servo)
        mj = MuJoCoRotors(sc["model"], sc["actuation"], dt)
        divisor = sc["sim"]["control_divisor"]
        out[dt] = (sc, rotor, servo, ours, mj.run(XI0, XI_DOT0, rotor, servo, divisor))
    return out


def max_diff(a: dict, b: dict, key: str, cols: slice, stride_a: int = 1, stride_b: int = 1):
    return float(np.abs(a[key][::stride_a, cols] - b[key][::stride_b, cols]).max())


# --- 1. the wrench ----------------------------------------------------------------------------


def test_rotor_wrench_matches_mujoco_actuators(runs):
    """At every 25th state of our run, MuJoCo's actuator force with its states set to our
    step-mean thrusts and servo torques is our applied generalised force, to 1e-12."""
    sc, _, _, ours, _ = runs[1e-3]
    mj = MuJoCoRotors(sc["model"], sc["actuation"], 1e-3)
    n = mj.n
    worst = 0.0
    for k in range(0, len(ours["applied"]), 25):
        xi, xi_dot = ours["xi"][k], ours["xi_dot"][k]
        act = np.concatenate([ours["applied"][k], ours["tau_applied"][k, 6:8]])
        mj.set_state(xi, xi_dot, act)
        f = jacobian(xi).T @ mj.data.qfrc_actuator
        ref = ours["tau_applied"][k]
        worst = max(worst, float(np.abs(f - ref).max() / np.abs(ref).max()))
    assert n == ours["thrust"].shape[1]
    assert worst <= 1e-12, worst


# --- 2. motor and servo states ----------------------------------------------------------------


def test_motor_and_servo_states_match_mujoco_filter(runs):
    sc, rotor, servo, ours, ref = runs[1e-3]
    act, dt = sc["actuation"], sc["sim"]["dt"]
    for name, ours_x, ref_x, t_const, cmd, lim in [
        (
            "thrust",
            ours["thrust"],
            ref["thrust"],
            act["motor_time_constant_s"],
            rotor,
            (0.0, act["thrust_max_n"]),
        ),
        (
            "servo",
            ours["servo_torque"],
            ref["servo"],
            act["servo_time_constant_s"],
            servo,
            (-act["servo_torque_max_nm"], act["servo_torque_max_nm"]),
        ),
    ]:
        u = np.clip(cmd, *lim)
        spread = float(np.abs(u - ours_x[:-1]).max())
        bound = (dt / t_const) ** 4 / 120 * spread
        err = float(np.abs(ours_x - ref_x).max())
        assert err <= bound, f"{name}: {err:.3e} > RK4 bound {bound:.3e}"
        assert np.all((ours_x >= lim[0]) & (ours_x <= lim[1])), name
    clamped = np.any((rotor < 0) | (rotor > act["thrust_max_n"]), axis=1) | np.any(
        np.abs(servo) > act["servo_torque_max_nm"], axis=1
    )
    np.testing.assert_array_equal(ours["saturated"], clamped)
    assert 100 <= clamped.sum() < len(clamped), "the commands exercise the limits"


# --- 3. trajectories: second order -----------------------------------------------------------


def test_trajectories_converge_to_mujoco_at_second_order(runs):
    model = runs["model"]
    coarse_mj, fine_mj = runs[1e-3][4], runs[2.5e-4][4]
    for key, tol in (("xi", 1e-7), ("xi_dot", 1e-6)):  # measured 1.6e-9, 1.4e-8
        assert np.abs(coarse_mj[key] - fine_mj[key][::4]).max() <= tol, "MuJoCo is converged"
    errs = {}
    for name, key, cols in QUANTITIES:
        e = []
        for dt in DTS:
            _, _, _, ours, ref = runs[dt]
            stride = round(CONTROL_PERIOD / dt)
            e.append(max_diff(ours, ref, key, cols, stride, stride))
        errs[name] = e
        for coarse, fine in itertools.pairwise(e):
            assert 3.6 <= coarse / fine <= 4.4, f"{model} {name}: {e} is not second order"
        assert e[0] <= RAW_TOL[model][name], f"{model} {name}: {e[0]:.3e} at 1 ms"
    print(model, {k: f"{v[0]:.2e}" for k, v in errs.items()})


# --- 4. a wrong coefficient fails ------------------------------------------------------------


@pytest.mark.parametrize("scale", ["kappa_scale", "time_constant_scale"])
def test_one_percent_coefficient_error_is_caught(runs, scale):
    """The tolerances of item 3, scaled to 0.25 ms at second order, would fail for a 1 % error
    in ``torque_coefficient_m`` or ``motor_time_constant_s``: MuJoCo with it deviates from our
    run by more than ``MARGIN`` times the tolerance in some quantity."""
    sc, rotor, servo, ours, _ = runs[2.5e-4]
    mj = MuJoCoRotors(sc["model"], sc["actuation"], 2.5e-4, **{scale: 1.01})
    ref = mj.run(XI0, XI_DOT0, rotor, servo, sc["sim"]["control_divisor"])
    ratios = {}
    for name, key, cols in QUANTITIES:
        tol = RAW_TOL[runs["model"]][name] / 16
        ratios[name] = max_diff(ours, ref, key, cols) / tol
    print(runs["model"], scale, {k: f"{v:.0f}" for k, v in ratios.items()})
    assert max(ratios.values()) >= MARGIN, ratios
