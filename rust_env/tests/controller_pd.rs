//! The computed-torque PD (law `pd`, docs/model.md §5): its command by hand, the linear
//! error dynamics it produces on the exact model against the closed-form response, its
//! integrator's clamp, and that it flies the hexarotor levels (the levels' witness).

use uam_env::controller::{ComputedTorque, ControlLaw, Law, LawInput, Overrides, PdGains};
use uam_env::plant::Dynamics;
use uam_env::reference::RefSample;
use uam_env::{EstimatorKind, Scenario, Sim, Vec8};

mod common;
use common::hand_mass_matrix;

fn hand_case() -> (RefSample, Vec8, Vec8, Dynamics) {
    let r = RefSample {
        xi: Vec8::from([0.4, -1.3, 2.2, 0.05, -0.11, 0.3, 1.2, -0.45]),
        xi_dot: Vec8::from([0.8, 0.25, 1.0, -0.2, 0.33, 0.14, -0.6, 0.9]),
        xi_ddot: Vec8::from([-0.37, 0.58, 0.0, 0.21, -0.44, 0.12, 0.95, -0.29]),
    };
    let eps1 = Vec8::from([0.31, -0.47, 0.12, -0.08, 0.23, -0.61, 0.74, -0.19]);
    let eps2 = Vec8::from([-0.52, 0.36, 0.91, -0.27, 0.15, -0.83, 0.44, 0.68]);
    let dynamics = Dynamics {
        m: hand_mass_matrix(),
        h: Vec8::from([0.13, -0.27, 0.41, -0.052, 0.066, -0.018, 0.091, -0.033]),
        g: Vec8::from([0.0, 0.0, 21.7, 0.12, -0.43, 0.0071, -0.86, 0.24]),
    };
    (r, r.xi - eps1, r.xi_dot - eps2, dynamics)
}

fn gains() -> PdGains {
    PdGains {
        omega: [5.0, 6.0, 7.0, 18.0, 20.0, 22.0, 11.0, 13.0],
        zeta: [1.0, 0.7, 1.3, 1.0, 0.4, 0.9, 1.0, 0.6],
        ..PdGains::default()
    }
}

/// `tau = h + G + M (xi_d'' + Kp eps1 + Kd eps2) - d_hat + residual` written out, and the
/// adaptation error `s = eps2 + (Kp / Kd) eps1`; with the overrides' stiffness and damping
/// multipliers.
#[test]
fn pd_command_by_hand() {
    let (r, xi, xi_dot, dy) = hand_case();
    let g = gains();
    let d_hat = Vec8::from([0.71, -0.38, 1.9, 0.043, -0.067, 0.029, -0.11, 0.085]);
    let residual = Vec8::from([0.2, -0.15, 0.33, -0.021, 0.017, 0.034, -0.045, 0.026]);
    for (ks, kds) in [(1.0, 1.0), (1.7, 0.6)] {
        let mut law = ComputedTorque::new(&g);
        let ov = Overrides {
            stiffness_scale: ks,
            damping_scale: kds,
            residual,
            ..Overrides::nominal(&Default::default())
        };
        let out = law.command(&LawInput {
            t: 0.3,
            reference: &r,
            xi: &xi,
            xi_dot: &xi_dot,
            dynamics: &dy,
            overrides: &ov,
            d_hat_prev: &Vec8::zeros(),
            dt: 1e-3,
        });
        let tau = uam_env::controller::computed_torque(&dy, &out.terms.accel, &d_hat, &residual);
        let mut a = [0.0; 8];
        for k in 0..8 {
            let (w, z) = (g.omega[k], g.zeta[k]);
            let (kp, kd) = (w * w * ks, 2.0 * z * w * kds);
            let (e1, e2) = (r.xi[k] - xi[k], r.xi_dot[k] - xi_dot[k]);
            a[k] = r.xi_ddot[k] + kp * e1 + kd * e2;
            let s = e2 + kp / kd * e1;
            assert!((out.terms.delta[k] - s).abs() < 1e-12, "s[{k}]");
        }
        for i in 0..8 {
            let mut m_a = 0.0;
            for (j, a_j) in a.iter().enumerate() {
                m_a += dy.m[(i, j)] * a_j;
            }
            let want = dy.h[i] + dy.g[i] + m_a - d_hat[i] + residual[i];
            assert!(
                (tau[i] - want).abs() <= 1e-12 * want.abs().max(1.0),
                "tau[{i}] = {} but by hand {want} (scales {ks}, {kds})",
                tau[i]
            );
        }
        assert!(out.geometric.is_none());
    }
}

/// The integral term: `z' = eps1` clamped to `±integral_limit`; `a` gains `Ki z`.
#[test]
fn pd_integrator_is_clamped() {
    let (r, xi, xi_dot, dy) = hand_case();
    let mut g = gains();
    g.ki = [3.0; 8];
    g.integral_limit = [0.05; 8];
    let mut law = ComputedTorque::new(&g);
    let mut no_i = ComputedTorque::new(&gains());
    let ov = Overrides::nominal(&Default::default());
    let input = LawInput {
        t: 0.0,
        reference: &r,
        xi: &xi,
        xi_dot: &xi_dot,
        dynamics: &dy,
        overrides: &ov,
        d_hat_prev: &Vec8::zeros(),
        dt: 0.01,
    };
    let base = no_i.command(&input).terms.accel;
    let eps1 = r.xi - xi;
    // One step: z = eps1 dt (|eps1| dt <= 0.0074 < 0.05, inside the clamp).
    let a1 = law.command(&input).terms.accel;
    for k in 0..8 {
        assert!(
            (a1[k] - base[k] - 3.0 * eps1[k] * 0.01).abs() < 1e-12,
            "step 1 [{k}]"
        );
    }
    // Many steps: the state stops at the limit with the error's sign.
    for _ in 0..200 {
        law.command(&input);
    }
    for k in 0..8 {
        assert_eq!(law.integral()[k], 0.05 * eps1[k].signum(), "clamped [{k}]");
    }
    law.reset();
    assert_eq!(*law.integral(), Vec8::zeros());
}

