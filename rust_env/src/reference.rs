//! The desired trajectory `xi_d(t)` and its exact first and second time derivatives
//! (docs/model.md §4).
//!
//! The paper's reference is
//! `p_d = [sin(pi t / 9.5), sin(pi t / 9.5), t]`, `phi_d = theta_d = psi_d = 0`,
//! `q_d = [1 + 0.5 sin(pi t / 5), -0.5 + 0.5 sin(pi t / 5)]`.
//! [`ReferenceConfig`] generalises it to
//!
//! - `x_d = xy_amp[0] sin(xy_omega[0] t + xy_phase[0])`, `y_d` likewise with index 1,
//! - `z_d = z_rate t`,
//! - `phi_d = theta_d = 0`, `psi_d = yaw_amp sin(yaw_omega t)`,
//! - `q_dj = joint_offset[j] + joint_amp[j] sin(joint_omega[j] t)`,
//!
//! and its `Default` is the paper.

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use crate::error::{check, ConfigError};
use crate::types::Vec8;

/// Parameters of the desired trajectory. The `Default` is the paper's scenario (docs/model.md §4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReferenceConfig {
    /// Amplitudes of the `x` and `y` sines, m. Paper: `[1, 1]`.
    pub xy_amp: [f64; 2],
    /// Angular frequencies of the `x` and `y` sines, rad/s. Paper: `[pi / 9.5; 2]`.
    pub xy_omega: [f64; 2],
    /// Phases of the `x` and `y` sines, rad. Paper: `[0, 0]`.
    pub xy_phase: [f64; 2],
    /// Climb rate, m/s (`z_d = z_rate t`, z up). Paper: `1`.
    pub z_rate: f64,
    /// Yaw amplitude, rad (`psi_d = yaw_amp sin(yaw_omega t)`). Paper: `0`.
    pub yaw_amp: f64,
    /// Yaw angular frequency, rad/s. Paper: `0`.
    pub yaw_omega: f64,
    /// Joint offsets `[q1, q2]`, rad. Paper: `[1, -0.5]`.
    pub joint_offset: [f64; 2],
    /// Joint sine amplitudes, rad. Paper: `[0.5, 0.5]`.
    pub joint_amp: [f64; 2],
    /// Joint sine angular frequencies, rad/s. Paper: `[pi / 5; 2]`.
    pub joint_omega: [f64; 2],
}

impl Default for ReferenceConfig {
    fn default() -> Self {
        ReferenceConfig {
            xy_amp: [1.0, 1.0],
            xy_omega: [PI / 9.5; 2],
            xy_phase: [0.0, 0.0],
            z_rate: 1.0,
            yaw_amp: 0.0,
            yaw_omega: 0.0,
            joint_offset: [1.0, -0.5],
            joint_amp: [0.5, 0.5],
            joint_omega: [PI / 5.0; 2],
        }
    }
}

/// The desired generalised coordinates and their first two time derivatives at one instant.
/// Channels are ordered `[x, y, z, phi, theta, psi, q1, q2]` (m and rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefSample {
    /// Desired coordinates `xi_d`, m and rad.
    pub xi: Vec8,
    /// Desired velocities `xi_d_dot`, m/s and rad/s.
    pub xi_dot: Vec8,
    /// Desired accelerations `xi_d_ddot`, m/s^2 and rad/s^2.
    pub xi_ddot: Vec8,
}

/// One sine channel `c + a sin(w t + p)`: value, first and second derivative.
#[inline]
fn sine(offset: f64, amp: f64, omega: f64, phase: f64, t: f64) -> (f64, f64, f64) {
    let (s, c) = (omega * t + phase).sin_cos();
    (offset + amp * s, amp * omega * c, -amp * omega * omega * s)
}

impl ReferenceConfig {
    /// Checks every field: all must be finite. `prefix` is the dotted path of this struct in
    /// the scenario (e.g. `reference`).
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        let pairs: [(&str, &[f64; 2]); 6] = [
            ("xy_amp", &self.xy_amp),
            ("xy_omega", &self.xy_omega),
            ("xy_phase", &self.xy_phase),
            ("joint_offset", &self.joint_offset),
            ("joint_amp", &self.joint_amp),
            ("joint_omega", &self.joint_omega),
        ];
        for (name, pair) in pairs {
            for (k, v) in pair.iter().enumerate() {
                check::finite(&format!("{prefix}.{name}[{k}]"), *v)?;
            }
        }
        check::finite(&format!("{prefix}.z_rate"), self.z_rate)?;
        check::finite(&format!("{prefix}.yaw_amp"), self.yaw_amp)?;
        check::finite(&format!("{prefix}.yaw_omega"), self.yaw_omega)
    }

    /// The desired trajectory at time `t` (s), with exact derivatives. Costs five `sin_cos`
    /// (four when `yaw_amp = 0`); allocation-free, meant to be called once per control step.
    pub fn eval(&self, t: f64) -> RefSample {
        let mut xi = Vec8::zeros();
        let mut xi_dot = Vec8::zeros();
        let mut xi_ddot = Vec8::zeros();
        for k in 0..2 {
            let (p, v, a) = sine(0.0, self.xy_amp[k], self.xy_omega[k], self.xy_phase[k], t);
            xi[k] = p;
            xi_dot[k] = v;
            xi_ddot[k] = a;
            let (p, v, a) = sine(
                self.joint_offset[k],
                self.joint_amp[k],
                self.joint_omega[k],
                0.0,
                t,
            );
            xi[6 + k] = p;
            xi_dot[6 + k] = v;
            xi_ddot[6 + k] = a;
        }
        xi[2] = self.z_rate * t;
        xi_dot[2] = self.z_rate;
        if self.yaw_amp != 0.0 {
            let (p, v, a) = sine(0.0, self.yaw_amp, self.yaw_omega, 0.0, t);
            xi[5] = p;
            xi_dot[5] = v;
            xi_ddot[5] = a;
        }
        RefSample {
            xi,
            xi_dot,
            xi_ddot,
        }
    }
}
