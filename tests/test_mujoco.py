"""Physics cross-check: our ``M``, ``C xi_dot``, ``G`` against MuJoCo for the same bodies.

MuJoCo is an independent rigid-body engine. We build the aerial manipulator of docs/model.md §2 in
MJCF -- a base with a free joint, link 1 hinged about body y at ``r_0``, link 2 hinged about y
at the end of link 1 -- and map MuJoCo's generalised velocities to our coordinates.

MuJoCo's free joint has ``qpos = [p, quat (w, x, y, z)]`` and ``qvel = [p_dot (world), omega_b
(body axes)]``. Ours are ``xi_dot = [p_dot, eta_dot, q_dot]`` with ``omega_b = W(phi, theta)
eta_dot``, so ``qvel = J xi_dot`` with ``J = diag(I3, W, I2)`` and ``qacc = J xi_ddot + J_dot
xi_dot``, ``J_dot xi_dot = [0, W_dot eta_dot, 0]``. Projecting MuJoCo's equations
``M_mj qacc + bias_mj = qfrc`` onto our coordinates by the principle of virtual power
(``f = J' qfrc``)::

    M_xi = J' M_mj J,   h_xi + G_xi = J' (bias_mj + M_mj J_dot xi_dot),   G_xi = J' bias_mj|qvel=0

Tolerance: 1e-8 relative to the norm of MuJoCo's matrix/vector. The one modelling difference:
MuJoCo rejects a principal inertia below ``mjMINVAL`` (1e-15), and a thin rod has none about
its own axis, so each rod gets ``INERTIA_EPS = 1e-14`` kg m^2 there (ten times the floor).
That changes ``M`` by about ``2 * INERTIA_EPS * |W|^2``, some 1e-13 relative to ``|M| > 1``,
five orders below the tolerance (measured: 1e-15 gives agreement to round-off, 1e-12 to 1e-12).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from uam_gym import plant  # noqa: E402

RTOL = 1e-8
INERTIA_EPS = 1e-14
N_STATES = 60
# |h| below which the C xi_dot comparison is absolute (N, N m): only the exact zeros.
H_FLOOR = 1e-6

PERTURBED = {
    "m_u": 1.9,
    "i_b": [0.013, 0.017, 0.027],
    "m_1": 0.42,
    "m_2": 0.23,
    "l_1": 0.27,
    "l_2": 0.16,
    "r_0": [0.03, -0.02, -0.07],
    "g": 9.81,
}
PARTIAL = {"m_2": 0.5, "r_0": [0.01, 0.0, -0.04]}

# (id, params passed to uam_gym.plant, the complete parameters MuJoCo is built from)
PARAM_SETS = [
    ("default", None, plant.PAPER_PARAMS),
    ("paper", plant.PAPER_PARAMS, plant.PAPER_PARAMS),
    ("perturbed", PERTURBED, PERTURBED),
    ("partial", PARTIAL, {**plant.PAPER_PARAMS, **PARTIAL}),
]


# --- kinematics of our coordinates (docs/model.md §1) -------------------------------------------


def rotation(phi: float, theta: float, psi: float) -> np.ndarray:
    """``R = Rz(psi) Ry(theta) Rx(phi)``, body to world."""
    cx, sx = math.cos(phi), math.sin(phi)
    cy, sy = math.cos(theta), math.sin(theta)
    cz, sz = math.cos(psi), math.sin(psi)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def quat_zyx(phi: float, theta: float, psi: float) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of ``Rz(psi) Ry(theta) Rx(phi)``: ``qz * qy * qx``."""
    cx, sx = math.cos(phi / 2), math.sin(phi / 2)
    cy, sy = math.cos(theta / 2), math.sin(theta / 2)
    cz, sz = math.cos(psi / 2), math.sin(psi / 2)
    return np.array(
        [
            cz * cy * cx + sz * sy * sx,
            cz * cy * sx - sz * sy * cx,
            cz * sy * cx + sz * cy * sx,
            sz * cy * cx - cz * sy * sx,
        ]
    )


def euler_rate_matrix(phi: float, theta: float) -> np.ndarray:
    """``W`` with ``omega_b = W [phi_dot, theta_dot, psi_dot]``."""
    sph, cph = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    return np.array([[1, 0, -sth], [0, cph, sph * cth], [0, -sph, cph * cth]])


