//! Geometric cascade (law `geometric`, docs/model.md §5.x): Lee, Leok and McClamroch,
//! "Geometric tracking control of a quadrotor UAV on SE(3)", CDC 2010, with the arm.
//!
//! Per control update, from the measured state:
//!
//! 1. **Position and joints, PD + feed-forward:** `a_p = p_d'' + kx e_p + kv e_v`,
//!    `a_q = q_d'' + kq e_q + kqd e_q'` (errors `xi_d - xi`).
//! 2. **Desired force** `f_d = (h + G + M a)_p - d_hat_p + r_p` (`r` the residual) with the base's angular
//!    acceleration left out of `a` (`a = [a_p, 0, a_q]`): the force on the base that gives
//!    it `a_p` while the arm accelerates as asked, the arm's reaction fed forward through
//!    the coupled `M_pq`. The attitude acceleration is left out for the reason of
//!    [`crate::actuation::vectoring`] step 1 (it would close a loop through the attitude
//!    command). `d_hat` is the previous update's estimate (this update's depends on errors
//!    that depend on `f_d`).
//! 3. **Thrust** `T = f_d . z_b` at the measured attitude, clipped to `[0, thrust_max]`.
//! 4. **Desired attitude** `R_d`: `b3_d = f_d / |f_d|` (tilt limited as the thrust
//!    vectoring does, [`crate::actuation::vectoring::decompose`]) with the reference yaw
//!    imposed as the ZYX yaw, `R_d = R(phi_c, theta_c, psi_d)` (Lee's paper projects a
//!    desired heading `b1_c` instead; the ZYX choice keeps `R_d`'s Euler angles those the
//!    plant's coordinates report, so `eps1` on roll and pitch is against the command).
//! 5. **Attitude error on SO(3), tilt first:** `e_R = 0.5 vee(R_d' R - R' R_d)`,
//!    `e_Omega = Omega - R' R_d Omega_d`, `Omega = W eta'` the body rate and
//!    `Omega_d = W(phi_c, theta_c) [0, 0, psi_d']` (the command's roll and pitch rates are
//!    not differentiated: they contain `d_hat`, whose derivative is not available). The
//!    roll and pitch components of `e_R` are taken against `R_t = R(phi_t, theta_t, psi)`,
//!    the rotation with the measured heading `psi` whose body z is `b3_d` (the tilt
//!    error), its yaw component against `R_d` (Brescianini and D'Andrea, "Tilt-prioritized
//!    quadrocopter attitude control", IEEE TCST 28(2), 2020): when the heading is off, the
//!    full error's roll and pitch rows would steer `b3` to where it points in `R_d`'s
//!    heading, not to `f_d`. For small heading errors the two agree to second order.
//! 6. **Body angular acceleration** `alpha = -kR e_R - kOmega e_Omega - Omega x (R' R_d
//!    Omega_d) + R' R_d W_d [0, 0, psi_d'']` (Lee's torque divided by the inertia, whose
//!    products and the arm's coupling the model rows then supply), turned into Euler
//!    accelerations `eta'' = W^-1 (alpha - W' eta')`.
//! 7. **Yaw within its authority:** on rotor actuation, `alpha_z` is limited so that the
//!    inertial yaw torque `(J alpha)_z` (`J = W^-T S W^-1`, `S` the base's attitude block of
//!    `M` with the translation eliminated, `M_rr - M_rp M_pp^-1 M_pr`) stays within the yaw
//!    torque the allocation grants at this thrust ([`Allocator::yaw_authority`]). The
//!    quadrotor's allocation serves yaw last; a yaw acceleration it cannot deliver would
//!    still enter the roll and pitch rows through the products of inertia (and the arm's
//!    coupling) and cancel the tilt torque it asked for. On the quadrotor (yaw authority
//!    `c T`, 0.35 N m in hover) against the suite's yaw disturbances (up to ~0.5 N m) this is
//!    what keeps the tilt (docs/model.md §5.1).
//!
//! The commanded generalised acceleration is `a = [a_p, eta'', a_q]`; the simulation forms
//! `tau = h + G + M a - d_hat` and sends `T z_b` on the position rows with the attitude and
//! joint rows corrected for that force (`vectoring::vectored_command`): body torques and
//! joint torques that are exact feedback linearisation given the thrust produced. On the
//! fully actuated vehicles the same command has zero lateral body force.
//!
//! Gains as natural frequency and damping per group: `k = omega^2`, `k_d = 2 zeta omega`
//! (the attitude gains in rad/s^2 per rad of `e_R`: Lee's `kR / J`).
//!
//! Estimator input: `s = eps2 + Lambda eps1` per channel as for the PD, with the attitude
//! rows of `eps1`, `eps2` against `(phi_c, theta_c, psi_d)` and `(0, 0, psi_d')`.

