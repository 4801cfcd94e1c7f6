"""What an agent sees of the actuation: ``info["tau_applied"]``, ``info["saturated"]``,
``info["rotor_thrust"]``, ``info["rotor_command"]`` and the quadrotor's
``info["commanded_attitude"]``, in the single, vector and SB3 environments, checked against
the rotor geometry (body wrench computed here, mapped with ``R`` and ``W`` of docs/model.md
§1), the thrust bounds and the single environment bit for bit."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from _uam import ENV_IDS, LAW_IDS, actions, assert_info_equal

import uam_gym
from uam_gym import _core

HEX = {"model": "hexarotor"}
QUAD = {"model": "quadrotor"}
DT = 0.001


def scenario(actuation: dict[str, Any] | None, name: str = "randomized", **sim: Any) -> dict:
    sc: dict[str, Any] = {"name": name, "sim": {"duration": 0.3, **sim}}
    if actuation is not None:
        sc["actuation"] = actuation
    return sc


def on_reference(actuation: dict[str, Any], **extra: Any) -> dict:
    """The paper scenario (no sensor noise: the controller measures the true state) started on
    its reference, ``xi_d(0)`` and ``xi_d_dot(0)``, so that the allocation is mostly in
    limits."""
    w = np.pi / 9.5
    wq = np.pi / 5
    sc = scenario(actuation, name="paper", **extra.pop("sim", {}))
    sc["initial"] = {
        "xi": [0, 0, 0, 0, 0, 0, 1.0, -0.5],
        "xi_dot": [w, w, 1.0, 0, 0, 0, 0.5 * wq, 0.5 * wq],
    }
    sc.update(extra)
    return sc


# -- R, W of docs/model.md §1, and the rotor wrench written out here ------------------------


def rotation(phi: float, theta: float, psi: float) -> np.ndarray:
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    return np.array(
        [
            [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
            [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
            [-st, ct * sf, ct * cf],
        ]
    )


def euler_rate_matrix(phi: float, theta: float) -> np.ndarray:
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    return np.array([[1, 0, -st], [0, cf, sf * ct], [0, -sf, cf * ct]])


def body_wrench(geo: dict[str, Any], f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Force and torque about the base origin, body axes, of rotor thrusts ``f``: each rotor
    pushes ``f_i a_i`` at ``r_i`` and its drag torque is ``-spin_i kappa_i f_i a_i``."""
    force = np.zeros(3)
    torque = np.zeros(3)
    for r, a, s, k, fi in zip(
        geo["position"], geo["axis"], geo["spin"], geo["torque_coefficient"], f, strict=True
    ):
        force += fi * a
        torque += fi * (np.cross(r, a) - s * k * a)
    return force, torque


def generalized(force_b: np.ndarray, torque_b: np.ndarray, xi: np.ndarray) -> np.ndarray:
    """``[R f_b; W' tau_b]``: power ``tau_b . omega = tau_b . W eta_dot``."""
    return np.concatenate(
        [rotation(*xi[3:6]) @ force_b, euler_rate_matrix(xi[3], xi[4]).T @ torque_b]
    )


def wrench_matrix(geo: dict[str, Any]) -> np.ndarray:
    """``A`` (6 x n) with ``[f_b; tau_b] = A f``, column by column from ``body_wrench``."""
    n = len(geo["spin"])
    return np.array([np.concatenate(body_wrench(geo, np.eye(n)[i])) for i in range(n)]).T


def per_physics_step(env_id: str, sc: dict, n: int, seed: int, **kw: Any):
    """``n`` agent steps of one physics step each with random actions: yields the true state
    before the step (where the control update measured and the core mapped the thrusts),
    the info after it."""
    env = gym.make(env_id, scenario=sc, agent_period=DT, **kw)
    _, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(n):
        xi = env.unwrapped.state()[0]
        _, _, term, trunc, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
        yield xi, info
        if term or trunc:
            return


# -- keys, shapes, dtypes ------------------------------------------------------------------