/// The closed-form response of `e'' + 2 zeta w e' + w^2 e = 0` from `(e0, v0)` at `t`.
fn closed_form(w: f64, zeta: f64, e0: f64, v0: f64, t: f64) -> f64 {
    if zeta == 1.0 {
        (e0 + (v0 + w * e0) * t) * (-w * t).exp()
    } else {
        let wd = w * (1.0 - zeta * zeta).sqrt();
        (-zeta * w * t).exp() * (e0 * (wd * t).cos() + (v0 + zeta * w * e0) / wd * (wd * t).sin())
    }
}

/// The largest `|eps1 - closed form|` over the channels, sampled every 0.05 s of a 0.6-s
/// run of the PD on the exact model with the oracle, physics and control step `dt`.
fn worst_gap_to_closed_form(dt: f64, omega: [f64; 8], zeta: [f64; 8]) -> f64 {
    let mut sc = Scenario::paper().with_estimator(EstimatorKind::Oracle);
    sc.controller.law = Law::Pd;
    sc.controller.pd = PdGains {
        omega,
        zeta,
        ..PdGains::default()
    };
    sc.sim.dt = dt;
    sc.sim.duration = 0.6;
    let r0 = sc.reference.eval(0.0);
    let e0 = [0.05, -0.04, 0.03, 0.02, -0.03, 0.04, 0.1, -0.08];
    let v0 = [-0.1, 0.2, 0.05, -0.3, 0.1, 0.2, -0.4, 0.5];
    for k in 0..8 {
        sc.initial.xi[k] = r0.xi[k] - e0[k];
        sc.initial.xi_dot[k] = r0.xi_dot[k] - v0[k];
    }
    let mut sim = Sim::new(&sc).unwrap();
    let ov = Overrides::nominal(&sc.controller);
    let per_sample = (0.05 / dt).round() as u64;
    let mut worst: f64 = 0.0;
    for _ in 0..12 {
        sim.step(per_sample, &ov).unwrap();
        let t = sim.t();
        let (e1, _) = sim.true_errors();
        for k in 0..8 {
            let want = closed_form(omega[k], zeta[k], e0[k], v0[k], t);
            worst = worst.max((e1[k] - want).abs());
        }
    }
    assert!(sim.terminated().is_none());
    worst
}

/// On the exact model (no mismatch, no sensor, ideal actuation) with the oracle's
/// `d_hat = d`, the PD makes every channel's error a linear second-order system: the
/// simulated `eps1` against the closed form, critically damped on some channels and
/// underdamped (zeta 0.3-0.7) on others. The command is held over each control period
/// while the state moves, a first-order discretisation error: at a 2-us period the gap is
/// below 1e-6 (the errors themselves are 1e-2 to 1e-1), and it shrinks in proportion to the
/// period (5x from 10 us), so it is the hold and not a wrong coefficient (a sign error or
/// `Kp`, `Kd` swapped moves the response by 1e-2).
#[test]
fn pd_error_obeys_the_linear_second_order_dynamics() {
    let omega = [4.0, 6.0, 5.0, 15.0, 20.0, 18.0, 12.0, 10.0];
    let zeta = [1.0, 0.5, 1.0, 0.3, 1.0, 0.7, 1.0, 0.4];
    let fine = worst_gap_to_closed_form(2e-6, omega, zeta);
    assert!(fine < 1e-6, "gap {fine} at dt = 2 us");
    let coarse = worst_gap_to_closed_form(1e-5, omega, zeta);
    let ratio = coarse / fine;
    assert!(
        (3.5..7.0).contains(&ratio),
        "gap {coarse} at 10 us, {fine} at 2 us: ratio {ratio}"
    );
}

/// The level's witness: the PD with no estimator flies the whole 40-s episode of the
/// hexarotor levels (`realistic`: 30-ms motors, 10-ms latency; `actuated`: 10-ms motors).
#[test]
fn pd_flies_realistic_and_actuated_without_an_estimator() {
    for level in ["realistic", "actuated"] {
        for seed in [0, 3] {
            let mut sc = Scenario::preset(level)
                .unwrap()
                .with_estimator(EstimatorKind::None);
            sc.controller.law = Law::Pd;
            let mut sim = Sim::with_seed(&sc, seed).unwrap();
            let m = sim
                .run(&Overrides::nominal(&sc.controller), |_| {})
                .unwrap();
            assert_eq!(m.terminated, None, "{level} seed {seed}: t_end {}", m.t_end);
            assert!(m.t_end >= 40.0 - 1e-9);
            let x = m.steady_state_rmse["x"];
            assert!(x < 10.0, "{level} seed {seed}: x RMSE {x} cm");
        }
    }
}