use serde::{Deserialize, Serialize};

use super::{ControlLaw, LatencyPredictor, LawInput, LawOutput, LawTerms};
use crate::actuation::rotors::euler_rate_matrix_inv;
use crate::actuation::vectoring::{collective_thrust, decompose};
use crate::actuation::Allocator;
use crate::error::{check, ConfigError};
use crate::plant::{euler_rate_matrix, rotation};
use crate::types::{Mat3, Vec3, Vec8};

/// `controller.geometric`: gains per group.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GeometricGains {
    /// Position natural frequency, rad/s, `> 0`. Default 4 (as the PD's).
    pub position_omega: f64,
    /// Position damping ratio, `> 0`. Default 1.
    pub position_zeta: f64,
    /// Attitude (SO(3)) natural frequency, rad/s, `> 0`. Default 12: on the quadrotor with
    /// 30-ms motors 20 loses every episode within 0.2-4 s even without disturbance, 12
    /// flies that case (docs/model.md §5.1).
    pub attitude_omega: f64,
    /// Attitude damping ratio, `> 0`. Default 1.
    pub attitude_zeta: f64,
    /// Joint natural frequency, rad/s, `> 0`. Default 12.
    pub joint_omega: f64,
    /// Joint damping ratio, `> 0`. Default 1.
    pub joint_zeta: f64,
    /// Predict the measured state forward over the sensor latency, as the PD's
    /// ([`LatencyPredictor`]). Default true; no effect without latency.
    #[serde(deserialize_with = "crate::error::strict_bool")]
    pub predict_latency: bool,
}

impl Default for GeometricGains {
    fn default() -> Self {
        GeometricGains {
            position_omega: 4.0,
            position_zeta: 1.0,
            attitude_omega: 12.0,
            attitude_zeta: 1.0,
            joint_omega: 12.0,
            joint_zeta: 1.0,
            predict_latency: true,
        }
    }
}

impl GeometricGains {
    /// Checks ranges; `prefix` is the dotted path (`controller.geometric`).
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        for (name, v) in [
            ("position_omega", self.position_omega),
            ("position_zeta", self.position_zeta),
            ("attitude_omega", self.attitude_omega),
            ("attitude_zeta", self.attitude_zeta),
            ("joint_omega", self.joint_omega),
            ("joint_zeta", self.joint_zeta),
        ] {
            check::positive(&format!("{prefix}.{name}"), v)?;
        }
        Ok(())
    }

    pub(crate) fn is_default(&self) -> bool {
        *self == GeometricGains::default()
    }
}

/// The geometric law's command at one update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeometricCommand {
    /// `[phi_c, theta_c, psi_d]`, the ZYX angles of `R_d`, rad.
    pub attitude: Vec3,
    /// `f_d`, the desired inertial force on the base, N.
    pub force: Vec3,
    /// The collective thrust `T` along body z (after clipping), N.
    pub thrust: f64,
    /// `e_R`, rad (small angles: the rotation error about the body axes).
    pub e_r: Vec3,
    /// `e_Omega`, rad/s.
    pub e_omega: Vec3,
    /// Whether the tilt was limited or the thrust clipped.
    pub saturated: bool,
}