@pytest.mark.parametrize("env_id", LAW_IDS)
@pytest.mark.parametrize(
    ("actuation", "rotors"), [(None, 0), ({"model": "ideal"}, 0), (HEX, 6), (QUAD, 4)]
)
def test_single_env_actuation_keys_shapes_and_reset_values(env_id, actuation, rotors):
    env = gym.make(env_id, scenario=scenario(actuation))
    _, info = env.reset(seed=3)
    extra = {"tau_applied", "saturated"}
    if rotors:
        extra |= {"rotor_thrust", "rotor_command"}
    if actuation == QUAD:
        extra.add("commanded_attitude")
    assert set(info) == {"eps1", "eps2", "d", "d_hat", "tau", "rule_count"} | extra
    # Before the first control update nothing was commanded or applied.
    assert info["saturated"] is False
    for key in extra - {"saturated"}:
        assert info[key].dtype == np.float64
        np.testing.assert_array_equal(info[key], 0.0)
    a = np.zeros(env.action_space.shape, np.float32)
    for _ in range(5):
        info = env.step(a)[4]
    assert set(info) == {"eps1", "eps2", "d", "d_hat", "tau", "rule_count"} | extra
    assert type(info["saturated"]) is bool
    assert info["tau_applied"].shape == (8,)
    if rotors:
        assert info["rotor_thrust"].shape == info["rotor_command"].shape == (rotors,)
        assert info["rotor_thrust"].sum() > 0.0  # flying
    else:
        # The ideal plant receives the command itself.
        np.testing.assert_array_equal(info["tau_applied"], info["tau"])
        assert info["saturated"] is False
    if actuation == QUAD:
        assert info["commanded_attitude"].shape == (3,)
        # psi_c is the reference's yaw (0 in the paper reference).
        assert info["commanded_attitude"][2] == 0.0
        assert np.abs(info["commanded_attitude"][:2]).max() > 0.0
    for key in extra - {"saturated"}:
        assert np.isfinite(info[key]).all()


def test_rotor_geometry_of_the_presets():
    ideal = _core.rotor_geometry(scenario(None))
    assert ideal["model"] == "ideal" and ideal["position"].shape == (0, 3)
    hexa = _core.rotor_geometry(scenario(HEX))
    assert hexa["model"] == "hexarotor" and hexa["axis"].shape == (6, 3)
    np.testing.assert_allclose(np.linalg.norm(hexa["axis"], axis=1), 1.0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(hexa["position"], axis=1), 0.275, atol=1e-15)
    # Alternating tilt of 20 deg about the arm.
    np.testing.assert_allclose(hexa["axis"][:, 2], np.cos(np.radians(20)), atol=1e-15)
    np.testing.assert_array_equal(hexa["spin"], [1, -1, 1, -1, 1, -1])
    assert np.linalg.matrix_rank(wrench_matrix(hexa)) == 6
    quad = _core.rotor_geometry(scenario({**QUAD, "thrust_max_n": 12.0}))
    assert quad["thrust_max_n"] == 12.0
    np.testing.assert_array_equal(quad["axis"], np.tile([0.0, 0.0, 1.0], (4, 1)))
    assert np.linalg.matrix_rank(wrench_matrix(quad)) == 4
    with pytest.raises(uam_gym.ConfigError, match=r"actuation\.tilt_deg"):
        _core.rotor_geometry(scenario({"model": "hexarotor", "tilt_deg": 0.0}))


# -- the physics -----------------------------------------------------------------------------


@pytest.mark.parametrize("actuation", [HEX, QUAD, {**HEX, "motor_time_constant_s": 0.0}])
@pytest.mark.parametrize("seed", [0, 1])
def test_applied_thrusts_stay_in_bounds_and_tau_applied_is_their_generalized_force(
    actuation, seed
):
    # Randomised scenario with sensor noise: the core maps the thrusts at the TRUE state, so
    # this also checks that env.unwrapped.state() is the plant's state, not the measurement.
    sc = scenario(actuation)
    geo = _core.rotor_geometry(sc)
    f_max = geo["thrust_max_n"]
    kw = {"authority": [8.0, 8.0, 8.0, 1.0, 1.0, 1.0, 1.0, 1.0]}
    n = 0
    for xi, info in per_physics_step(ENV_IDS[0], sc, 300, seed, **kw):
        for key in ("rotor_thrust", "rotor_command"):
            assert (info[key] >= 0.0).all() and (info[key] <= f_max).all(), key
        assert np.isfinite(info["tau_applied"]).all()
        expect = generalized(*body_wrench(geo, info["rotor_thrust"]), xi)
        scale = max(1.0, np.abs(expect).max())
        np.testing.assert_allclose(info["tau_applied"][:6], expect, rtol=0, atol=1e-9 * scale)
        n += 1
    # The paper's gains lose the lagged hexarotor within a few tenths of a second.
    assert n >= 100


