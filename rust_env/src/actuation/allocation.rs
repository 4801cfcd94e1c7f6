//! Control allocation: rotor thrust commands in `[0, thrust_max]` from a commanded body
//! wrench.
//!
//! - **Fully actuated** (hexarotor, rank 6): `f = A^-1 [f_b; tau_b]`, one 6x6 solve (the
//!   inverse is factorised once per episode).
//! - **Collective** (quadrotor, rank 4): only the body-z force and the three torques can be
//!   produced; `f = B^-1 [f_b,z; tau_b]` with `B` the corresponding 4x4 rows of `A`. The
//!   lateral components of `f_b` are ignored here: the simulation's quadrotor asks for the
//!   collective thrust of [`super::vectoring`], which turns the lateral force into an
//!   attitude command.
//!
//! **Saturation.** When the exact solution leaves `[0, thrust_max]` the command is infeasible.
//! Write it as `u = u_t + u_z + u_xy`, the solutions for the torque alone, the body-z force
//! alone and the lateral body force alone. The allocation keeps, in this order of priority,
//! the torques (attitude), the body-z force (thrust against gravity) and the lateral force,
//! each scaled by the largest factor in `[0, 1]` that the higher priorities leave room for:
//!
//! 1. `lambda` (torque) and `s_z` (body z): the largest `lambda` for which some `s_z in [0, 1]`
//!    gives `0 <= lambda u_t + s_z u_z <= thrust_max`, then the largest such `s_z`;
//! 2. `s_xy`: the largest factor with `0 <= lambda u_t + s_z u_z + s_xy u_xy <= thrust_max`.
//!
//! Each part keeps its direction and is only shortened; `lambda = s_z = s_xy = 0` (all
//! rotors off) is always feasible. `lambda` is found by bisection (the feasible set is convex
//! and contains 0, so feasibility is monotone in `lambda`) to 2^-50, the force scales exactly;
//! the result is finally clipped to `[0, thrust_max]` against rounding, and
//! [`Allocation::saturated`] is set.

use nalgebra::{SMatrix, SVector};

use super::rotors::{RotorSet, MAX_ROTORS};
use crate::types::Vec3;

/// Bisection steps on the torque scale.
const BISECTION_STEPS: usize = 50;

/// Rotor commands of one control update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocation {
    /// Thrust commands, N (entries beyond the rotor count are 0).
    pub thrust: [f64; MAX_ROTORS],
    /// True when the exact allocation was infeasible and the command was scaled.
    pub saturated: bool,
    /// Torque scale `lambda` that was kept (1 unless saturated).
    pub torque_scale: f64,
    /// Body-z force scale `s_z` that was kept (1 unless saturated).
    pub force_scale: f64,
    /// Lateral body force scale `s_xy` that was kept (1 unless saturated).
    pub lateral_scale: f64,
}

/// The allocation of one rotor set.
#[derive(Debug, Clone, PartialEq)]
pub enum Allocator {
    /// Rank 6: `A^-1`.
    Full(SMatrix<f64, 6, 6>),
    /// Rank 4: `B^-1` for `[f_z, tau_x, tau_y, tau_z]`.
    Collective(SMatrix<f64, 4, 4>),
}

impl Allocator {
    /// The allocator of `rotors` (6 rotors: fully actuated; 4 coplanar along z: collective).
    /// `None` when the matrix to invert is singular or the count is not 4 or 6.
    pub fn new(rotors: &RotorSet) -> Option<Self> {
        let a = rotors.wrench_matrix();
        match rotors.len() {
            6 => {
                let m: SMatrix<f64, 6, 6> = a.fixed_view::<6, 6>(0, 0).into_owned();
                let inv = m.try_inverse()?;
                inv.iter()
                    .all(|v| v.is_finite())
                    .then_some(Allocator::Full(inv))
            }
            4 => {
                let b: SMatrix<f64, 4, 4> = a.fixed_view::<4, 4>(2, 0).into_owned();
                let inv = b.try_inverse()?;
                inv.iter()
                    .all(|v| v.is_finite())
                    .then_some(Allocator::Collective(inv))
            }
            _ => None,
        }
    }