def euler_rate_matrix_dot(phi: float, theta: float, dphi: float, dtheta: float) -> np.ndarray:
    """``d/dt W(phi, theta)``."""
    sph, cph = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    return np.array(
        [
            [0, 0, -cth * dtheta],
            [0, -sph * dphi, cph * cth * dphi - sph * sth * dtheta],
            [0, -cph * dphi, -sph * cth * dphi - cph * sth * dtheta],
        ]
    )


def jacobian(xi: np.ndarray) -> np.ndarray:
    """``J`` with MuJoCo's ``qvel = J xi_dot``."""
    jac = np.eye(8)
    jac[3:6, 3:6] = euler_rate_matrix(xi[3], xi[4])
    return jac


def jacobian_dot_times(xi: np.ndarray, xi_dot: np.ndarray) -> np.ndarray:
    """``J_dot xi_dot = [0, W_dot eta_dot, 0]``."""
    out = np.zeros(8)
    out[3:6] = euler_rate_matrix_dot(xi[3], xi[4], xi_dot[3], xi_dot[4]) @ xi_dot[3:6]
    return out


# --- the MuJoCo model ----------------------------------------------------------------------


def mjcf(p: dict, *, option: str = "", base: str = "", actuators: str = "") -> str:
    """MJCF of the bodies of docs/model.md §2 with parameters ``p`` (complete).

    ``option`` (attributes of ``<option>``), ``base`` (elements inside the base body, e.g.
    sites) and ``actuators`` (the ``<actuator>`` block's contents) extend it for the rotor
    cross-check (tests/test_mujoco_rotors.py)."""
    j1 = p["m_1"] * p["l_1"] ** 2 / 12
    j2 = p["m_2"] * p["l_2"] ** 2 / 12
    ib, r0 = p["i_b"], p["r_0"]

    def v(*xs: float) -> str:
        return " ".join(repr(float(x)) for x in xs)

    return f"""
<mujoco model="uam">
  <compiler angle="radian" inertiafromgeom="false" balanceinertia="false"
            boundmass="0" boundinertia="0" alignfree="false"/>
  <option gravity="{v(0, 0, -p["g"])}" {option}>
    <flag contact="disable" energy="enable"/>
  </option>
  <worldbody>
    <body name="base">
      <freejoint name="base"/>
      <inertial pos="0 0 0" mass="{v(p["m_u"])}" diaginertia="{v(*ib)}"/>
      {base}
      <body name="link1" pos="{v(*r0)}">
        <joint name="q1" type="hinge" axis="0 1 0" armature="0" damping="0"/>
        <inertial pos="{v(0, 0, -p["l_1"] / 2)}" mass="{v(p["m_1"])}"
                  diaginertia="{v(j1, j1, INERTIA_EPS)}"/>
        <body name="link2" pos="{v(0, 0, -p["l_1"])}">
          <joint name="q2" type="hinge" axis="0 1 0" armature="0" damping="0"/>
          <inertial pos="{v(0, 0, -p["l_2"] / 2)}" mass="{v(p["m_2"])}"
                    diaginertia="{v(j2, j2, INERTIA_EPS)}"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>{actuators}</actuator>
</mujoco>
"""


def _full_mass(model, data) -> np.ndarray:
    dense = np.zeros((model.nv, model.nv))
    if hasattr(data, "qM"):
        mujoco.mj_fullM(model, dense, data.qM)  # MuJoCo 3: mj_fullM(m, dst, M)
    else:
        mujoco.mj_fullM(model, data, dense)  # later: mj_fullM(m, d, dst)
    return dense