/// The geometric cascade of one episode (its state: the latency predictor's history).
#[derive(Debug, Clone, PartialEq)]
pub struct Geometric {
    gains: GeometricGains,
    thrust_max: f64,
    tilt_limit: f64,
    predictor: LatencyPredictor,
    /// The rotors' allocation and per-rotor thrust limit, N (step 7; `None` with the ideal
    /// actuation: no yaw limit).
    yaw_limit: Option<(Allocator, f64)>,
}

/// `vee` of a skew-symmetric matrix.
fn vee(s: &Mat3) -> Vec3 {
    Vec3::new(s[(2, 1)], s[(0, 2)], s[(1, 0)])
}

/// `W'(eta) eta'`, the derivative of the Euler-rate matrix times the rates.
fn w_dot_eta_dot(xi: &Vec8, xi_dot: &Vec8) -> Vec3 {
    let (sph, cph) = xi[3].sin_cos();
    let (sth, cth) = xi[4].sin_cos();
    let (dph, dth, dps) = (xi_dot[3], xi_dot[4], xi_dot[5]);
    Vec3::new(
        -cth * dth * dps,
        -sph * dph * dth + (cph * cth * dph - sph * sth * dth) * dps,
        -cph * dph * dth + (-sph * cth * dph - cph * sth * dth) * dps,
    )
}

/// Limits `alpha_z` so that the inertial body yaw torque `(J alpha)_z` lies in
/// `[-authority, authority]` (module docs, step 7), `J = W^-T S W^-1` at the attitude of `xi`.
fn limit_yaw(alpha: &mut Vec3, m: &crate::types::Mat8, xi: &Vec8, authority: f64) {
    let m_pp: Mat3 = m.fixed_view::<3, 3>(0, 0).into_owned();
    let m_pr: Mat3 = m.fixed_view::<3, 3>(0, 3).into_owned();
    let m_rr: Mat3 = m.fixed_view::<3, 3>(3, 3).into_owned();
    let Some(elim) = m_pp.lu().solve(&m_pr) else {
        return;
    };
    let s = m_rr - m_pr.transpose() * elim;
    let w_inv = euler_rate_matrix_inv(xi[3], xi[4]);
    let j = w_inv.transpose() * s * w_inv;
    let j_zz = j[(2, 2)];
    if !(j_zz > 0.0 && authority.is_finite()) {
        return;
    }
    let coupled = j[(2, 0)] * alpha.x + j[(2, 1)] * alpha.y;
    let lo = (-authority - coupled) / j_zz;
    let hi = (authority - coupled) / j_zz;
    // lo <= hi since authority >= 0.
    alpha.z = alpha.z.clamp(lo, hi);
}

impl Geometric {
    /// The law of `gains` (already validated) for a collective thrust limit `thrust_max`
    /// (N; `inf` for the ideal actuation) and a tilt limit `tilt_limit` (rad).
    pub fn new(gains: &GeometricGains, thrust_max: f64, tilt_limit: f64) -> Self {
        Geometric {
            gains: *gains,
            thrust_max,
            tilt_limit,
            predictor: LatencyPredictor::new(0, 0.0),
            yaw_limit: None,
        }
    }

    /// The same law limiting its yaw acceleration to what the allocation `alloc` of rotors
    /// of `rotor_max` N each grants (step 7).
    pub fn with_yaw_limit(mut self, alloc: Option<(Allocator, f64)>) -> Self {
        self.yaw_limit = alloc;
        self
    }

    /// The same law predicting over the sensor latency with `p`.
    pub fn with_predictor(mut self, p: LatencyPredictor) -> Self {
        self.predictor = p;
        self
    }
}

