//! The arbitrary-time law by hand (paper E14, E16, E17; docs/model.md §5): `eps2d`, `delta`, `Xi`
//! and E16's `tau` at chosen errors and times to go, before `t_a`, at the floor `t_floor`, in
//! `hold` mode with `s_hold` and in `literal` mode, and the same law inside a closed-loop run.
//!
//! The expected values are written from the paper's printed forms, not from the crate's
//! helpers: E14 as `-rho_1 (e^eps1 - 1) / (e^eps1 s)` and E17's last term as
//! `rho_2 (e^delta - 1) / (e^delta s)` (the crate uses `1 - e^-x` through `exp_m1`). Every
//! channel has a different, non-zero, non-unit error and `s != 1`, so a wrong exponent, a wrong
//! coefficient or a dropped term moves some component by far more than the 1e-12 tolerance.

use uam_env::controller::{control, law_terms, ControllerConfig, LawTerms, PostTa};
use uam_env::plant::{Dynamics, Plant};
use uam_env::reference::RefSample;
use uam_env::{EstimatorKind, Overrides, Scenario, Sim, Vec8};

mod common;
use common::hand_mass_matrix;

const TOL: f64 = 1e-12;

/// Gains passed per step (they differ from the config's, which `law_terms` must ignore).
const RHO_1: f64 = 1.7;
const RHO_2: f64 = 2.3;

fn cfg(post_ta: PostTa) -> ControllerConfig {
    ControllerConfig {
        rho_1: 5.0,
        rho_2: 7.0,
        t_0: 0.0,
        t_a: 2.5,
        t_floor: 0.03,
        post_ta,
        s_hold: 0.37,
        ..ControllerConfig::default()
    }
}

/// A reference and a measured state whose errors are `eps1`, `eps2` below (up to the one
/// rounding of `xi_d - xi`, which the expected values reproduce by forming the same
/// difference).
fn reference_and_state() -> (RefSample, Vec8, Vec8) {
    let eps1 = Vec8::from([0.31, -0.47, 0.12, -0.08, 0.23, -0.61, 0.74, -0.19]);
    let eps2 = Vec8::from([-0.52, 0.36, 0.91, -0.27, 0.15, -0.83, 0.44, 0.68]);
    let r = RefSample {
        xi: Vec8::from([0.4, -1.3, 2.2, 0.05, -0.11, 0.3, 1.2, -0.45]),
        xi_dot: Vec8::from([0.8, 0.25, 1.0, -0.2, 0.33, 0.14, -0.6, 0.9]),
        xi_ddot: Vec8::from([-0.37, 0.58, 0.0, 0.21, -0.44, 0.12, 0.95, -0.29]),
    };
    (r, r.xi - eps1, r.xi_dot - eps2)
}

/// E14/E17 written from the paper at time to go `s` (`None`: the literal law after `t_a`).
/// Returns `(eps2d, delta, Xi)`.
fn hand_terms(eps1: &Vec8, eps2: &Vec8, s: Option<f64>) -> (Vec8, Vec8, Vec8) {
    let mut eps2d = Vec8::zeros();
    let mut delta = Vec8::zeros();
    let mut xi = Vec8::zeros();
    for i in 0..8 {
        let (e1, e2) = (eps1[i], eps2[i]);
        match s {
            None => {
                // E14/E17 "otherwise": eps2d = 0, so delta = eps2, and Xi = 0.
                delta[i] = e2;
            }
            Some(s) => {
                let ee = e1.exp();
                eps2d[i] = -RHO_1 * (ee - 1.0) / (ee * s);
                delta[i] = e2 - eps2d[i];
                let ed = delta[i].exp();
                xi[i] = RHO_1 * (-e1).exp() * e2 / s
                    + RHO_1 * (1.0 - (-e1).exp()) / (s * s)
                    + RHO_2 * (ed - 1.0) / (ed * s);
            }
        }
    }
    (eps2d, delta, xi)
}

fn assert_vec_close(what: &str, got: &Vec8, want: &Vec8) {
    for i in 0..8 {
        let tol = TOL * want[i].abs().max(1e-300);
        assert!(
            (got[i] - want[i]).abs() <= tol,
            "{what}[{i}] = {} but by hand {}",
            got[i],
            want[i]
        );
    }
}

