//! The rotor model: N rotors fixed on the base, each with a body-frame position, a unit
//! thrust axis, a spin direction and a thrust-to-torque coefficient; the body wrench they
//! produce about the base origin; and the map between body wrenches and the plant's
//! generalised forces (docs/model.md §1, §3).

use nalgebra::SMatrix;

use super::{ActuationConfig, ActuationModel};
use crate::plant::{euler_rate_matrix, rotation};
use crate::types::{Mat3, Vec3, Vec8};

/// Most rotors of any preset.
pub const MAX_ROTORS: usize = 6;

/// One rotor, in body axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rotor {
    /// Rotor hub position relative to the base origin, m.
    pub position: Vec3,
    /// Unit thrust axis (the thrust is `f a`, `f >= 0`).
    pub axis: Vec3,
    /// `+1` if the propeller turns counter-clockwise about `axis`, `-1` clockwise. Its drag
    /// torque on the base is `-spin * kappa * f * axis`.
    pub spin: f64,
    /// Drag torque per unit thrust, m.
    pub kappa: f64,
}

impl Rotor {
    /// Column of the wrench matrix: `[a; r x a - spin kappa a]` (force and torque per N).
    pub fn wrench_per_newton(&self) -> (Vec3, Vec3) {
        let a = self.axis;
        (a, self.position.cross(&a) - a * (self.spin * self.kappa))
    }
}

/// A set of rotors on the base.
#[derive(Debug, Clone, PartialEq)]
pub struct RotorSet {
    rotors: Vec<Rotor>,
    /// Wrench matrix `A` (6 x n, columns beyond `n` zero): `[f_b; tau_b] = A f`.
    a: SMatrix<f64, 6, MAX_ROTORS>,
}

impl RotorSet {
    /// A set of the given rotors (at most [`MAX_ROTORS`]).
    pub fn new(rotors: Vec<Rotor>) -> Self {
        assert!(rotors.len() <= MAX_ROTORS, "at most {MAX_ROTORS} rotors");
        let mut a = SMatrix::<f64, 6, MAX_ROTORS>::zeros();
        for (i, r) in rotors.iter().enumerate() {
            let (f, t) = r.wrench_per_newton();
            a.fixed_view_mut::<3, 1>(0, i).copy_from(&f);
            a.fixed_view_mut::<3, 1>(3, i).copy_from(&t);
        }
        RotorSet { rotors, a }
    }

    /// Hexarotor preset: rotor `i` (`i = 0..5`) on the arm at azimuth `60° i`, distance
    /// `arm_length`, its axis `e_z` turned by `alpha_i = (-1)^i tilt` about the arm (the unit
    /// radial vector `d_i`): `a_i = cos(alpha_i) e_z + sin(alpha_i) (d_i x e_z)`; spins
    /// alternate with the tilt sign (`spin_i = (-1)^i`) so that the tilt's yaw torque and
    /// the drag torque add. Equal thrusts give a pure vertical force; for `tilt != 0` the
    /// 6x6 wrench matrix is invertible (fully actuated).
    pub fn hexarotor(arm_length: f64, tilt_rad: f64, kappa: f64) -> Self {
        let rotors = (0..6)
            .map(|i| {
                let az = std::f64::consts::FRAC_PI_3 * i as f64;
                let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
                let d = Vec3::new(az.cos(), az.sin(), 0.0);
                let alpha = sign * tilt_rad;
                Rotor {
                    position: d * arm_length,
                    axis: Vec3::z() * alpha.cos() + d.cross(&Vec3::z()) * alpha.sin(),
                    spin: sign,
                    kappa,
                }
            })
            .collect();
        RotorSet::new(rotors)
    }

    /// Quadrotor preset (the paper's E1: thrust along body z only): four coplanar rotors in
    /// an X layout at azimuths `45°, 135°, 225°, 315°`, distance `arm_length`, axes `e_z`,
    /// spins alternating `+1, -1, +1, -1`. The wrench matrix has rank 4 (collective thrust
    /// and three torques).
    pub fn quadrotor(arm_length: f64, kappa: f64) -> Self {
        let rotors = (0..4)
            .map(|i| {
                let az = std::f64::consts::FRAC_PI_4 * (2 * i + 1) as f64;
                Rotor {
                    position: Vec3::new(az.cos(), az.sin(), 0.0) * arm_length,
                    axis: Vec3::z(),
                    spin: if i % 2 == 0 { 1.0 } else { -1.0 },
                    kappa,
                }
            })
            .collect();
        RotorSet::new(rotors)
    }

