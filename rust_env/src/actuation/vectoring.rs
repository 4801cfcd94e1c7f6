//! Thrust vectoring for the underactuated quadrotor (thrust along body z only, the paper's
//! E1): the translational rows of E16 become a collective thrust and a commanded roll and
//! pitch, which the attitude rows of the same law then track.
//!
//! Per control update:
//!
//! 1. `F`, the generalised force E16 commands on `p` (the inertial force the vehicle should
//!    feel, gravity compensation included; z up), **without** the term `M_p,eta a_eta` of
//!    the commanded roll and pitch accelerations ([`desired_force`]). That term is the base
//!    force that rotating about the base origin needs because the arm's centre of mass is
//!    offset from it; kept, it closes a loop `F -> (phi_c, theta_c) -> filter acceleration
//!    -> F` with the direct gain `|M_p,eta| w^2 / |F|` (about `0.007 w^2` s^2 for the
//!    paper's bodies: unstable above `w ~ 12` rad/s, measured: the loop alternates and
//!    diverges within 0.1 s). Left out, it is a force error that the translational
//!    feedback (and an adaptive estimator, which sees it in `d`) corrects.
//! 2. **Direction.** With `z_c = F / |F|` and the reference yaw `psi_d`, the ZYX decomposition
//!    `R(phi_c, theta_c, psi_d) e_z = z_c`: in the yaw-rotated frame
//!    `b = Rz(psi_d)' z_c = [sin theta cos phi, -sin phi, cos theta cos phi]`, so
//!    `phi_c = atan2(-b_y, sqrt(b_x^2 + b_z^2))`, `theta_c = atan2(b_x, b_z)` ([`decompose`]).
//!    A direction tilted more than `tilt_limit` from `e_z` (in particular a downward `F`) is
//!    moved onto the cone of that half-angle in the same azimuth, which counts as saturation.
//! 3. **Thrust** `T = F . z_b` at the *measured* attitude (Lee, Leok and McClamroch's choice,
//!    "Geometric tracking control of a quadrotor UAV on SE(3)", CDC 2010), not `|F|`: the
//!    produced force `T z_b` is then the projection of `F` on the axis the vehicle can push
//!    along, so a misaligned vehicle does not push hard in the wrong direction, and the
//!    vertical channel stays exact when level. It equals `|F|` once the attitude has
//!    converged. It is clipped to `[0, n thrust_max]` (counted as saturation); the rotor
//!    allocation of `[T, tau_b]` then applies its own priorities.
//! 4. **Torques for the force produced.** E16's rows for the Euler angles and joints contain
//!    `M_r,p a_p`, the torque that goes with the base accelerating as asked. The base will
//!    accelerate with the force `T z_b` instead, so those rows get `M_r,p M_pp^-1 (T z_b -
//!    tau_p)` added ([`vectored_command`]): exact feedback linearisation of the attitude and
//!    the joints given the force the rotors produce. (Without it the lateral force that is
//!    not produced, acting at the base origin above the arm's centre of mass, rolls the
//!    vehicle away from its command: measured, with the oracle from the reference, a slow
//!    divergence that ends at 1.8 s.) The command sent to the rotors is this vector, with
//!    `T z_b` on `p`.
//! 5. **Command filter.** `(phi_c, theta_c)` go through a critically damped second-order
//!    filter `x'' = w^2 (u - x) - 2 w x'` per channel ([`CommandFilter`]), discretised exactly
//!    for the command held over the control period. Its `x, x', x''` replace the reference's
//!    `phi_d, theta_d` and their derivatives in E14–E17. A filter rather than the analytic
//!    derivative: `F` contains the estimate `d_hat`, whose derivative is neither available
//!    nor smooth (the adaptive laws switch rules and jump with the measurement), and
//!    differentiating it twice would feed its noise straight into the torque.
//! 6. **One update of lag.** `F` depends on `d_hat`, which the estimator computes from the
//!    errors of *all* channels, the attitude ones included: the attitude command of the
//!    current update cannot enter the law of the same update without an algebraic loop. The
//!    law therefore tracks the filter state reached from the previous updates' commands
//!    (the filter integrates each command over the control period that follows it), i.e. a
//!    delay of one control period (1 ms by default) in front of the filter.
//!
//! **Bandwidth `w = 20` rad/s** (`attitude_filter_omega_rad_s`; -3 dB at 2 Hz), chosen by
//! measurement: paper reference from the reference's start, oracle estimator, no motor or
//! servo lag, 1000-N rotors and `torque_coefficient_m = 0.05` (so that yaw torque does not
//! saturate, see below), 40 s:
//!
//! | w (rad/s) | t_end (s) | max position error (mm) | max attitude - command (rad) |
//! |---|---|---|---|
//! | 10 | 24.16 (non-finite) | 2211 | 1.2 |
//! | 15 | 40 | 7.8 | 7.9e-4 |
//! | 20 | 40 | 6.6 | 1.3e-3 |
//! | 30 | 40 | 6.7 | 2.7e-3 |
//! | 40 | 40 | 8.7 | 4.9e-3 |
//! | 60 | 3.01 (attitude) | 50 | 1.2 |
//!
//! Too slow and the lateral force lags the translational loop; too fast and, as the paper's
//! gains grow towards `t_a` (`rho / s` with `s -> t_floor`), the command's acceleration
//! (`w^2` times the command step) drives the attitude rows beyond what the loop holds. 20 is
//! inside the working range with margin on both sides. With the default
//! `torque_coefficient_m = 0.016` the same run ends at 12.9 s: the arm's reaction needs
//! more yaw torque than the rotors' drag gives (about `kappa T = 0.34` N m) and the
//! allocation, which keeps all three torques together, scales roll and pitch with it.
//!
//! The filter starts at the measured roll and pitch with zero rate (the vehicle is flying at
//! `t = 0`); `psi` is the reference's, exactly.

