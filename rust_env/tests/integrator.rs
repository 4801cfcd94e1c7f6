//! The order of the plant's integrator (docs/model.md §3: classical RK4, control held over the step,
//! disturbance evaluated at the stage times), measured by step doubling on the nonlinear plant
//! driven by a time-varying force.
//!
//! For a method of order p the global error at a fixed end time is `C h^p + O(h^(p+1))`, so
//! with three runs at h, h/2, h/4 the ratio of successive differences
//! `|y_h - y_{h/2}| / |y_{h/2} - y_{h/4}|` tends to `2^p`: 16 for RK4, 4 for a second-order
//! scheme, and 2 if a stage samples the force at the wrong time (e.g. stage 2 at `t` instead
//! of `t + h/2` leaves an O(h) error proportional to `d_ext'`).

use uam_env::plant::{BodyParams, Plant, State};
use uam_env::Vec8;

const T_END: f64 = 0.8;

/// A force that varies on the time scale of the run on every channel (N, N m), with the
/// control held constant as in the simulation.
fn d_ext(t: f64) -> Vec8 {
    let w = [7.0, 5.5, 9.0, 6.0, 8.5, 4.5, 10.0, 7.5];
    let a = [3.0, -2.0, 4.0, 0.03, -0.025, 0.02, 0.006, -0.004];
    Vec8::from_fn(|i, _| a[i] * (w[i] * t + 0.3 * i as f64).sin())
}

fn plant() -> Plant {
    // Unequal links, so no symmetry hides an error.
    Plant::new(BodyParams {
        m_1: 0.42,
        m_2: 0.17,
        l_1: 0.27,
        l_2: 0.13,
        ..BodyParams::default()
    })
}

fn start() -> State {
    State {
        xi: Vec8::from([0.1, -0.2, 0.3, 0.15, -0.25, 0.4, 0.5, -0.6]),
        xi_dot: Vec8::from([0.3, -0.1, 0.2, 0.4, -0.3, 0.5, -0.8, 1.1]),
    }
}

fn integrate(n: usize) -> State {
    let p = plant();
    let h = T_END / n as f64;
    // Roughly hover, so the run stays near the start (the arm still swings).
    let mut tau = Vec8::zeros();
    tau[2] = p.total_mass() * p.params.g;
    let mut s = start();
    for k in 0..n {
        s = p
            .rk4_step(&s, k as f64 * h, h, &tau, d_ext)
            .expect("finite");
    }
    s
}

fn diff(a: &State, b: &State) -> f64 {
    (a.xi - b.xi).norm() + (a.xi_dot - b.xi_dot).norm()
}

#[test]
fn rk4_step_doubling_ratio_is_sixteen() {
    let runs: Vec<State> = [400, 800, 1600, 3200]
        .iter()
        .map(|&n| integrate(n))
        .collect();
    assert!(diff(&runs[0], &start()) > 0.1, "the state really moved");
    let e: Vec<f64> = runs.windows(2).map(|w| diff(&w[0], &w[1])).collect();
    let ratios: Vec<f64> = e.windows(2).map(|w| w[0] / w[1]).collect();
    eprintln!("step-doubling differences {e:?}, ratios {ratios:?}");
    for r in &ratios {
        assert!(
            (14.0..18.0).contains(r),
            "step-doubling error ratios {ratios:?} (differences {e:?}); 16 for RK4"
        );
    }
    // Far above round-off, so the ratio measures truncation.
    assert!(e[2] > 1e-10, "{e:?}");
}

#[test]
fn rk4_step_with_supplied_first_stage_is_the_same_step() {
    let p = plant();
    let s = start();
    let (t, h) = (0.37, 1e-2);
    let mut tau = Vec8::zeros();
    tau[2] = p.total_mass() * p.params.g;
    let k1 = p.acceleration(&s.xi, &s.xi_dot, &(tau + d_ext(t))).unwrap();
    let a = p.rk4_step(&s, t, h, &tau, d_ext).unwrap();
    let b = p.rk4_step_from(&s, t, h, &tau, d_ext, Some(k1)).unwrap();
    assert_eq!(a, b);
}
