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
//! Write it as `u = u_t + u_z + u_xy + u_yaw`, the solutions for the torque served first
//! alone, the body-z force alone, the lateral body force alone and the yaw torque served last
//! alone. The allocation keeps, in this order of priority, the torque (attitude), the body-z
//! force (thrust against gravity), the lateral force and the yaw torque served last, each
//! scaled by the largest factor in `[0, 1]` that the higher priorities leave room for:
//!
//! 1. `lambda` (torque) and `s_z` (body z): the largest `lambda` for which some
//!    `s_z in [0, 1]` gives `0 <= lambda u_t + s_z u_z <= thrust_max`, then the largest such
//!    `s_z`;
//! 2. `s_xy`: the largest factor with `0 <= lambda u_t + s_z u_z + s_xy u_xy <= thrust_max`;
//! 3. `s_yaw`: the largest with the yaw part added as well.
//!
//! **Which torque is served first** ([`Allocator::split_torque`]): on the hexarotor the whole
//! torque (`u_yaw = 0`): its 20-degree rotor tilt gives yaw a moment arm (`sin 20 deg` of
//! 0.275 m, plus the drag torque) of the order of roll's and pitch's. On the quadrotor only
//! roll and pitch: its yaw torque is the rotors' drag torque, `torque_coefficient_m` 0.016 m
//! against the 0.19-m arm of roll and pitch, and granting a yaw demand beyond that authority
//! before the tilt takes the roll and pitch torque that keeps the vehicle upright. Losing the
//! heading is survivable, losing the tilt is not; PX4's mixer desaturates yaw first for the
//! same reason.
//!
//! Each part keeps its direction and is only shortened; all scales 0 (all rotors off) is
//! always feasible. Every scale is exact (no iteration): step 1 is a linear program in
//! `(lambda, s_z)` whose constraints are the rotors' `2 n` half-planes and the box, solved by
//! eliminating `s_z` in closed form (`torque_scale`); given the scales before it, the
//! constraints on the next scale are an interval whose top is the least ratio of a rotor's
//! remaining room to its share (`largest_scale`). The result is finally clipped to
//! `[0, thrust_max]` against rounding, and [`Allocation::saturated`] is set.

use nalgebra::{SMatrix, SVector};

use super::rotors::{RotorSet, MAX_ROTORS};
use crate::types::Vec3;

/// Rotor commands of one control update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocation {
    /// Thrust commands, N (entries beyond the rotor count are 0).
    pub thrust: [f64; MAX_ROTORS],
    /// True when the exact allocation was infeasible and the command was scaled.
    pub saturated: bool,
    /// Scale `lambda` of the torque served first that was kept (1 unless saturated): roll and
    /// pitch on the quadrotor, the whole torque on the hexarotor.
    pub torque_scale: f64,
    /// Body-z force scale `s_z` that was kept (1 unless saturated).
    pub force_scale: f64,
    /// Lateral body force scale `s_xy` that was kept (1 unless saturated).
    pub lateral_scale: f64,
    /// Yaw torque scale that was kept (1 unless saturated): `s_yaw` on the quadrotor,
    /// `lambda` on the hexarotor.
    pub yaw_scale: f64,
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

    /// Whether yaw is served after the other parts (the collective quadrotor) or with the
    /// roll and pitch torque (the hexarotor; module docs).
    pub fn yaw_last(&self) -> bool {
        matches!(self, Allocator::Collective(_))
    }

    /// `tau_b` as the torque served first and the yaw torque served last (zero when
    /// [`Allocator::yaw_last`] is false).
    pub fn split_torque(&self, tau_b: &Vec3) -> (Vec3, Vec3) {
        if self.yaw_last() {
            (
                Vec3::new(tau_b.x, tau_b.y, 0.0),
                Vec3::new(0.0, 0.0, tau_b.z),
            )
        } else {
            (*tau_b, Vec3::zeros())
        }
    }

    /// The yaw torque the allocation grants in full with the body-z force `f_z` and no
    /// other demand, N m: the largest `t` for which both `(f_z, +-t e_z)` are feasible
    /// (0 when `f_z` alone is not). With `f_z` of a hover this is the yaw authority the
    /// saturated allocation keeps once the tilt is served (module docs).
    pub fn yaw_authority(&self, f_z: f64, thrust_max: f64) -> f64 {
        let n = self.len();
        let zero = Vec3::zeros();
        let base = self.solve(&Vec3::new(0.0, 0.0, f_z), &zero);
        let dir = self.solve(&zero, &Vec3::new(0.0, 0.0, 1.0));
        let mut t = f64::INFINITY;
        for (&b, &d) in base[..n].iter().zip(&dir[..n]) {
            if !(0.0..=thrust_max).contains(&b) {
                return 0.0;
            }
            // Room above and below, whichever way this rotor's share of +t points.
            if d != 0.0 {
                t = t.min((thrust_max - b) / d.abs()).min(b / d.abs());
            }
        }
        t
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
                yaw_scale: 1.0,
            };
        }
        let zero = Vec3::zeros();
        let (tau_first, tau_yaw) = self.split_torque(tau_b);
        let u_t = self.solve(&zero, &tau_first);
        let u_z = self.solve(&Vec3::new(0.0, 0.0, f_b.z), &zero);
        let u_xy = self.solve(&Vec3::new(f_b.x, f_b.y, 0.0), &zero);
        let u_yaw = self.solve(&zero, &tau_yaw);
        let lambda = torque_scale(&u_t[..n], &u_z[..n], thrust_max);
        let mut base = [0.0; MAX_ROTORS];
        for i in 0..n {
            base[i] = lambda * u_t[i];
        }
        let add = |part: &[f64; MAX_ROTORS], base: &mut [f64; MAX_ROTORS]| {
            let s = largest_scale(&base[..n], &part[..n], thrust_max);
            for i in 0..n {
                base[i] += s * part[i];
            }
            s
        };
        let s_z = add(&u_z, &mut base);
        let s_xy = add(&u_xy, &mut base);
        let s_yaw = add(&u_yaw, &mut base);
        let mut thrust = [0.0; MAX_ROTORS];
        for i in 0..n {
            thrust[i] = base[i].clamp(0.0, thrust_max);
        }
        Allocation {
            thrust,
            saturated: true,
            torque_scale: lambda,
            force_scale: s_z,
            lateral_scale: s_xy,
            yaw_scale: if self.yaw_last() { s_yaw } else { lambda },
        }
    }
}