/// The crate's terms at `t` against the hand values at time to go `s`.
fn check_terms_at(c: &ControllerConfig, t: f64, s: Option<f64>) -> LawTerms {
    let (r, xi, xi_dot) = reference_and_state();
    let terms = law_terms(c, t, RHO_1, RHO_2, &r, &xi, &xi_dot);
    let eps1 = r.xi - xi;
    let eps2 = r.xi_dot - xi_dot;
    let (eps2d, delta, xi_term) = hand_terms(&eps1, &eps2, s);
    assert_eq!(terms.eps1, eps1, "eps1 = xi_d - xi");
    assert_eq!(terms.eps2, eps2, "eps2 = xi_d_dot - xi_dot");
    assert_vec_close(&format!("delta(t={t})"), &terms.delta, &delta);
    // eps2d is not returned; it is eps2 - delta.
    if s.is_some() {
        assert_vec_close(
            &format!("eps2d(t={t})"),
            &(terms.eps2 - terms.delta),
            &eps2d,
        );
    } else {
        assert_eq!(terms.delta, terms.eps2, "literal: eps2d = 0 exactly");
    }
    assert_vec_close(&format!("Xi(t={t})"), &terms.xi_term, &xi_term);
    terms
}

#[test]
fn e14_e17_before_t_a_use_the_time_to_go() {
    let c = cfg(PostTa::Hold);
    // s = t_a - t = 1.6 (s^2 = 2.56, so s vs s^2 vs s^3 all differ).
    check_terms_at(&c, 0.9, Some(2.5 - 0.9));
    // Near t_0 as well: s = 2.5 - 0.013.
    check_terms_at(&c, 0.013, Some(2.5 - 0.013));
}

#[test]
fn e14_e17_at_the_floor_use_t_floor() {
    let c = cfg(PostTa::Hold);
    // t_a - t = 0.01 < t_floor = 0.03, and 0.002 just before t_a.
    check_terms_at(&c, 2.49, Some(0.03));
    check_terms_at(&c, 2.498, Some(0.03));
    // Just above the floor the true time to go is used: t_a - t = 0.05.
    check_terms_at(&c, 2.45, Some(2.5 - 2.45));
}

#[test]
fn hold_mode_after_t_a_freezes_the_time_to_go_at_s_hold() {
    let c = cfg(PostTa::Hold);
    for t in [2.5, 2.51, 3.2, 40.0] {
        check_terms_at(&c, t, Some(0.37));
    }
}

#[test]
fn literal_mode_after_t_a_has_no_virtual_control_and_no_xi() {
    let c = cfg(PostTa::Literal);
    for t in [2.5, 3.2, 40.0] {
        let terms = check_terms_at(&c, t, None);
        assert_eq!(terms.xi_term, Vec8::zeros());
    }
    // Before t_a the literal mode is the full law.
    check_terms_at(&c, 0.9, Some(1.6));
    check_terms_at(&c, 2.49, Some(0.03));
}

#[test]
fn e16_by_hand_in_every_mode() {
    let m = hand_mass_matrix();
    assert!(m.symmetric_eigen().eigenvalues.min() > 0.0);
    let dynamics = Dynamics {
        m,
        h: Vec8::from([0.13, -0.27, 0.41, -0.052, 0.066, -0.018, 0.091, -0.033]),
        g: Vec8::from([0.0, 0.0, 21.7, 0.12, -0.43, 0.0071, -0.86, 0.24]),
    };
    let d_hat = Vec8::from([0.71, -0.38, 1.9, 0.043, -0.067, 0.029, -0.11, 0.085]);
    let residual = Vec8::from([0.2, -0.15, 0.33, -0.021, 0.017, 0.034, -0.045, 0.026]);
    let (r, xi, xi_dot) = reference_and_state();
    let cases = [
        (PostTa::Hold, 0.9, Some(1.6)),
        (PostTa::Hold, 2.49, Some(0.03)),
        (PostTa::Hold, 3.2, Some(0.37)),
        (PostTa::Literal, 3.2, None),
    ];
    for (mode, t, s) in cases {
        let terms = law_terms(&cfg(mode), t, RHO_1, RHO_2, &r, &xi, &xi_dot);
        let tau = control(&dynamics, &r, &terms, &d_hat, &residual);
        // tau = C xi_dot + G + M (xi_d_ddot + eps1) - d_hat + M Xi, plus the residual,
        // with the matrix products written out.
        let eps1 = r.xi - xi;
        let (_, _, xi_term) = hand_terms(&eps1, &(r.xi_dot - xi_dot), s);
        let mut want = Vec8::zeros();
        for i in 0..8 {
            let mut m_a = 0.0;
            let mut m_xi = 0.0;
            for j in 0..8 {
                m_a += m[(i, j)] * (r.xi_ddot[j] + eps1[j]);
                m_xi += m[(i, j)] * xi_term[j];
            }
            want[i] = dynamics.h[i] + dynamics.g[i] + m_a - d_hat[i] + m_xi + residual[i];
        }
        assert_vec_close(&format!("tau({mode:?}, t={t})"), &tau, &want);
    }
}