    /// Number of rotors.
    pub fn len(&self) -> usize {
        match self {
            Allocator::Full(_) => 6,
            Allocator::Collective(_) => 4,
        }
    }

    /// Always false (an allocator has rotors).
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The unconstrained solution (may be negative or above the limit).
    pub fn solve(&self, f_b: &Vec3, tau_b: &Vec3) -> [f64; MAX_ROTORS] {
        let mut out = [0.0; MAX_ROTORS];
        match self {
            Allocator::Full(inv) => {
                let w = SVector::<f64, 6>::from([f_b.x, f_b.y, f_b.z, tau_b.x, tau_b.y, tau_b.z]);
                out.copy_from_slice((inv * w).as_slice());
            }
            Allocator::Collective(inv) => {
                let w = SVector::<f64, 4>::from([f_b.z, tau_b.x, tau_b.y, tau_b.z]);
                out[..4].copy_from_slice((inv * w).as_slice());
            }
        }
        out
    }

    /// Rotor commands in `[0, thrust_max]` for the wrench `(f_b, tau_b)` (saturation
    /// strategy: module docs).
    pub fn allocate(&self, f_b: &Vec3, tau_b: &Vec3, thrust_max: f64) -> Allocation {
        let n = self.len();
        let exact = self.solve(f_b, tau_b);
        if exact[..n].iter().all(|&u| (0.0..=thrust_max).contains(&u)) {
            return Allocation {
                thrust: exact,
                saturated: false,
                torque_scale: 1.0,
                force_scale: 1.0,
                lateral_scale: 1.0,
            };
        }
        let zero = Vec3::zeros();
        let u_t = self.solve(&zero, tau_b);
        let u_z = self.solve(&Vec3::new(0.0, 0.0, f_b.z), &zero);
        let u_xy = self.solve(&Vec3::new(f_b.x, f_b.y, 0.0), &zero);
        let interval = |lambda: f64| force_interval(&u_t[..n], &u_z[..n], lambda, thrust_max);
        let lambda = if interval(1.0).is_some() {
            1.0
        } else {
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..BISECTION_STEPS {
                let mid = 0.5 * (lo + hi);
                if interval(mid).is_some() {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            lo
        };
        let s_z = interval(lambda).map(|(_, hi)| hi).unwrap_or(0.0);
        let mut base = [0.0; MAX_ROTORS];
        for i in 0..n {
            base[i] = lambda * u_t[i] + s_z * u_z[i];
        }
        let s_xy = force_interval(&base[..n], &u_xy[..n], 1.0, thrust_max)
            .map(|(_, hi)| hi)
            .unwrap_or(0.0);
        let mut thrust = [0.0; MAX_ROTORS];
        for i in 0..n {
            thrust[i] = (base[i] + s_xy * u_xy[i]).clamp(0.0, thrust_max);
        }
        Allocation {
            thrust,
            saturated: true,
            torque_scale: lambda,
            force_scale: s_z,
            lateral_scale: s_xy,
        }
    }
}

/// The force scales `s in [0, 1]` with `0 <= lambda u_t + s u_f <= u_max`, as `[lo, hi]`, or
/// `None` if there are none.
fn force_interval(u_t: &[f64], u_f: &[f64], lambda: f64, u_max: f64) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for (&t, &f) in u_t.iter().zip(u_f) {
        let base = lambda * t;
        if f > 0.0 {
            lo = lo.max(-base / f);
            hi = hi.min((u_max - base) / f);
        } else if f < 0.0 {
            lo = lo.max((u_max - base) / f);
            hi = hi.min(-base / f);
        } else if !(0.0..=u_max).contains(&base) {
            return None;
        }
    }
    (lo <= hi).then_some((lo, hi))
}