impl ControlLaw for Geometric {
    fn command(&mut self, i: &LawInput) -> LawOutput {
        let g = &self.gains;
        let (ks, kds) = (i.overrides.stiffness_scale, i.overrides.damping_scale);
        let gain = |w: f64, z: f64| (w * w * ks, 2.0 * z * w * kds);
        let (kx, kv) = gain(g.position_omega, g.position_zeta);
        let (kr, kw) = gain(g.attitude_omega, g.attitude_zeta);
        let (kq, kqd) = gain(g.joint_omega, g.joint_zeta);
        let (r, dy) = (i.reference, i.dynamics);
        let (xi_p, xi_dot_p) = self.predictor.predict(i.xi, i.xi_dot);
        let (xi, xi_dot) = (&xi_p, &xi_dot_p);

        let mut eps1 = r.xi - xi;
        let mut eps2 = r.xi_dot - xi_dot;
        let mut accel = Vec8::zeros();
        for k in 0..3 {
            accel[k] = r.xi_ddot[k] + kx * eps1[k] + kv * eps2[k];
        }
        for k in 6..8 {
            accel[k] = r.xi_ddot[k] + kq * eps1[k] + kqd * eps2[k];
        }
        // Step 2: accel's attitude rows are still zero here.
        let tau0 = dy.h + dy.g + dy.m * accel - i.d_hat_prev + i.overrides.residual;
        let f_d = Vec3::new(tau0[0], tau0[1], tau0[2]);
        let (psi_d, psi_d_dot, psi_d_ddot) = (r.xi[5], r.xi_dot[5], r.xi_ddot[5]);
        let dec = decompose(&f_d, psi_d, self.tilt_limit);
        let rot = rotation(xi[3], xi[4], xi[5]);
        let rot_d = rotation(dec.phi, dec.theta, psi_d);
        let z_b = rot.column(2).into_owned();
        let (thrust, clipped) = collective_thrust(&f_d, &z_b, self.thrust_max);

        let mut e_r = vee(&(rot_d.transpose() * rot - rot.transpose() * rot_d)) * 0.5;
        let tilt = decompose(&f_d, xi[5], self.tilt_limit);
        let rot_t = rotation(tilt.phi, tilt.theta, xi[5]);
        let e_tilt = vee(&(rot_t.transpose() * rot - rot.transpose() * rot_t)) * 0.5;
        e_r.x = e_tilt.x;
        e_r.y = e_tilt.y;
        let w = euler_rate_matrix(xi[3], xi[4]);
        let omega = w * Vec3::new(xi_dot[3], xi_dot[4], xi_dot[5]);
        let w_d = euler_rate_matrix(dec.phi, dec.theta);
        let rel = rot.transpose() * rot_d;
        let omega_d = rel * (w_d * Vec3::new(0.0, 0.0, psi_d_dot));
        let omega_d_dot = rel * (w_d * Vec3::new(0.0, 0.0, psi_d_ddot));
        let e_omega = omega - omega_d;
        let mut alpha = -e_r * kr - e_omega * kw - omega.cross(&omega_d) + omega_d_dot;
        if let Some((alloc, rotor_max)) = &self.yaw_limit {
            limit_yaw(
                &mut alpha,
                &dy.m,
                xi,
                alloc.yaw_authority(thrust, *rotor_max),
            );
        }
        let eta_ddot = euler_rate_matrix_inv(xi[3], xi[4]) * (alpha - w_dot_eta_dot(xi, xi_dot));
        for k in 0..3 {
            accel[3 + k] = eta_ddot[k];
        }
        let cmd = Vec3::new(dec.phi, dec.theta, psi_d);
        let cmd_rate = Vec3::new(0.0, 0.0, psi_d_dot);
        for k in 0..3 {
            eps1[3 + k] = cmd[k] - xi[3 + k];
            eps2[3 + k] = cmd_rate[k] - xi_dot[3 + k];
        }
        let lambda = |k: usize| match k {
            0..=2 => kx / kv,
            3..=5 => kr / kw,
            _ => kq / kqd,
        };
        let delta = Vec8::from_fn(|k, _| eps2[k] + lambda(k) * eps1[k]);
        self.predictor.push(&accel);
        LawOutput {
            terms: LawTerms {
                eps1,
                eps2,
                delta,
                xi_term: Vec8::zeros(),
                accel,
            },
            geometric: Some(GeometricCommand {
                attitude: cmd,
                force: f_d,
                thrust,
                e_r,
                e_omega,
                saturated: dec.tilt_limited || clipped,
            }),
            mpc: None,
        }
    }

    fn reset(&mut self) {
        self.predictor.reset();
    }
}