/// Inside a closed-loop run: every control record's `tau` is E16 with the hand `Xi` at the
/// scenario's time to go, the overrides' gains and residual, and the plant's own `M`, `h`, `G`
/// (no mismatch, no sensor noise: the controller's model and measurement are exact). Catches
/// wiring faults the unit test cannot: the wrong time, the config's gains instead of the
/// overrides', a dropped residual.
#[test]
fn closed_loop_records_follow_e16_before_at_floor_and_after_t_a() {
    let mut sc = Scenario::paper().with_estimator(EstimatorKind::Kfri);
    sc.controller.t_a = 0.6;
    sc.controller.t_floor = 0.05;
    sc.controller.s_hold = 0.21;
    sc.sim.duration = 0.9;
    sc.initial.xi = [0.12, -0.08, 0.05, 0.03, -0.04, 0.06, 0.2, -0.15];
    sc.initial.xi_dot = [0.1, 0.2, -0.1, 0.05, 0.02, -0.03, 0.3, -0.2];
    let ov = Overrides {
        rho_1: RHO_1,
        rho_2: RHO_2,
        gamma_scale: 1.0,
        residual: Vec8::from([0.2, -0.15, 0.33, -0.021, 0.017, 0.034, -0.045, 0.026]),
        ..Overrides::nominal(&sc.controller)
    };
    let plant = Plant::new(sc.model);
    let c = sc.controller;
    let mut seen = [0usize; 3];
    let mut sim = Sim::new(&sc).unwrap();
    sim.run(&ov, |rec| {
        let s = if rec.t < c.t_a {
            (c.t_a - rec.t).max(c.t_floor)
        } else {
            c.s_hold
        };
        seen[if rec.t >= c.t_a {
            2
        } else if c.t_a - rec.t < c.t_floor {
            1
        } else {
            0
        }] += 1;
        let (xi, xi_dot) = (rec.state.xi, rec.state.xi_dot);
        let r = sc.reference.eval(rec.t);
        assert_eq!(rec.reference, r);
        let eps1 = r.xi - xi;
        let eps2 = r.xi_dot - xi_dot;
        let (_, delta, xi_term) = hand_terms(&eps1, &eps2, Some(s));
        let d = plant.dynamics(&xi, &xi_dot);
        let want = d.h + d.g + d.m * (r.xi_ddot + eps1) - rec.d_hat + d.m * xi_term + ov.residual;
        for i in 0..8 {
            let scale = want[i].abs() + (d.m * xi_term)[i].abs() + d.g[i].abs() + 1.0;
            assert!(
                (rec.tau[i] - want[i]).abs() <= 1e-11 * scale,
                "t = {}: tau[{i}] = {} but E16 by hand {}",
                rec.t,
                rec.tau[i],
                want[i]
            );
            assert!((rec.terms.delta[i] - delta[i]).abs() <= 1e-11 * (1.0 + delta[i].abs()));
        }
    })
    .unwrap();
    assert_eq!(sim.terminated(), None);
    assert!(
        seen.iter().all(|&n| n > 10),
        "records before / at the floor / after t_a: {seen:?}"
    );
}
