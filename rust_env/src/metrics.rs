//! What a run reports (docs/model.md §7), accumulated online so a run stores no trace.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

use crate::error::Termination;
use crate::types::{Vec8, STATE_NAMES};

/// Tolerance on `max_i |eps1_i|` that defines the convergence time (m and rad mixed, as
/// `sigma_1` is), unless the scenario sets another.
pub const DEFAULT_CONVERGENCE_TOL: f64 = 1e-2;

/// Running sums over one episode.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MetricsAccumulator {
    t_a: f64,
    tol: f64,
    n_ss: u64,
    sum_ss: Vec8,
    sumsq_ss: Vec8,
    peak_ss: Vec8,
    n_all: u64,
    sumsq_est: Vec8,
    sumsq_tau: Vec8,
    peak_tau: Vec8,
    /// Last sample time at which `max |eps1| >= tol` (None: never).
    last_violation: Option<f64>,
    first_sample: Option<f64>,
    max_eps1_at_ta: Option<f64>,
    last_t: f64,
    dt: f64,
    /// Control updates with actuation samples, and how many of them saturated.
    n_act: u64,
    n_saturated: u64,
    /// Rotor samples (updates x rotors), sum of squares, peak and sum of `sum_i f_i^1.5`.
    n_rotor: u64,
    sumsq_thrust: f64,
    peak_thrust: f64,
    sum_power_proxy: f64,
}

/// One sample fed to the accumulator: the true errors and what the controller applied.
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a> {
    /// Sample time, s.
    pub t: f64,
    /// True tracking error `xi_d - xi` (the plant's state, not the measurement).
    pub eps1: &'a Vec8,
    /// True lumped disturbance.
    pub d: &'a Vec8,
    /// Its estimate.
    pub d_hat: &'a Vec8,
    /// Applied generalised force.
    pub tau: &'a Vec8,
}

/// The §7 figures of one run. Position channels of `steady_state_*` are in **cm** (the
/// paper's Table I units), every other channel in rad; everything else is SI.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// RMSE of the tracking error over `[t_a, T]`, per state (cm for x, y, z).
    pub steady_state_rmse: BTreeMap<String, f64>,
    /// Standard deviation of the tracking error over `[t_a, T]` (cm for x, y, z).
    pub steady_state_std: BTreeMap<String, f64>,
    /// Peak `|eps1_i|` over `[t_a, T]` (cm for x, y, z).
    pub steady_state_peak: BTreeMap<String, f64>,
    /// First time after which `max_i |eps1_i|` stays below `convergence_tol`, s; `None` if
    /// it never settles.
    pub convergence_time_s: Option<f64>,
    /// The tolerance used for `convergence_time_s`.
    pub convergence_tol: f64,
    /// `max_i |eps1_i|` at the first sample at or after `t_a`.
    pub max_abs_eps1_at_ta: Option<f64>,
    /// RMSE of `d - d_hat` over the whole run, per channel (N or N m).
    pub estimation_rmse: BTreeMap<String, f64>,
    /// RMS of the applied generalised force, per channel (N or N m).
    pub effort_rms: BTreeMap<String, f64>,
    /// Peak `|tau_i|`, per channel.
    pub effort_peak: BTreeMap<String, f64>,
    /// Rules added by K-FRI.
    pub rules_added: usize,
    /// Rules in the base at the end.
    pub rule_count: usize,
    /// Simulated time reached, s.
    pub t_end: f64,
    /// `None` if the run reached its end time, else why it stopped.
    pub terminated: Option<Termination>,
    /// Fraction of control updates whose command saturated the actuators (rotor allocation
    /// or servo torque limit); `None` with the ideal actuation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actuator_saturation_fraction: Option<f64>,
    /// RMS over control updates and rotors of the applied rotor thrust, N.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotor_thrust_rms: Option<f64>,
    /// Peak applied rotor thrust, N.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotor_thrust_peak: Option<f64>,
    /// Mean over control updates of the rotor-power proxy `sum_i f_i^1.5` (momentum theory:
    /// induced power in hover is proportional to `f^1.5`), N^1.5.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotor_power_proxy: Option<f64>,
}

fn by_channel(v: &Vec8, position_scale: f64) -> BTreeMap<String, f64> {
    STATE_NAMES
        .iter()
        .enumerate()
        .map(|(k, n)| {
            (
                n.to_string(),
                if k < 3 { v[k] * position_scale } else { v[k] },
            )
        })
        .collect()
}

impl MetricsAccumulator {
    /// A fresh accumulator; `dt` is the sampling period (s).
    pub fn new(t_a: f64, tol: f64, dt: f64) -> Self {
        MetricsAccumulator {
            t_a,
            tol,
            dt,
            ..Default::default()
        }
    }

    /// Adds one sample.
    pub fn push(&mut self, s: &Sample) {
        let max_e = s.eps1.amax();
        if self.first_sample.is_none() {
            self.first_sample = Some(s.t);
        }
        let settled = max_e < self.tol; // false for NaN too
        if !settled {
            self.last_violation = Some(s.t);
        }
        // Half a sample of slack so that t_a on the grid counts as steady state.
        if s.t >= self.t_a - 0.5 * self.dt {
            if self.max_eps1_at_ta.is_none() {
                self.max_eps1_at_ta = Some(max_e);
            }
            self.n_ss += 1;
            self.sum_ss += s.eps1;
            self.sumsq_ss += s.eps1.component_mul(s.eps1);
            self.peak_ss = self.peak_ss.zip_map(s.eps1, |p, e| p.max(e.abs()));
        }
        let e = s.d - s.d_hat;
        self.n_all += 1;
        self.sumsq_est += e.component_mul(&e);
        self.sumsq_tau += s.tau.component_mul(s.tau);
        self.peak_tau = self.peak_tau.zip_map(s.tau, |p, u| p.max(u.abs()));
        self.last_t = s.t;
    }