def test_hexarotor_in_limit_commands_are_applied_exactly_and_saturation_is_the_bound():
    # Lag-free motors and servos, a servo limit that never binds, no sensor noise: the
    # allocation solves A u = [R' tau_p; W^-T tau_eta] at the state the controller saw, and
    # `saturated` is exactly "u leaves [0, thrust_max_n]" (the rotor bounds).
    act = {**HEX, "motor_time_constant_s": 0.0, "servo_time_constant_s": 0.0}
    act["servo_torque_max_nm"] = 1e6
    sc = on_reference(act)
    geo = _core.rotor_geometry(sc)
    a_inv = np.linalg.inv(wrench_matrix(geo))
    f_max = geo["thrust_max_n"]
    # Residual forces up to 3 N push some updates beyond what the rotors can give.
    kw = {"authority": [3.0, 3.0, 3.0, 0.05, 0.05, 0.05, 0.05, 0.05]}
    counts = {True: 0, False: 0}
    for xi, info in per_physics_step(ENV_IDS[0], sc, 300, 4, **kw):
        tau = info["tau"]
        f_b = rotation(*xi[3:6]).T @ tau[:3]
        t_b = np.linalg.solve(euler_rate_matrix(xi[3], xi[4]).T, tau[3:6])
        u = a_inv @ np.concatenate([f_b, t_b])
        scale = np.abs(u).max()
        outside = bool((u < -1e-9 * scale).any() or (u > f_max + 1e-9 * scale).any())
        inside = bool((u > 1e-9 * scale).all() and (u < f_max - 1e-9 * scale).all())
        assert info["saturated"] == outside or not (inside or outside)
        counts[info["saturated"]] += 1
        if not info["saturated"]:
            np.testing.assert_allclose(info["rotor_command"], u, rtol=0, atol=1e-9 * scale)
            # Without lag the thrusts are the commands, and the plant gets the command.
            np.testing.assert_array_equal(info["rotor_thrust"], info["rotor_command"])
            t_scale = max(1.0, np.abs(tau).max())
            np.testing.assert_allclose(info["tau_applied"], tau, rtol=0, atol=1e-9 * t_scale)
        else:
            # Saturated: the allocation scaled the wrench, so the command is not u (it usually
            # puts a rotor on a bound; not always: the body-z force is cut before the lateral
            # force is added, which may move the binding rotor off its bound).
            assert np.abs(info["rotor_command"] - u).max() > 1e-6 * scale
    assert counts[True] >= 10 and counts[False] >= 10, counts


@pytest.mark.parametrize("seed", [0, 5])
def test_quadrotor_applied_force_is_along_body_z_and_saturation_agrees_with_the_bounds(seed):
    sc = scenario(QUAD)
    f_max = _core.rotor_geometry(sc)["thrust_max_n"]
    n = 0
    for xi, info in per_physics_step(ENV_IDS[1], sc, 200, seed):
        force = info["tau_applied"][:3]
        z_b = rotation(*xi[3:6])[:, 2]
        assert np.linalg.norm(np.cross(force, z_b)) <= 1e-12 * np.linalg.norm(force)
        assert force @ z_b >= 0.0  # rotors only push
        c = info["rotor_command"]
        if not info["saturated"]:
            assert ((c > 0.0) & (c < f_max)).all()
        n += 1
    assert n > 50


def test_quadrotor_attitude_metrics_are_against_the_commanded_attitude():
    # A quadrotor that survives to its (short) t_a: oracle estimator, lag-free strong rotors,
    # started on the reference (docs/model.md §7: phi, theta against the commanded attitude).
    act = {
        **QUAD,
        "thrust_max_n": 1000.0,
        "motor_time_constant_s": 0.0,
        "servo_time_constant_s": 0.0,
        "torque_coefficient_m": 0.05,
    }
    sc = on_reference(act, sim={"duration": 0.5}, controller={"t_a": 0.2})
    env = gym.make(ENV_IDS[0], scenario=sc, estimator="oracle", agent_period=DT)
    env.reset(seed=0)
    errors, reference_errors = [], []
    zero = np.zeros(8, np.float32)
    k = 0
    while True:
        xi = env.unwrapped.state()[0]  # the metrics sample of the update at t = k dt
        _, _, term, trunc, info = env.step(zero)
        if k * DT >= 0.2 - 0.5 * DT:
            errors.append(info["commanded_attitude"][:2] - xi[3:5])
            reference_errors.append(-xi[3:5])  # phi_d = theta_d = 0
        k += 1
        if term or trunc:
            break
    assert trunc and not term
    m = info["metrics"]
    e, r = np.array(errors), np.array(reference_errors)
    for k, name in enumerate(("phi", "theta")):
        rmse = np.sqrt(np.mean(e[:, k] ** 2))
        assert m["steady_state_rmse"][name] == pytest.approx(rmse, rel=1e-12)
        assert m["steady_state_peak"][name] == pytest.approx(np.abs(e[:, k]).max(), rel=1e-12)
        # ... and not against the reference's level attitude.
        assert abs(np.sqrt(np.mean(r[:, k] ** 2)) - rmse) > 1e-3 * rmse


# -- the vector environments ---------------------------------------------------------------


def short(actuation: dict[str, Any] | None) -> dict:
    return scenario(actuation, duration=0.05)