class MuJoCoUAM:
    """The aerial manipulator in MuJoCo, evaluated in our coordinates."""

    def __init__(self, params: dict):
        self.model = mujoco.MjModel.from_xml_string(mjcf(params))
        self.data = mujoco.MjData(self.model)

    def _set(self, xi: np.ndarray, xi_dot: np.ndarray, f_mj: np.ndarray | None = None) -> None:
        d = self.data
        d.qpos[:3] = xi[:3]
        d.qpos[3:7] = quat_zyx(*xi[3:6])
        d.qpos[7:9] = xi[6:8]
        d.qvel[:] = jacobian(xi) @ xi_dot
        d.qfrc_applied[:] = 0.0 if f_mj is None else f_mj
        mujoco.mj_forward(self.model, d)

    def dynamics(self, xi: np.ndarray, xi_dot: np.ndarray):
        """``(M_xi, h_xi, G_xi)`` from MuJoCo.

        ``G`` is the bias at ``qvel = 0``; ``h`` is the bias with gravity switched off (not
        the difference of two biases, which would lose the digits of a small ``h``).
        """
        jac = jacobian(xi)
        self._set(xi, np.zeros(8))
        grav = jac.T @ self.data.qfrc_bias
        gravity = self.model.opt.gravity.copy()
        self.model.opt.gravity[:] = 0.0
        try:
            self._set(xi, xi_dot)
        finally:
            self.model.opt.gravity[:] = gravity
        m_mj = _full_mass(self.model, self.data)
        h = jac.T @ (self.data.qfrc_bias + m_mj @ jacobian_dot_times(xi, xi_dot))
        return jac.T @ m_mj @ jac, h, grav

    def bias(self, xi: np.ndarray, xi_dot: np.ndarray) -> np.ndarray:
        """``h_xi + G_xi`` from MuJoCo's full bias (gravity on)."""
        jac = jacobian(xi)
        self._set(xi, xi_dot)
        m_mj = _full_mass(self.model, self.data)
        return jac.T @ (self.data.qfrc_bias + m_mj @ jacobian_dot_times(xi, xi_dot))

    def acceleration(self, xi: np.ndarray, xi_dot: np.ndarray, f: np.ndarray) -> np.ndarray:
        """``xi_ddot`` from MuJoCo's own forward dynamics under our generalised force ``f``."""
        jac = jacobian(xi)
        self._set(xi, xi_dot, np.linalg.solve(jac.T, f))
        return np.linalg.solve(jac, self.data.qacc - jacobian_dot_times(xi, xi_dot))

    def energy(self, xi: np.ndarray, xi_dot: np.ndarray) -> float:
        self._set(xi, xi_dot)
        return float(self.data.energy[0] + self.data.energy[1])


# --- states --------------------------------------------------------------------------------


def special_states() -> list[tuple[np.ndarray, np.ndarray]]:
    """Simple configurations that localise a disagreement."""
    z = np.zeros(8)

    def s(xi=(), xi_dot=()):
        a, b = z.copy(), z.copy()
        for i, x in xi:
            a[i] = x
        for i, x in xi_dot:
            b[i] = x
        return a, b

    return [
        s(),  # arm straight down, level, at rest
        s(xi_dot=[(0, 0.7), (1, -0.3), (2, 0.4)]),  # pure translation
        s(xi_dot=[(5, 1.5)]),  # pure yaw rate
        s(xi_dot=[(3, 1.1)]),  # pure roll rate
        s(xi_dot=[(4, -0.9)]),  # pure pitch rate
        s(xi=[(6, 0.8)]),  # one joint moved
        s(xi=[(6, 0.8), (7, -1.2)], xi_dot=[(6, 2.0), (7, -1.0)]),  # joints moving
        s(xi=[(3, 0.4), (4, -0.6), (5, 2.0)], xi_dot=[(3, 0.5), (4, 0.5), (5, 0.5)]),
        s(xi=[(4, 1.29), (6, -2.5)], xi_dot=[(3, 1.0), (5, -1.0), (7, 3.0)]),  # near the limit
    ]


def random_states(seed: int, n: int = N_STATES) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        xi = np.concatenate(
            [
                rng.uniform(-3.0, 3.0, 3),
                [rng.uniform(-math.pi, math.pi), rng.uniform(-1.3, 1.3)],
                [rng.uniform(-math.pi, math.pi)],
                rng.uniform(-math.pi, math.pi, 2),
            ]
        )
        xi_dot = rng.normal(0.0, [1.0, 1.0, 1.0, 2.0, 2.0, 2.0, 3.0, 3.0])
        out.append((xi, xi_dot))
    return out