/// The largest torque scale `lambda in [0, 1]` for which some body-z scale `s in [0, 1]`
/// keeps every rotor in range, `0 <= lambda u_t[i] + s u_z[i] <= u_max`: a linear program in
/// `(lambda, s)`, solved exactly by eliminating `s` (Fourier–Motzkin).
///
/// Each constraint is a half-plane `a lambda + b s <= c` with `c >= 0` (the origin is
/// feasible): rotor `i` gives `(u_t[i], u_z[i], u_max)` and `(-u_t[i], -u_z[i], 0)`, the box
/// `s in [0, 1]` gives `(0, 1, 1)` and `(0, -1, 0)`. Those with `b > 0` bound `s` from above,
/// those with `b < 0` from below, and some `s` exists iff every lower bound is below every
/// upper bound. For a lower `(a_l, b_l, c_l)` and an upper `(a_u, b_u, c_u)`, adding `b_u`
/// times the first to `-b_l` times the second (both multipliers positive) eliminates `s`:
/// `(a_l b_u - a_u b_l) lambda <= b_u c_l - b_l c_u`, whose right side is `>= 0`, so the pair
/// bounds `lambda` only when its coefficient is positive. A rotor with `u_z[i] = 0` bounds
/// `lambda` directly (`0 <= lambda u_t[i] <= u_max`). The largest `lambda` is the least of
/// these bounds and 1. The products keep every quantity of the order of the inputs (no
/// division by a small `u_z[i]`).
fn torque_scale(u_t: &[f64], u_z: &[f64], u_max: f64) -> f64 {
    let mut lambda = 1.0f64;
    let mut upper = [(0.0, 1.0, 1.0); MAX_ROTORS + 1];
    let mut lower = [(0.0, -1.0, 0.0); MAX_ROTORS + 1];
    let (mut n_up, mut n_lo) = (1, 1);
    for (&t, &z) in u_t.iter().zip(u_z) {
        let (up, lo) = if z > 0.0 {
            ((t, z, u_max), (-t, -z, 0.0))
        } else if z < 0.0 {
            ((-t, -z, 0.0), (t, z, u_max))
        } else {
            if t > 0.0 {
                lambda = lambda.min(u_max / t);
            } else if t < 0.0 {
                lambda = 0.0;
            }
            continue;
        };
        upper[n_up] = up;
        lower[n_lo] = lo;
        n_up += 1;
        n_lo += 1;
    }
    for &(a_l, b_l, c_l) in &lower[..n_lo] {
        for &(a_u, b_u, c_u) in &upper[..n_up] {
            let a = a_l * b_u - a_u * b_l;
            let c = b_u * c_l - b_l * c_u;
            // a > 0 and c >= 0: the bound c / a, taken when it is the least so far.
            if a > 0.0 && c < lambda * a {
                lambda = c / a;
            }
        }
    }
    lambda.max(0.0)
}

/// The largest `s <= 1` that the upper bounds of `0 <= base[i] + s dir[i] <= u_max` allow,
/// clamped to `>= 0`. When some `s in [0, 1]` satisfies all the constraints (the allocation
/// only asks at such a `base`), it is the largest one: the lower bounds then lie below it. A
/// `base` outside the range by rounding gets the limit of the exact answer.
fn largest_scale(base: &[f64], dir: &[f64], u_max: f64) -> f64 {
    let mut s = 1.0f64;
    for (&b, &d) in base.iter().zip(dir) {
        if d > 0.0 {
            s = s.min((u_max - b) / d);
        } else if d < 0.0 {
            s = s.min(-b / d);
        }
    }
    s.max(0.0)
}