@pytest.mark.parametrize(("env_id", "actuation"), [(ENV_IDS[0], HEX), (ENV_IDS[1], QUAD)])
def test_vector_actuation_keys_equal_sync_vector_env_bit_for_bit(env_id, actuation):
    kw = {"scenario": short(actuation)}
    n = 3
    ours = gym.make_vec(env_id, n, vectorization_mode="vector_entry_point", **kw)
    sync = gym.make_vec(env_id, n, vectorization_mode="sync", **kw)
    assert_info_equal(ours.reset(seed=7)[1], sync.reset(seed=7)[1])
    rotors = 6 if actuation == HEX else 4
    ended = 0
    for a in actions(env_id, 14, n, seed=2):
        r1, r2 = ours.step(a), sync.step(a)
        for x, y in zip(r1[:4], r2[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        info = r1[4]
        assert_info_equal(info, r2[4])
        assert info["rotor_thrust"].shape == info["rotor_command"].shape == (n, rotors)
        assert info["rotor_thrust"].dtype == np.float64 and info["saturated"].dtype == np.bool_
        assert info["_rotor_thrust"].all() and info["tau_applied"].shape == (n, 8)
        assert ("commanded_attitude" in info) == (actuation == QUAD)
        for key in ("rotor_thrust", "rotor_command", "tau_applied"):
            assert np.isfinite(info[key]).all()
        ended += int(np.sum(r1[2] | r1[3]))
    assert ended >= n  # autoreset crossed


def test_vector_ideal_has_no_rotor_keys_and_tau_applied_is_tau():
    env_id = ENV_IDS[0]
    kw = {"scenario": short(None)}
    ours = gym.make_vec(env_id, 2, vectorization_mode="vector_entry_point", **kw)
    sync = gym.make_vec(env_id, 2, vectorization_mode="sync", **kw)
    assert_info_equal(ours.reset(seed=1)[1], sync.reset(seed=1)[1])
    for a in actions(env_id, 8, 2, seed=3):
        info = ours.step(a)[4]
        assert_info_equal(info, sync.step(a)[4])
        assert not {"rotor_thrust", "rotor_command", "commanded_attitude"} & set(info)
        np.testing.assert_array_equal(info["tau_applied"], info["tau"])
        assert info["saturated"].dtype == np.bool_ and not info["saturated"].any()


def test_vector_members_with_and_without_rotors_equal_sync_vector_env():
    # A hexarotor base; two members reset onto the ideal plant for one episode.
    env_id = ENV_IDS[0]
    kw = {"scenario": short(HEX)}
    ours = gym.make_vec(env_id, 4, vectorization_mode="vector_entry_point", **kw)
    sync = gym.make_vec(env_id, 4, vectorization_mode="sync", **kw)
    for v in (ours, sync):
        v.reset(seed=3)
    mask = np.array([False, True, False, True])
    opts = {"reset_mask": mask, "scenario": short(None)}
    o1, i1 = ours.reset(seed=20, options=opts)
    o2, i2 = sync.reset(seed=20, options=opts)
    np.testing.assert_array_equal(o1, o2)
    assert_info_equal(i1, i2)
    assert "rotor_thrust" not in i1  # the members reset have no rotors
    for t, a in enumerate(actions(env_id, 12, 4, seed=6)):
        r1, r2 = ours.step(a), sync.step(a)
        assert_info_equal(r1[4], r2[4])
        rotors = r1[4]["_rotor_thrust"]
        if t < 5:  # the ideal episode of members 1 and 3 (then autoreset onto the base)
            np.testing.assert_array_equal(rotors, ~mask)
            np.testing.assert_array_equal(r1[4]["rotor_thrust"][mask], 0.0)
            assert r1[4]["rotor_thrust"].shape == (4, 6)


@pytest.mark.parametrize("actuation", [None, HEX, QUAD])
def test_sb3_adapter_actuation_keys_equal_dummy_vec_env(actuation):
    from stable_baselines3.common.vec_env import DummyVecEnv

    from uam_gym.sb3 import UAMSB3VecEnv

    env_id = ENV_IDS[0]
    kw = {"scenario": short(actuation)}
    ours = UAMSB3VecEnv(env_id, 2, **kw)
    dummy = DummyVecEnv([lambda: gym.make(env_id, **kw) for _ in range(2)])
    ours.seed(5)
    dummy.seed(5)
    np.testing.assert_array_equal(ours.reset(), dummy.reset())
    for x, y in zip(ours.reset_infos, dummy.reset_infos, strict=True):
        assert_info_equal(x, y)
    for a in actions(env_id, 12, 2, seed=8):
        o1, _, _, infos1 = ours.step(a)
        o2, _, _, infos2 = dummy.step(a)
        np.testing.assert_array_equal(o1, o2)
        for x, y in zip(infos1, infos2, strict=True):
            assert_info_equal(x, y)
            assert ("rotor_thrust" in x) == (actuation is not None)