use super::{ActuationConfig, ActuationModel, RotorSet};
use crate::types::{Mat3, Mat8, Vec3, Vec8};

/// `F`: the `p` rows of the E16 command `tau` less `M_p,eta a_eta` for roll and pitch, with
/// `m` the mass matrix and `a = xi_d_ddot + eps1 + Xi` the acceleration E16 asked for.
pub fn desired_force(tau: &Vec8, m: &Mat8, a: &Vec8) -> Vec3 {
    Vec3::from_fn(|i, _| tau[i] - m[(i, 3)] * a[3] - m[(i, 4)] * a[4])
}

/// A commanded attitude from a desired inertial force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decomposition {
    /// Commanded roll, rad.
    pub phi: f64,
    /// Commanded pitch, rad.
    pub theta: f64,
    /// Whether the direction was moved onto the tilt cone (or `F` was degenerate).
    pub tilt_limited: bool,
}

/// The roll and pitch with `R(phi, theta, psi) e_z` along `f` (ZYX Euler angles, z up), the
/// tilt from `e_z` limited to `tilt_limit` rad. A zero or non-finite `f` has no direction:
/// the command is level and flagged.
pub fn decompose(f: &Vec3, psi: f64, tilt_limit: f64) -> Decomposition {
    let n = f.norm();
    if !(n.is_finite() && n > 0.0) {
        return Decomposition {
            phi: 0.0,
            theta: 0.0,
            tilt_limited: true,
        };
    }
    let (s, c) = psi.sin_cos();
    // b = Rz(psi)' f / |f|
    let mut b = Vec3::new(c * f.x + s * f.y, -s * f.x + c * f.y, f.z) / n;
    let mut tilt_limited = false;
    if b.z < tilt_limit.cos() {
        let h = (b.x * b.x + b.y * b.y).sqrt();
        let (st, ct) = tilt_limit.sin_cos();
        // Straight down has no azimuth: tilt in pitch.
        let (ux, uy) = if h > 0.0 {
            (b.x / h, b.y / h)
        } else {
            (1.0, 0.0)
        };
        b = Vec3::new(st * ux, st * uy, ct);
        tilt_limited = true;
    }
    Decomposition {
        phi: (-b.y).atan2((b.x * b.x + b.z * b.z).sqrt()),
        theta: b.x.atan2(b.z),
        tilt_limited,
    }
}

/// The command actually sent with the collective thrust `thrust` at the measured `xi`: `T z_b`
/// on `p`, and `tau`'s other rows plus `M_r,p M_pp^-1 (T z_b - tau_p)` (module docs, step 4).
pub fn vectored_command(tau: &Vec8, m: &Mat8, thrust: f64, xi: &Vec8) -> Vec8 {
    let z_b = crate::plant::rotation(xi[3], xi[4], xi[5])
        .column(2)
        .into_owned();
    let f = z_b * thrust;
    let gap = f - Vec3::new(tau[0], tau[1], tau[2]);
    let m_pp: Mat3 = m.fixed_view::<3, 3>(0, 0).into_owned();
    // M_pp = m_tot I for this plant (every body translates with the base); solved in general.
    let acc = m_pp.lu().solve(&gap).unwrap_or_else(Vec3::zeros);
    let mut out = *tau;
    out[0] = f.x;
    out[1] = f.y;
    out[2] = f.z;
    for r in 3..8 {
        out[r] += m[(r, 0)] * acc.x + m[(r, 1)] * acc.y + m[(r, 2)] * acc.z;
    }
    out
}

/// The collective thrust `T = F . z_b` (`z_b` the measured body z axis) clipped to
/// `[0, t_max]`, and whether it was clipped.
pub fn collective_thrust(f: &Vec3, z_b: &Vec3, t_max: f64) -> (f64, bool) {
    let t = f.dot(z_b);
    let c = t.clamp(0.0, t_max);
    (c, c != t)
}

/// A critically damped second-order filter `x'' = w^2 (u - x) - 2 w x'`, advanced exactly
/// for `u` held over steps of `h`: with `e = x - u`,
/// `e(t) = (e0 + (v0 + w e0) t) exp(-w t)`, `x'(t) = (v0 - w (v0 + w e0) t) exp(-w t)`.
/// (No overshoot, unit DC gain; its -3 dB bandwidth is `w sqrt(sqrt 2 - 1) = 0.644 w`.)
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandFilter {
    w: f64,
    h: f64,
    decay: f64,
    /// Position, rate.
    x: f64,
    v: f64,
    /// The input held over the coming step.
    u: f64,
}