    /// The preset of `cfg` (empty for `ideal`).
    pub fn from_config(cfg: &ActuationConfig) -> Self {
        match cfg.model {
            ActuationModel::Ideal => RotorSet::new(Vec::new()),
            ActuationModel::Hexarotor => RotorSet::hexarotor(
                cfg.arm_length_m,
                cfg.tilt_deg.to_radians(),
                cfg.torque_coefficient_m,
            ),
            ActuationModel::Quadrotor => {
                RotorSet::quadrotor(cfg.arm_length_m, cfg.torque_coefficient_m)
            }
        }
    }

    /// Number of rotors.
    pub fn len(&self) -> usize {
        self.rotors.len()
    }

    /// True for the empty set.
    pub fn is_empty(&self) -> bool {
        self.rotors.is_empty()
    }

    /// The rotors.
    pub fn rotors(&self) -> &[Rotor] {
        &self.rotors
    }

    /// The wrench matrix `A` (6 x [`MAX_ROTORS`]; columns beyond [`len`](Self::len) zero).
    pub fn wrench_matrix(&self) -> &SMatrix<f64, 6, MAX_ROTORS> {
        &self.a
    }

    /// Body wrench `(f_b, tau_b)` about the base origin of the thrusts `f` (N, one per rotor).
    pub fn wrench(&self, f: &[f64]) -> (Vec3, Vec3) {
        let mut fb = Vec3::zeros();
        let mut tb = Vec3::zeros();
        for (i, fi) in f.iter().enumerate().take(self.len()) {
            fb += self.a.fixed_view::<3, 1>(0, i) * *fi;
            tb += self.a.fixed_view::<3, 1>(3, i) * *fi;
        }
        (fb, tb)
    }
}

/// The generalised force of a body wrench `(f_b, tau_b)` (body axes, about the base origin)
/// at coordinates `xi`: `R f_b` for `p` (the inertial force) and `W' tau_b` for the Euler
/// angles (power `tau_b . omega_b = tau_b . W eta_dot`), zero on the joints.
pub fn generalized_from_body_wrench(f_b: &Vec3, tau_b: &Vec3, xi: &Vec8) -> Vec8 {
    let r = rotation(xi[3], xi[4], xi[5]);
    let w = euler_rate_matrix(xi[3], xi[4]);
    let fp = r * f_b;
    let te = w.transpose() * tau_b;
    Vec8::from([fp.x, fp.y, fp.z, te.x, te.y, te.z, 0.0, 0.0])
}

/// `W(phi, theta)^-1` in closed form (`det W = cos theta`; finite for `|theta| < pi/2`).
pub fn euler_rate_matrix_inv(phi: f64, theta: f64) -> Mat3 {
    let (sph, cph) = phi.sin_cos();
    let (sth, cth) = theta.sin_cos();
    let tth = sth / cth;
    Mat3::new(
        1.0,
        sph * tth,
        cph * tth,
        0.0,
        cph,
        -sph,
        0.0,
        sph / cth,
        cph / cth,
    )
}

/// The body wrench that produces the base channels of the generalised force `tau` at
/// coordinates `xi`: `f_b = R' tau_p`, `tau_b = W^-T tau_eta` (the inverse of
/// [`generalized_from_body_wrench`]; the joint channels are ignored).
pub fn body_wrench_from_generalized(tau: &Vec8, xi: &Vec8) -> (Vec3, Vec3) {
    let r = rotation(xi[3], xi[4], xi[5]);
    let w_inv = euler_rate_matrix_inv(xi[3], xi[4]);
    let f_b = r.transpose() * Vec3::new(tau[0], tau[1], tau[2]);
    let tau_b = w_inv.transpose() * Vec3::new(tau[3], tau[4], tau[5]);
    (f_b, tau_b)
}