    /// Adds the actuation sample of one control update: whether it saturated, and the
    /// rotor thrusts applied over the following physics step (N).
    pub fn push_actuation(&mut self, saturated: bool, thrusts: &[f64]) {
        self.n_act += 1;
        self.n_saturated += u64::from(saturated);
        let mut power = 0.0;
        for &f in thrusts {
            self.n_rotor += 1;
            self.sumsq_thrust += f * f;
            self.peak_thrust = self.peak_thrust.max(f);
            power += f * f.sqrt();
        }
        self.sum_power_proxy += power;
    }

    /// The figures so far.
    pub fn finish(
        &self,
        t_end: f64,
        rules_added: usize,
        rule_count: usize,
        terminated: Option<Termination>,
    ) -> Metrics {
        let n_ss = self.n_ss.max(1) as f64;
        let n_all = self.n_all.max(1) as f64;
        let mean = self.sum_ss / n_ss;
        let rmse = (self.sumsq_ss / n_ss).map(f64::sqrt);
        let std = Vec8::from_fn(|k, _| {
            (self.sumsq_ss[k] / n_ss - mean[k] * mean[k])
                .max(0.0)
                .sqrt()
        });
        let nan8 = Vec8::repeat(f64::NAN);
        let (rmse, std, peak) = if self.n_ss == 0 {
            (nan8, nan8, nan8)
        } else {
            (rmse, std, self.peak_ss)
        };
        let convergence = match (terminated, self.last_violation) {
            (Some(_), _) => None,
            (None, None) => self.first_sample,
            // Settled only if the last violation is not the end of the run.
            (None, Some(tv)) if tv < self.last_t => Some(tv + self.dt),
            (None, Some(_)) => None,
        };
        Metrics {
            steady_state_rmse: by_channel(&rmse, 100.0),
            steady_state_std: by_channel(&std, 100.0),
            steady_state_peak: by_channel(&peak, 100.0),
            convergence_time_s: convergence,
            convergence_tol: self.tol,
            max_abs_eps1_at_ta: self.max_eps1_at_ta,
            estimation_rmse: by_channel(&(self.sumsq_est / n_all).map(f64::sqrt), 1.0),
            effort_rms: by_channel(&(self.sumsq_tau / n_all).map(f64::sqrt), 1.0),
            effort_peak: by_channel(&self.peak_tau, 1.0),
            rules_added,
            rule_count,
            t_end,
            terminated,
            actuator_saturation_fraction: (self.n_act > 0)
                .then(|| self.n_saturated as f64 / self.n_act as f64),
            rotor_thrust_rms: (self.n_rotor > 0)
                .then(|| (self.sumsq_thrust / self.n_rotor as f64).sqrt()),
            rotor_thrust_peak: (self.n_rotor > 0).then_some(self.peak_thrust),
            rotor_power_proxy: (self.n_act > 0).then(|| self.sum_power_proxy / self.n_act as f64),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rmse_std_and_convergence_of_a_synthetic_trace() {
        // eps1_x = 0.1 for t < 1, then alternating +-0.002 (mean 0, rmse 0.002 = 0.2 cm).
        let mut acc = MetricsAccumulator::new(1.0, 0.01, 0.5);
        let zero = Vec8::zeros();
        let mut tau = Vec8::zeros();
        tau[0] = 2.0;
        for (k, t) in [0.0, 0.5, 1.0, 1.5, 2.0, 2.5].iter().enumerate() {
            let mut e = Vec8::zeros();
            e[0] = if *t < 1.0 {
                0.1
            } else if k % 2 == 0 {
                0.002
            } else {
                -0.002
            };
            acc.push(&Sample {
                t: *t,
                eps1: &e,
                d: &tau,
                d_hat: &zero,
                tau: &tau,
            });
        }
        let m = acc.finish(2.5, 0, 25, None);
        assert!((m.steady_state_rmse["x"] - 0.2).abs() < 1e-12);
        assert!((m.steady_state_std["x"] - 0.2).abs() < 1e-12);
        assert_eq!(m.steady_state_rmse["y"], 0.0);
        assert_eq!(m.convergence_time_s, Some(1.0));
        assert_eq!(m.max_abs_eps1_at_ta, Some(0.002));
        assert!((m.estimation_rmse["x"] - 2.0).abs() < 1e-12);
        assert!((m.effort_peak["x"] - 2.0).abs() < 1e-12);
        // Without actuation samples the actuation figures are absent.
        assert_eq!(m.rotor_thrust_rms, None);
        assert_eq!(m.actuator_saturation_fraction, None);
        // Two updates of two rotors: thrusts [1, 4] (saturated) and [9, 0].
        acc.push_actuation(true, &[1.0, 4.0]);
        acc.push_actuation(false, &[9.0, 0.0]);
        let m = acc.finish(2.5, 0, 25, None);
        assert_eq!(m.actuator_saturation_fraction, Some(0.5));
        // sqrt((1 + 16 + 81 + 0) / 4) = 4.9497..., peak 9, mean of (1 + 8) and (27 + 0).
        assert!((m.rotor_thrust_rms.unwrap() - (98.0f64 / 4.0).sqrt()).abs() < 1e-12);
        assert_eq!(m.rotor_thrust_peak, Some(9.0));
        assert!((m.rotor_power_proxy.unwrap() - 18.0).abs() < 1e-12);
        // A terminated run has no convergence time.
        assert_eq!(
            acc.finish(2.5, 0, 25, Some(Termination::NonFinite))
                .convergence_time_s,
            None
        );
    }
}