def all_states(seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    return special_states() + random_states(seed)


def rel_err(ours: np.ndarray, ref: np.ndarray, floor: float = 0.0) -> float:
    """``|ours - ref| / max(|ref|, floor)`` (Frobenius norms).

    ``floor`` only matters where the exact value is 0 (e.g. ``h`` under pure translation),
    where MuJoCo returns round-off of ~1e-16 and a relative error means nothing.
    """
    scale = max(float(np.linalg.norm(ref)), floor)
    return float(np.linalg.norm(ours - ref) / scale) if scale > 0 else 0.0


def _check(name: str, errors: list[tuple[float, int]], detail) -> None:
    worst, k = max(errors)
    assert worst <= RTOL, f"{name}: worst relative error {worst:.3e} at state {k}:\n{detail(k)}"


@pytest.fixture(scope="module", params=PARAM_SETS, ids=[p[0] for p in PARAM_SETS])
def case(request):
    """``(params for uam_gym.plant, MuJoCo model, seed)`` for one parameter set."""
    _, ours, full = request.param
    seed = 1000 + [p[0] for p in PARAM_SETS].index(request.param[0])
    return ours, MuJoCoUAM(full), seed


# --- the model itself ----------------------------------------------------------------------


def test_mujoco_model_has_our_bodies():
    p = PERTURBED
    m = MuJoCoUAM(p).model
    assert (m.nq, m.nv, m.nbody) == (9, 8, 4)
    np.testing.assert_array_equal(m.body_mass[1:], [p["m_u"], p["m_1"], p["m_2"]])
    np.testing.assert_array_equal(m.body_inertia[1], p["i_b"])
    np.testing.assert_array_equal(
        m.body_ipos[1:], [[0, 0, 0], [0, 0, -p["l_1"] / 2], [0, 0, -p["l_2"] / 2]]
    )
    np.testing.assert_array_equal(m.body_pos[2:], [p["r_0"], [0, 0, -p["l_1"]]])
    np.testing.assert_array_equal(m.dof_armature, 0.0)
    np.testing.assert_array_equal(m.dof_damping, 0.0)
    np.testing.assert_array_equal(m.opt.gravity, [0, 0, -p["g"]])


def test_mujoco_kinematics_match_model_md():
    """Base pose and link CoMs in MuJoCo are docs/model.md §2's ``p + R c_i`` (so the dynamics below
    compare the same bodies in the same places)."""
    p = PERTURBED
    sim = MuJoCoUAM(p)
    r0 = np.array(p["r_0"])
    for xi, xi_dot in random_states(7, 20):
        sim._set(xi, xi_dot)
        rot = rotation(*xi[3:6])
        np.testing.assert_allclose(sim.data.xmat[1].reshape(3, 3), rot, rtol=0, atol=1e-14)
        q1, q12 = xi[6], xi[6] + xi[7]
        e1 = np.array([-math.sin(q1), 0, -math.cos(q1)])
        e2 = np.array([-math.sin(q12), 0, -math.cos(q12)])
        c1 = r0 + p["l_1"] / 2 * e1
        c2 = r0 + p["l_1"] * e1 + p["l_2"] / 2 * e2
        np.testing.assert_allclose(sim.data.xipos[2], xi[:3] + rot @ c1, rtol=0, atol=1e-14)
        np.testing.assert_allclose(sim.data.xipos[3], xi[:3] + rot @ c2, rtol=0, atol=1e-14)
        # MuJoCo's body angular velocity is our W eta_dot (cvel is [world angular, linear]).
        omega_world = sim.data.cvel[1, :3]
        np.testing.assert_allclose(
            rot.T @ omega_world,
            euler_rate_matrix(xi[3], xi[4]) @ xi_dot[3:6],
            atol=1e-13,
        )


# --- M, h, G -------------------------------------------------------------------------------


def test_mass_matrix_matches_mujoco(case):
    params, sim, seed = case
    states = all_states(seed)
    pairs = [(plant.mass_matrix(xi, params), sim.dynamics(xi, xi_dot)[0]) for xi, xi_dot in states]
    for ours, _ in pairs:
        np.testing.assert_allclose(ours, ours.T, rtol=0, atol=1e-15)
        assert np.all(np.linalg.eigvalsh(ours) > 0)
    errors = [(rel_err(a, b), k) for k, (a, b) in enumerate(pairs)]
    _check("M", errors, lambda k: np.array2string(pairs[k][0] - pairs[k][1], precision=3))


def test_gravity_matches_mujoco(case):
    params, sim, seed = case
    states = all_states(seed)
    pairs = [(plant.gravity(xi, params), sim.dynamics(xi, xi_dot)[2]) for xi, xi_dot in states]
    errors = [(rel_err(a, b), k) for k, (a, b) in enumerate(pairs)]
    _check("G", errors, lambda k: f"ours {pairs[k][0]}\nmujoco {pairs[k][1]}")


def test_coriolis_matches_mujoco(case):
    params, sim, seed = case
    states = all_states(seed)
    pairs = [
        (plant.coriolis(xi, xi_dot, params), sim.dynamics(xi, xi_dot)[1]) for xi, xi_dot in states
    ]
    errors = [(rel_err(a, b, H_FLOOR), k) for k, (a, b) in enumerate(pairs)]
    _check("C xi_dot", errors, lambda k: f"ours {pairs[k][0]}\nmujoco {pairs[k][1]}")


def test_coriolis_plus_gravity_matches_mujoco_bias(case):
    """The same through MuJoCo's full bias, gravity on: ``J' (bias + M J_dot xi_dot)``."""
    params, sim, seed = case
    states = all_states(seed)
    pairs = [
        (
            plant.coriolis(xi, xi_dot, params) + plant.gravity(xi, params),
            sim.bias(xi, xi_dot),
        )
        for xi, xi_dot in states
    ]
    errors = [(rel_err(a, b), k) for k, (a, b) in enumerate(pairs)]
    _check("C xi_dot + G", errors, lambda k: f"ours {pairs[k][0]}\nmujoco {pairs[k][1]}")


def test_coriolis_is_quadratic_in_rates(case):
    params, _, seed = case
    for xi, xi_dot in random_states(seed, 10):
        h = plant.coriolis(xi, xi_dot, params)
        np.testing.assert_allclose(
            plant.coriolis(xi, -2.0 * xi_dot, params),
            4.0 * h,
            rtol=1e-12,
            atol=1e-12 * np.linalg.norm(h),
        )
        np.testing.assert_array_equal(plant.coriolis(xi, np.zeros(8), params), np.zeros(8))


# --- forward dynamics and energy -----------------------------------------------------------


def test_forward_dynamics_is_solve_of_terms(case):
    params, _, seed = case
    rng = np.random.default_rng(seed + 500)
    for xi, xi_dot in all_states(seed):
        f = rng.normal(0.0, 5.0, 8)
        m = plant.mass_matrix(xi, params)
        rhs = f - plant.coriolis(xi, xi_dot, params) - plant.gravity(xi, params)
        expected = np.linalg.solve(m, rhs)
        got = plant.forward_dynamics(xi, xi_dot, f, params)
        assert got.shape == (8,) and got.dtype == np.float64
        assert rel_err(got, expected) <= 1e-11, (got, expected)


def test_forward_dynamics_matches_mujoco(case):
    params, sim, seed = case
    rng = np.random.default_rng(seed + 600)
    errors, pairs = [], []
    for k, (xi, xi_dot) in enumerate(all_states(seed)):
        f = rng.normal(0.0, 5.0, 8)
        pairs.append(
            (
                plant.forward_dynamics(xi, xi_dot, f, params),
                sim.acceleration(xi, xi_dot, f),
            )
        )
        errors.append((rel_err(*pairs[-1]), k))
    _check("xi_ddot", errors, lambda k: f"ours {pairs[k][0]}\nmujoco {pairs[k][1]}")


def test_energy_matches_mujoco(case):
    params, sim, seed = case
    errors = []
    for k, (xi, xi_dot) in enumerate(all_states(seed)):
        ours, ref = plant.energy(xi, xi_dot, params), sim.energy(xi, xi_dot)
        errors.append((abs(ours - ref) / max(abs(ref), 1.0), k))
    _check("T + V", errors, lambda k: str(all_states(seed)[k]))


def test_default_params_are_the_papers():
    xi = np.array([0.1, -0.2, 0.3, 0.4, -0.5, 0.6, 0.7, -0.8])
    xi_dot = np.linspace(-1.0, 1.0, 8)
    for p in (None, {}, plant.PAPER_PARAMS, dict(plant.PAPER_PARAMS)):
        np.testing.assert_array_equal(plant.mass_matrix(xi, p), plant.mass_matrix(xi))
        np.testing.assert_array_equal(plant.coriolis(xi, xi_dot, p), plant.coriolis(xi, xi_dot))
        np.testing.assert_array_equal(plant.gravity(xi, p), plant.gravity(xi))
    assert not np.array_equal(plant.mass_matrix(xi, PERTURBED), plant.mass_matrix(xi))
    assert plant.gravity(np.zeros(8))[2] == pytest.approx(2.2 * 9.8, rel=1e-15)


def test_bad_params_raise_value_error():
    xi = np.zeros(8)
    with pytest.raises(ValueError, match="m_3"):
        plant.mass_matrix(xi, {"m_3": 1.0})
    with pytest.raises(ValueError, match="i_b"):
        plant.mass_matrix(xi, {"i_b": [1.0, 2.0]})
    with pytest.raises(ValueError, match=r"xi: has shape \(7,\)"):
        plant.gravity(np.zeros(7))
    with pytest.raises(ValueError, match="m_1"):
        plant.mass_matrix(xi, {"m_1": -1.0})
