//! The residual authority a change of law needs: along one episode flown by the scenario's
//! own law, the generalised force that law commands minus what another law (the one the
//! residual sits on, by default the paper's) would command at the same measured state,
//! reference and estimate. A residual of that size turns the other law into the flying one
//! (`docs/environments.md`, "Residual authority").

use crate::actuation::Actuator;
use crate::controller::{computed_torque, ControlLaw, Law, LawInput, Overrides};
use crate::error::Termination;
use crate::plant::{Plant, Pose};
use crate::scenario::ValidScenario;
use crate::sim::Sim;
use crate::types::{Vec8, NDOF};

/// The gap `tau_flying - tau_base` over one episode's control updates, per channel (N on
/// x, y, z; N m on the others).
#[derive(Debug, Clone, PartialEq)]
pub struct LawGap {
    /// Root mean square.
    pub rms: [f64; NDOF],
    /// 95th percentile of the absolute gap.
    pub p95: [f64; NDOF],
    /// Largest absolute gap.
    pub max: [f64; NDOF],
    /// Control updates measured.
    pub updates: usize,
    /// Why the flying law's episode ended early, if it did.
    pub terminated: Option<Termination>,
}

/// The gap between the scenario's law and `base` (with the scenario's gains of that law)
/// along one episode of seed `seed` flown by the scenario's law, over the control updates at
/// `t >= from_t` (s). Both forces are the laws'
/// `h + G + M a - d_hat` before any shaping (thrust vectoring, allocation): the quantity a
/// residual adds to. On the quadrotor the base law tracks the attitude the flying law's
/// thrust vectoring commanded, as it would under the same vectoring.
pub fn law_gap(scenario: &ValidScenario, seed: u64, base: Law, from_t: f64) -> LawGap {
    let mut sim = Sim::from_valid(scenario, seed);
    let flying = scenario.controller.law;
    let mut cfg = scenario.controller;
    cfg.law = base;
    let h = scenario.sim.control_period();
    let actuator = Actuator::new(&scenario.actuation, scenario.sim.dt);
    let mut law = crate::sim::law_for(scenario, &cfg, actuator.as_ref());
    let ov = Overrides::nominal(&cfg);
    let nominal = Plant::new(scenario.model);
    let mut gaps: Vec<Vec8> = Vec::new();
    let mut d_hat_prev = Vec8::zeros();
    let fly = Overrides::nominal(&scenario.controller);
    let n = sim.n_steps();
    // Nominal overrides are valid by construction.
    let _ = sim.step_with(n, &fly, |rec| {
        let m = &rec.measured;
        let dynamics = nominal.dynamics_at(&Pose::new(&m.xi, &m.xi_dot));
        let mut reference = rec.reference;
        if flying != Law::Geometric {
            if let Some(c) = &rec.attitude_command {
                for (k, j) in [(3, 0), (4, 1)] {
                    reference.xi[k] = c.attitude[j];
                    reference.xi_dot[k] = c.rate[j];
                    reference.xi_ddot[k] = c.acceleration[j];
                }
            }
        }
        let out = law.command(&LawInput {
            t: rec.t,
            reference: &reference,
            xi: &m.xi,
            xi_dot: &m.xi_dot,
            dynamics: &dynamics,
            overrides: &ov,
            d_hat_prev: &d_hat_prev,
            dt: h,
        });
        let zero = Vec8::zeros();
        let tau_fly = computed_torque(&dynamics, &rec.terms.accel, &rec.d_hat, &zero);
        let tau_base = computed_torque(&dynamics, &out.terms.accel, &rec.d_hat, &zero);
        if rec.t >= from_t {
            gaps.push(tau_fly - tau_base);
        }
        d_hat_prev = rec.d_hat;
    });
    let mut rms = [0.0; NDOF];
    let mut p95 = [0.0; NDOF];
    let mut max = [0.0; NDOF];
    let count = gaps
        .iter()
        .filter(|g| g.iter().all(|v| v.is_finite()))
        .count();
    for k in 0..NDOF {
        let mut abs: Vec<f64> = gaps
            .iter()
            .filter(|g| g.iter().all(|v| v.is_finite()))
            .map(|g| g[k].abs())
            .collect();
        if abs.is_empty() {
            continue;
        }
        abs.sort_by(f64::total_cmp);
        rms[k] = (abs.iter().map(|x| x * x).sum::<f64>() / abs.len() as f64).sqrt();
        p95[k] = abs[((abs.len() - 1) as f64 * 0.95).round() as usize];
        max[k] = abs[abs.len() - 1];
    }
    LawGap {
        rms,
        p95,
        max,
        updates: count,
        terminated: sim.terminated(),
    }
}
