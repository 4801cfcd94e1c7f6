//! Computed-torque PD (law `pd`, docs/model.md §5.x): exact feedback linearisation on the
//! nominal model with a per-channel PD on the linearised error,
//!
//! `tau = h + G + M (xi_d_ddot + Kp eps1 + Kd eps2 + Ki z) - d_hat (+ residual)`,
//!
//! `eps1 = xi_d - xi`, `eps2 = xi_d_dot - xi_dot` (measured). With the exact model and
//! `d_hat = d` the error obeys `eps1'' + Kd eps1' + Kp eps1 = 0` per channel (plus the
//! integral term when on). The gains are given per channel as a natural frequency `omega`
//! and a damping ratio `zeta`: `Kp = omega^2`, `Kd = 2 zeta omega`.
//!
//! Integral term (off by default, `ki = 0`): `z' = eps1`, the state clamped to
//! `[-integral_limit, integral_limit]` per channel after every update (anti-windup by
//! clamping: the integrator cannot store more than the limit however long the error or the
//! actuators' saturation lasts).
//!
//! Estimator input: the filtered error `s = eps2 + Lambda eps1`, `Lambda = Kp / Kd` per
//! channel (Slotine and Li's sliding variable), as `delta`. It is the combination the PD
//! drives to zero (`s = 0` is the first-order error dynamics `eps1' = -Lambda eps1`), so an
//! estimator adapting on `M^-1 s` moves `d_hat` in the direction that reduces the force
//! error, as E18 does with the paper's `delta`.

use serde::{Deserialize, Serialize};

use super::{gains_from_frequency, ControlLaw, LatencyPredictor, LawInput, LawOutput, LawTerms};
use crate::error::{check, ConfigError};
use crate::types::Vec8;

/// Default natural frequencies, rad/s: 4 on position, 20 on the attitude, 12 on the joints.
/// Measured (docs/model.md §5.1, estimator `none`, seeds 0-7, 40 s): with the latency
/// predictor 4 / 20 / 12 flies 8 of 8 `realistic` and `actuated` episodes; 6 or 5 on
/// position loses `realistic` seed 3 at 15-17 s, 25 on the attitude every seed within 3 s,
/// 10 on the joints seed 0.
pub const DEFAULT_PD_OMEGA: [f64; 8] = [4.0, 4.0, 4.0, 20.0, 20.0, 20.0, 12.0, 12.0];

/// Default integrator limit, m s (position) / rad s (angles): a 10-cm (0.1-rad) error held
/// for 1 s, when the integral term is switched on.
pub const DEFAULT_INTEGRAL_LIMIT: f64 = 0.1;

/// `controller.pd`: per-channel gains of the computed-torque PD (order `x, y, z, phi,
/// theta, psi, q1, q2`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PdGains {
    /// Natural frequency per channel, rad/s, `> 0`. Default [`DEFAULT_PD_OMEGA`].
    pub omega: [f64; 8],
    /// Damping ratio per channel, dimensionless, `> 0`. Default 1 (critically damped).
    pub zeta: [f64; 8],
    /// Integral gain per channel, 1/s^3, `>= 0`. Default 0 (no integral term).
    pub ki: [f64; 8],
    /// Clamp of the integrator state per channel, m s / rad s, `>= 0`. Default
    /// [`DEFAULT_INTEGRAL_LIMIT`].
    pub integral_limit: [f64; 8],
    /// Predict the measured state forward over the sensor latency (`sensing.latency_s`)
    /// with the commanded accelerations ([`LatencyPredictor`]). Default true; no effect
    /// without latency.
    #[serde(deserialize_with = "crate::error::strict_bool")]
    pub predict_latency: bool,
}

impl Default for PdGains {
    fn default() -> Self {
        PdGains {
            omega: DEFAULT_PD_OMEGA,
            zeta: [1.0; 8],
            ki: [0.0; 8],
            integral_limit: [DEFAULT_INTEGRAL_LIMIT; 8],
            predict_latency: true,
        }
    }
}

impl PdGains {
    /// Checks ranges; `prefix` is the dotted path (`controller.pd`).
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        for k in 0..8 {
            check::positive(&format!("{prefix}.omega[{k}]"), self.omega[k])?;
            check::positive(&format!("{prefix}.zeta[{k}]"), self.zeta[k])?;
            check::non_negative(&format!("{prefix}.ki[{k}]"), self.ki[k])?;
            check::non_negative(
                &format!("{prefix}.integral_limit[{k}]"),
                self.integral_limit[k],
            )?;
        }
        Ok(())
    }

    pub(crate) fn is_default(&self) -> bool {
        *self == PdGains::default()
    }

    /// `(Kp, Kd)` per channel: `omega^2` (1/s^2) and `2 zeta omega` (1/s).
    pub fn kp_kd(&self) -> ([f64; 8], [f64; 8]) {
        gains_from_frequency(&self.omega, &self.zeta)
    }
}

/// The computed-torque PD of one episode: its gains and the integrator state.
#[derive(Debug, Clone, PartialEq)]
pub struct ComputedTorque {
    kp: Vec8,
    kd: Vec8,
    ki: Vec8,
    limit: Vec8,
    /// `z = int eps1 dt`, clamped, m s / rad s.
    integral: Vec8,
    predictor: LatencyPredictor,
}

impl ComputedTorque {
    /// The law of `gains` (already validated), integrator at zero.
    pub fn new(gains: &PdGains) -> Self {
        let (kp, kd) = gains.kp_kd();
        ComputedTorque {
            kp: Vec8::from(kp),
            kd: Vec8::from(kd),
            ki: Vec8::from(gains.ki),
            limit: Vec8::from(gains.integral_limit),
            integral: Vec8::zeros(),
            predictor: LatencyPredictor::new(0, 0.0),
        }
    }

    /// The same law predicting over the sensor latency with `p`.
    pub fn with_predictor(mut self, p: LatencyPredictor) -> Self {
        self.predictor = p;
        self
    }

    /// The integrator state, m s / rad s.
    pub fn integral(&self) -> &Vec8 {
        &self.integral
    }
}

impl ControlLaw for ComputedTorque {
    fn command(&mut self, i: &LawInput) -> LawOutput {
        let r = i.reference;
        let (xi, xi_dot) = self.predictor.predict(i.xi, i.xi_dot);
        let eps1 = r.xi - xi;
        let eps2 = r.xi_dot - xi_dot;
        let (ks, kd_s) = (i.overrides.stiffness_scale, i.overrides.damping_scale);
        let mut accel = Vec8::zeros();
        let mut delta = Vec8::zeros();
        for k in 0..8 {
            let kp = self.kp[k] * ks;
            let kd = self.kd[k] * kd_s;
            let mut a = r.xi_ddot[k] + kp * eps1[k] + kd * eps2[k];
            let ki = self.ki[k] * ks;
            if ki > 0.0 {
                let z = (self.integral[k] + eps1[k] * i.dt).clamp(-self.limit[k], self.limit[k]);
                // A non-finite error must not stay in the integrator past the termination.
                self.integral[k] = if z.is_finite() { z } else { 0.0 };
                a += ki * z;
            }
            accel[k] = a;
            delta[k] = eps2[k] + kp / kd * eps1[k];
        }
        self.predictor.push(&accel);
        LawOutput {
            terms: LawTerms {
                eps1,
                eps2,
                delta,
                xi_term: Vec8::zeros(),
                accel,
            },
            geometric: None,
            mpc: None,
        }
    }

    fn reset(&mut self) {
        self.integral = Vec8::zeros();
        self.predictor.reset();
    }
}