impl CommandFilter {
    /// A filter of natural frequency `w` (rad/s, `> 0`) over steps of `h` (s), at rest at 0.
    pub fn new(w: f64, h: f64) -> Self {
        CommandFilter {
            w,
            h,
            decay: (-w * h).exp(),
            x: 0.0,
            v: 0.0,
            u: 0.0,
        }
    }

    /// Sets the state to rest at `x` (input `x`).
    pub fn reset_to(&mut self, x: f64) {
        self.x = x;
        self.v = 0.0;
        self.u = x;
    }

    /// Value, rate and acceleration now.
    pub fn output(&self) -> (f64, f64, f64) {
        let a = self.w * self.w * (self.u - self.x) - 2.0 * self.w * self.v;
        (self.x, self.v, a)
    }

    /// Holds `u` over the next step and advances to its end.
    pub fn step(&mut self, u: f64) {
        let (w, h) = (self.w, self.h);
        let e0 = self.x - u;
        let b = self.v + w * e0;
        self.x = u + (e0 + b * h) * self.decay;
        self.v = (self.v - w * b * h) * self.decay;
        self.u = u;
    }

    /// The input held over the last step.
    pub fn input(&self) -> f64 {
        self.u
    }
}

/// The attitude a quadrotor's law tracks at one control update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeCommand {
    /// `[phi_c, theta_c, psi_d]` tracked by this update's law (the filter state), rad.
    pub attitude: Vec3,
    /// Their rates, rad/s.
    pub rate: Vec3,
    /// Their accelerations, rad/s^2.
    pub acceleration: Vec3,
    /// The unfiltered `[phi_c, theta_c, psi_d]` from this update's `F` (enters the filter).
    pub raw: Vec3,
    /// `F`, the desired inertial force ([`desired_force`]), N.
    pub force: Vec3,
    /// The commanded collective thrust `T` (after clipping), N.
    pub thrust: f64,
    /// Whether the tilt was limited or the thrust clipped.
    pub saturated: bool,
}

/// The thrust-vectoring layer of one episode (module docs).
#[derive(Debug, Clone)]
pub struct Vectoring {
    phi: CommandFilter,
    theta: CommandFilter,
    tilt_limit: f64,
    thrust_max: f64,
    started: bool,
}

impl Vectoring {
    /// Filters of natural frequency `omega` rad/s over control periods of `h` s, tilt limit
    /// `tilt_limit` rad, collective thrust limit `thrust_max` N.
    pub fn new(omega: f64, h: f64, tilt_limit: f64, thrust_max: f64) -> Self {
        Vectoring {
            phi: CommandFilter::new(omega, h),
            theta: CommandFilter::new(omega, h),
            tilt_limit,
            thrust_max,
            started: false,
        }
    }

    /// The layer of `cfg` for control periods of `h` s; `None` unless `model = "quadrotor"`.
    pub fn from_config(cfg: &ActuationConfig, h: f64) -> Option<Self> {
        (cfg.model == ActuationModel::Quadrotor).then(|| {
            let n = RotorSet::from_config(cfg).len() as f64;
            Vectoring::new(
                cfg.attitude_filter_omega_rad_s,
                h,
                cfg.tilt_limit_deg.to_radians(),
                n * cfg.thrust_max_n,
            )
        })
    }

    /// Back to the start of an episode.
    pub fn reset(&mut self) {
        self.started = false;
    }

    /// The attitude for this update's law, as (value, rate, acceleration) of
    /// `[phi, theta]` (the first call of an episode starts the filters at the measured
    /// `xi`).
    pub fn tracked(&mut self, xi: &Vec8) -> ([f64; 3], [f64; 3]) {
        if !self.started {
            self.phi.reset_to(xi[3]);
            self.theta.reset_to(xi[4]);
            self.started = true;
        }
        let (p, pd, pdd) = self.phi.output();
        let (t, td, tdd) = self.theta.output();
        ([p, pd, pdd], [t, td, tdd])
    }

    /// From this update's desired force `f` ([`desired_force`]), the reference yaw `psi_d`
    /// and the measured `xi`: the thrust, the new attitude command (which the filters then
    /// hold over the coming control period) and whether either saturated.
    pub fn command(&mut self, f: &Vec3, psi_d: f64, xi: &Vec8) -> (f64, Decomposition, bool) {
        let f = *f;
        let dec = decompose(&f, psi_d, self.tilt_limit);
        let z_b = crate::plant::rotation(xi[3], xi[4], xi[5])
            .column(2)
            .into_owned();
        let (thrust, clipped) = collective_thrust(&f, &z_b, self.thrust_max);
        self.phi.step(dec.phi);
        self.theta.step(dec.theta);
        (thrust, dec, dec.tilt_limited || clipped)
    }
}
