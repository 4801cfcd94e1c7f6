//! The aerial manipulator: bodies, `M(xi)`, `C(xi, xi_dot) xi_dot`, `G(xi)`, energy and RK4
//! (docs/model.md §1–3).

use std::ops::{Add, Mul, Sub};

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::error::{check, ConfigError};
use crate::types::{Mat3, Mat8, Vec3, Vec8};

/// Rigid-body parameters of the base and the two-link arm. The `Default` is the paper's
/// scenario (docs/model.md §2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BodyParams {
    /// Base (quadrotor) mass, kg.
    pub m_u: f64,
    /// Base principal inertia about its CoM in body axes `[Ixx, Iyy, Izz]`, kg m^2.
    pub i_b: [f64; 3],
    /// Link 1 mass, kg.
    pub m_1: f64,
    /// Link 2 mass, kg.
    pub m_2: f64,
    /// Link 1 length, m (uniform thin rod).
    pub l_1: f64,
    /// Link 2 length, m (uniform thin rod).
    pub l_2: f64,
    /// Arm attachment point in body axes, m.
    pub r_0: [f64; 3],
    /// Gravitational acceleration, m/s^2 (acts along `-z`).
    pub g: f64,
    /// A point mass at the tip of link 2 (the end effector's payload), kg, `>= 0`. It is
    /// composed into link 2 exactly: mass `m_2 + m_tip`, CoM and transverse inertia of the
    /// rod plus the point ([`Plant::new`]). Default 0 (not written out when 0).
    #[serde(skip_serializing_if = "is_zero")]
    pub m_tip: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl Default for BodyParams {
    fn default() -> Self {
        BodyParams {
            m_u: 1.5,
            i_b: [0.01, 0.02, 0.03],
            m_1: 0.35,
            m_2: 0.35,
            l_1: 0.2,
            l_2: 0.2,
            r_0: [0.0, 0.0, -0.05],
            g: 9.8,
            m_tip: 0.0,
        }
    }
}

impl BodyParams {
    /// Checks every field; `prefix` is the dotted path of this struct in the scenario.
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        check::positive(&format!("{prefix}.m_u"), self.m_u)?;
        for (k, v) in self.i_b.iter().enumerate() {
            check::positive(&format!("{prefix}.i_b[{k}]"), *v)?;
        }
        check::positive(&format!("{prefix}.m_1"), self.m_1)?;
        check::positive(&format!("{prefix}.m_2"), self.m_2)?;
        check::positive(&format!("{prefix}.l_1"), self.l_1)?;
        check::positive(&format!("{prefix}.l_2"), self.l_2)?;
        for (k, v) in self.r_0.iter().enumerate() {
            check::finite(&format!("{prefix}.r_0[{k}]"), *v)?;
        }
        check::non_negative(&format!("{prefix}.g"), self.g)?;
        check::non_negative(&format!("{prefix}.m_tip"), self.m_tip)
    }
}

/// The state integrated by RK4: generalised coordinates and their rates.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct State {
    /// `xi = [x, y, z, phi, theta, psi, q1, q2]` (m, rad).
    pub xi: Vec8,
    /// `xi_dot` (m/s, rad/s).
    pub xi_dot: Vec8,
}

impl State {
    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.xi
            .iter()
            .chain(self.xi_dot.iter())
            .all(|v| v.is_finite())
    }
}

/// `M(xi)`, `h = C(xi, xi_dot) xi_dot` and `G(xi)` at one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dynamics {
    /// Mass matrix `M(xi)`, symmetric positive definite.
    pub m: Mat8,
    /// Coriolis/centrifugal vector `C(xi, xi_dot) xi_dot = M_dot xi_dot - dT/dxi`.
    pub h: Vec8,
    /// Gravity vector `G(xi) = dV/dxi`.
    pub g: Vec8,
}

/// A factorisation of the plant's mass matrix that exploits its structure: every body
/// translates with the base, so the position block is `m_tot I3` and `M x = f` reduces to a
/// 5x5 Schur complement (Euler angles and joints). About half the work of a dense 8x8
/// Cholesky, on the hot path four times per physics step.
#[derive(Debug, Clone)]
pub struct MassFactor {
    inv_a: f64,
    b: SMatrix<f64, 3, 5>,
    /// The Schur complement's Cholesky factor (lower triangle), [`cholesky_in_place`].
    schur: SMatrix<f64, 5, 5>,
}

/// nalgebra's `Cholesky::new` on a fixed-size matrix (at most 8x8), in place (lower
/// triangle; the upper is left as it was): the same operations in the same order, hence the
/// same bits, without the cost of its dynamically sized views. `false` where nalgebra gives
/// `None`.
pub fn cholesky_in_place<const N: usize>(l: &mut SMatrix<f64, N, N>) -> bool {
    assert!(N <= 8);
    // Constant column indices, so that every loop unrolls.
    cholesky_column::<N, 0>(l)
        && cholesky_column::<N, 1>(l)
        && cholesky_column::<N, 2>(l)
        && cholesky_column::<N, 3>(l)
        && cholesky_column::<N, 4>(l)
        && cholesky_column::<N, 5>(l)
        && cholesky_column::<N, 6>(l)
        && cholesky_column::<N, 7>(l)
}

#[inline(always)]
fn cholesky_column<const N: usize, const J: usize>(l: &mut SMatrix<f64, N, N>) -> bool {
    if J >= N {
        return true;
    }
    for k in 0..J {
        // axpy(factor, col_k, 1): factor * x * 1 + 1 * y, the unit factors exact.
        let factor = -l[(J, k)];
        #[allow(clippy::assign_op_pattern)] // nalgebra's operand order
        for r in J..N {
            l[(r, J)] = factor * l[(r, k)] + l[(r, J)];
        }
    }
    let diag = l[(J, J)];
    // nalgebra: None if zero, or if `diag >= 0` fails (negative or NaN).
    if diag.is_nan() || diag <= 0.0 {
        return false;
    }
    let denom = diag.sqrt();
    l[(J, J)] = denom;
    for r in J + 1..N {
        l[(r, J)] /= denom;
    }
    true
}

/// nalgebra's `Cholesky::solve` with the factor `l` of [`cholesky_in_place`]: the same
/// operations in the same order (its dot products over views shorter than 8 add the
/// products one by one onto +0).
pub fn cholesky_solve<const N: usize>(
    l: &SMatrix<f64, N, N>,
    b: &SVector<f64, N>,
) -> SVector<f64, N> {
    assert!(N <= 8);
    let mut b = *b;
    forward::<N, 0>(l, &mut b);
    forward::<N, 1>(l, &mut b);
    forward::<N, 2>(l, &mut b);
    forward::<N, 3>(l, &mut b);
    forward::<N, 4>(l, &mut b);
    forward::<N, 5>(l, &mut b);
    forward::<N, 6>(l, &mut b);
    forward::<N, 7>(l, &mut b);
    backward::<N, 7>(l, &mut b);
    backward::<N, 6>(l, &mut b);
    backward::<N, 5>(l, &mut b);
    backward::<N, 4>(l, &mut b);
    backward::<N, 3>(l, &mut b);
    backward::<N, 2>(l, &mut b);
    backward::<N, 1>(l, &mut b);
    backward::<N, 0>(l, &mut b);
    b
}

/// Row `I` of the solve with `L`.
#[inline(always)]
fn forward<const N: usize, const I: usize>(l: &SMatrix<f64, N, N>, b: &mut SVector<f64, N>) {
    if I < N {
        let coeff = b[I] / l[(I, I)];
        b[I] = coeff;
        let a = -coeff;
        #[allow(clippy::assign_op_pattern)] // nalgebra's operand order
        for r in I + 1..N {
            b[r] = a * l[(r, I)] + b[r];
        }
    }
}

/// Row `I` of the solve with `L'`.
#[inline(always)]
fn backward<const N: usize, const I: usize>(l: &SMatrix<f64, N, N>, b: &mut SVector<f64, N>) {
    if I < N {
        let mut dot = 0.0;
        for k in I + 1..N {
            dot += l[(k, I)] * b[k];
        }
        b[I] = (b[I] - dot) / l[(I, I)];
    }
}

impl MassFactor {
    /// Factorises `m`, which must be a mass matrix of this plant (position block `a I3`).
    /// `None` if it is not numerically positive definite.
    pub fn new(m: &Mat8) -> Option<Self> {
        let a = m[(0, 0)];
        if a.is_nan() || a <= 0.0 {
            return None;
        }
        let inv_a = 1.0 / a;
        let b: SMatrix<f64, 3, 5> = m.fixed_view::<3, 5>(0, 3).into_owned();
        // `d - b' b * inv_a`, lower triangle only (the factorisation reads nothing else),
        // each entry by the same operations as nalgebra's product (summed in row order).
        let mut schur = SMatrix::<f64, 5, 5>::zeros();
        for k in 0..5 {
            for i in k..5 {
                let bb = b[(0, i)] * b[(0, k)] + b[(1, i)] * b[(1, k)] + b[(2, i)] * b[(2, k)];
                schur[(i, k)] = m[(3 + i, 3 + k)] - bb * inv_a;
            }
        }
        if !cholesky_in_place(&mut schur) {
            return None;
        }
        Some(MassFactor { inv_a, b, schur })
    }

    /// `M^-1 f`.
    pub fn solve(&self, f: &Vec8) -> Vec8 {
        let fp = f.fixed_rows::<3>(0).into_owned();
        let fr = f.fixed_rows::<5>(3).into_owned();
        let xr = cholesky_solve(&self.schur, &(fr - self.b.transpose() * fp * self.inv_a));
        let xp = (fp - self.b * xr) * self.inv_a;
        let mut x = Vec8::zeros();
        x.fixed_rows_mut::<3>(0).copy_from(&xp);
        x.fixed_rows_mut::<5>(3).copy_from(&xr);
        x
    }
}

/// The parameter-free part of [`Plant::dynamics`] at one state: the trigonometry, `R`, `W`,
/// the body rate `omega = W eta_dot` and `alpha = W_dot eta_dot`. Two plants evaluated at
/// the same state (under mismatch, the true plant and the controller's nominal model) share
/// it through [`Plant::dynamics_at`], bit-identical to two [`Plant::dynamics`] calls.
#[derive(Debug, Clone, Copy)]
pub struct Pose {
    r: Mat3,
    w: Mat3,
    /// `(sin, cos)` of `q1` and of `q1 + q2`.
    q_trig: [(f64, f64); 2],
    omega: Vec3,
    alpha: Vec3,
    xi_dot: Vec8,
}

impl Pose {
    /// The kinematics of the state `(xi, xi_dot)`.
    pub fn new(xi: &Vec8, xi_dot: &Vec8) -> Self {
        let (sph, cph) = xi[3].sin_cos();
        let (sth, cth) = xi[4].sin_cos();
        let (sps, cps) = xi[5].sin_cos();
        // R = Rz(psi) Ry(theta) Rx(phi)
        let r = Mat3::new(
            cps * cth,
            cps * sth * sph - sps * cph,
            cps * sth * cph + sps * sph,
            sps * cth,
            sps * sth * sph + cps * cph,
            sps * sth * cph - cps * sph,
            -sth,
            cth * sph,
            cth * cph,
        );
        let w = Mat3::new(1.0, 0.0, -sth, 0.0, cph, sph * cth, 0.0, -sph, cph * cth);
        let (dph, dth, dps) = (xi_dot[3], xi_dot[4], xi_dot[5]);
        let omega = w_mul(&w, &Vec3::new(dph, dth, dps));
        // W_dot eta_dot
        let alpha = Vec3::new(
            -cth * dth * dps,
            -sph * dph * dth + (cph * cth * dph - sph * sth * dth) * dps,
            -cph * dph * dth + (-sph * cth * dph - cph * sth * dth) * dps,
        );
        Pose {
            r,
            w,
            q_trig: [xi[6].sin_cos(), (xi[6] + xi[7]).sin_cos()],
            omega,
            alpha,
            xi_dot: *xi_dot,
        }
    }
}

/// The aerial manipulator with given bodies. Cheap to copy; everything derived from the
/// parameters is cached here so the hot path does no repeated work.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plant {
    /// The body parameters this plant was built from.
    pub params: BodyParams,
    m_tot: f64,
    /// Link 2 with the tip mass: its mass, kg, and the distance of its CoM from joint 2, m
    /// (`m_2`, `l_2 / 2` without a tip mass).
    m_2: f64,
    c_2: f64,
    /// Transverse inertias about the links' CoMs, kg m^2: thin rods `m l^2 / 12`, link 2's
    /// composed with the tip mass.
    j_1: f64,
    j_2: f64,
    i_b: Mat3,
    r_0: Vec3,
}

impl Default for Plant {
    fn default() -> Self {
        Plant::new(BodyParams::default())
    }
}

/// Kinematic quantities shared by `M`, `h`, `G` and the energies, all in body axes.
struct ArmKinematics {
    /// Rod directions `e_1`, `e_2`.
    e: [InPlane; 2],
    /// CoMs `c_1`, `c_2`.
    c: [Vec3; 2],
    /// `dc[i][j] = d c_i / d q_j`.
    dc: [[InPlane; 2]; 2],
}

/// A body-axis vector in the arm's plane: the joints turn about `e_y`, so `e_i`, their
/// derivatives and `dc_i/dq_j` have a structural zero `y`, which is not stored. The
/// operations below are nalgebra's on `(x, 0, z)` without the terms that multiply that zero
/// (such a term can only change the sign of an exact zero); every other term is computed
/// by the same operations in the same order, so the results are nalgebra's bits.
#[derive(Debug, Clone, Copy, PartialEq)]
struct InPlane {
    x: f64,
    z: f64,
}

impl InPlane {
    const ZERO: InPlane = InPlane { x: 0.0, z: 0.0 };

    /// `(x, 0, z)`: the `y` nalgebra's products of the zero give (`+0`, the factors being
    /// positive lengths and masses).
    fn vec(self) -> Vec3 {
        Vec3::new(self.x, 0.0, self.z)
    }

    fn dot(self, v: &Vec3) -> f64 {
        self.x * v.x + self.z * v.z
    }

    fn dot_in_plane(self, o: InPlane) -> f64 {
        self.x * o.x + self.z * o.z
    }

    fn norm_squared(self) -> f64 {
        self.x * self.x + self.z * self.z
    }
}

impl Mul<f64> for InPlane {
    type Output = InPlane;
    fn mul(self, k: f64) -> InPlane {
        InPlane {
            x: self.x * k,
            z: self.z * k,
        }
    }
}

impl Add for InPlane {
    type Output = InPlane;
    fn add(self, o: InPlane) -> InPlane {
        InPlane {
            x: self.x + o.x,
            z: self.z + o.z,
        }
    }
}

impl Add<InPlane> for Vec3 {
    type Output = Vec3;
    fn add(self, o: InPlane) -> Vec3 {
        Vec3::new(self.x + o.x, self.y, self.z + o.z)
    }
}

impl Sub<InPlane> for Vec3 {
    type Output = Vec3;
    fn sub(self, o: InPlane) -> Vec3 {
        Vec3::new(self.x - o.x, self.y, self.z - o.z)
    }
}

/// `a x b` (nalgebra's `cross` on `b = (x, 0, z)`).
fn cross_in_plane(a: &Vec3, b: InPlane) -> Vec3 {
    Vec3::new(a.y * b.z, a.z * b.x - a.x * b.z, -(a.y * b.x))
}

// W = [[1, 0, -s_th], [0, c_ph, s_ph c_th], [0, -s_ph, c_ph c_th]]: column 0 is e_x, row 0
// is e_x'. The products below leave out its structural zeros and ones and sum the other
// terms in nalgebra's order (`A x`: `(a_i0 x_0 + a_i1 x_1) + a_i2 x_2`).

/// `W v`.
fn w_mul(w: &Mat3, v: &Vec3) -> Vec3 {
    Vec3::new(
        v.x + w[(0, 2)] * v.z,
        w[(1, 1)] * v.y + w[(1, 2)] * v.z,
        w[(2, 1)] * v.y + w[(2, 2)] * v.z,
    )
}

/// `W' u`.
fn wt_mul(w: &Mat3, u: &Vec3) -> Vec3 {
    Vec3::new(
        u.x,
        w[(1, 1)] * u.y + w[(2, 1)] * u.z,
        w[(0, 2)] * u.x + w[(1, 2)] * u.y + w[(2, 2)] * u.z,
    )
}

impl Plant {
    /// A plant with the given (already validated) body parameters.
    ///
    /// A tip mass `m_t` on link 2 (mass `m_2`, length `l`) makes a body that still lies on the
    /// rod's axis: mass `m = m_2 + m_t`, CoM at `c = (m_2 l/2 + m_t l) / m` from joint 2 and
    /// transverse inertia about it `m_2 l^2/12 + m_2 (l/2 - c)^2 + m_t (l - c)^2` (parallel
    /// axes), no inertia about the axis, so the thin-rod formulas hold with these numbers.
    /// Without a tip mass they are exactly the rod's.
    pub fn new(params: BodyParams) -> Self {
        let (m2, l2, mt) = (params.m_2, params.l_2, params.m_tip);
        let rod_j2 = m2 * l2 * l2 / 12.0;
        let (m_2, c_2, j_2) = if mt == 0.0 {
            (m2, 0.5 * l2, rod_j2)
        } else {
            let m = m2 + mt;
            let c = (m2 * 0.5 * l2 + mt * l2) / m;
            let j = rod_j2 + m2 * (0.5 * l2 - c).powi(2) + mt * (l2 - c).powi(2);
            (m, c, j)
        };
        Plant {
            params,
            m_tot: params.m_u + params.m_1 + params.m_2 + mt,
            m_2,
            c_2,
            j_1: params.m_1 * params.l_1 * params.l_1 / 12.0,
            j_2,
            i_b: Mat3::from_diagonal(&Vec3::from(params.i_b)),
            r_0: Vec3::from(params.r_0),
        }
    }

    /// Total mass, kg.
    pub fn total_mass(&self) -> f64 {
        self.m_tot
    }

    fn arm(&self, q1: f64, q2: f64) -> ArmKinematics {
        self.arm_at(q1.sin_cos(), (q1 + q2).sin_cos())
    }

    /// [`Plant::arm`] from `(sin, cos)` of the rods' absolute angles `q1` and `q1 + q2`.
    fn arm_at(&self, (s1, c1): (f64, f64), (s2, c2): (f64, f64)) -> ArmKinematics {
        let p = &self.params;
        // e = Ry(s) [0,0,-1]; de/ds = e_y x e.
        let e1 = InPlane { x: -s1, z: -c1 };
        let e2 = InPlane { x: -s2, z: -c2 };
        let de1 = InPlane { x: -c1, z: s1 };
        let de2 = InPlane { x: -c2, z: s2 };
        let com1 = self.r_0 + (e1 * (0.5 * p.l_1)).vec();
        let com2 = self.r_0 + (e1 * p.l_1).vec() + (e2 * self.c_2).vec();
        let dc1 = [de1 * (0.5 * p.l_1), InPlane::ZERO];
        let dc2 = [de1 * p.l_1 + de2 * self.c_2, de2 * self.c_2];
        ArmKinematics {
            e: [e1, e2],
            c: [com1, com2],
            dc: [dc1, dc2],
        }
    }

    /// `M(xi)`, `h(xi, xi_dot)`, `G(xi)` in closed form (docs/model.md §3).
    ///
    /// Derived by Kane's method with body-axis Jacobians, which is equivalent to Lagrange's
    /// equations in these coordinates: for a CoM with body-axis velocity
    /// `u = R' p_dot - [c]x W eta_dot + dc/dq q_dot` the generalised inertia force is
    /// `J' m a` with `a` the velocity-product acceleration; for a body with angular velocity
    /// `Omega` and (body-axis) inertia `I`, `J_Omega' (I alpha + Omega x I Omega)`.
    pub fn dynamics(&self, xi: &Vec8, xi_dot: &Vec8) -> Dynamics {
        self.dynamics_at(&Pose::new(xi, xi_dot))
    }

    /// [`Plant::dynamics`] at a state whose parameter-free kinematics are already computed:
    /// the same operations in the same order, so the same bits.
    ///
    /// The products with `W`'s structural zeros and ones and with the arm plane's `y = 0`
    /// (`InPlane`) are written out by hand: every other term is computed as nalgebra's
    /// generic expressions of docs/model.md §3.2 compute it, in the same order, so the bits
    /// are theirs (`tests/plant.rs` pins this against those expressions); a left-out
    /// `x * 0` can only decide the sign of an exact zero.
    pub fn dynamics_at(&self, pose: &Pose) -> Dynamics {
        let p = &self.params;
        let Pose {
            r,
            w,
            q_trig,
            omega,
            alpha,
            xi_dot,
        } = *pose;
        let arm = self.arm_at(q_trig[0], q_trig[1]);
        let [c1, c2] = arm.c;
        let [e1, e2] = arm.e;
        let [dc1, dc2] = arm.dc;
        let (m1, m2) = (p.m_1, self.m_2);
        let (j1, j2) = (self.j_1, self.j_2);
        let cm = c1 * m1 + c2 * m2;
        // W's entries that are not structural zeros or ones (see `w_mul`).
        let (w11, w21) = (w[(1, 1)], w[(2, 1)]);

        let mut m = Mat8::zeros();
        // p-p: every body translates with the base.
        for k in 0..3 {
            m[(k, k)] = self.m_tot;
        }
        // p-eta: -R [cm]x W, column j of [cm]x W being cm x w_j: cm x e_x = (0, cm_z, -cm_y)
        // (so R's column 0 drops out), w_1 = (0, c_ph, -s_ph).
        let pe = [
            -(r.column(1) * cm.z + r.column(2) * -cm.y),
            -(r * Vec3::new(cm.y * w21 - cm.z * w11, -(cm.x * w21), cm.x * w11)),
            -(r * cm.cross(&w.column(2).into_owned())),
        ];
        for (j, col) in pe.iter().enumerate() {
            m.fixed_view_mut::<3, 1>(0, 3 + j).copy_from(col);
            m.fixed_view_mut::<1, 3>(3 + j, 0)
                .copy_from(&col.transpose());
        }
        // p-q: R (m_1 dc_1/dq_j + m_2 dc_2/dq_j) (dc_1/dq_2 = 0; R's column 1 drops out).
        let mdc = [dc1[0] * m1 + dc2[0] * m2, dc2[1] * m2];
        for (j, v) in mdc.iter().enumerate() {
            let col = r.column(0) * v.x + r.column(2) * v.z;
            m.fixed_view_mut::<3, 1>(0, 6 + j).copy_from(&col);
            m.fixed_view_mut::<1, 3>(6 + j, 0)
                .copy_from(&col.transpose());
        }
        // eta-eta: W' I_O W with I_O = I_b + I_1 + I_2 + m_1 [c_1]x'[c_1]x + m_2 [c_2]x'[c_2]x
        // the composite inertia about the base origin (symmetric), summed entry by entry in
        // this order. I_b is diagonal; the rods' I_i = J_i (I - e_i e_i') have e_y = 0: J_i on
        // (1, 1), nothing else on row/column 1; [c]x'[c]x = |c|^2 I - c c'. Off the diagonal
        // `0 - x` is kept: it is never `-0`, so the `+0`s left out (I_b's, the rods') would
        // not change it.
        let ib = Vec3::from(p.i_b);
        let (nc1, nc2) = (c1.norm_squared(), c2.norm_squared());
        let io00 = ib.x
            + (1.0 - e1.x * e1.x) * j1
            + (1.0 - e2.x * e2.x) * j2
            + (nc1 - c1.x * c1.x) * m1
            + (nc2 - c2.x * c2.x) * m2;
        let io11 = ib.y + j1 + j2 + (nc1 - c1.y * c1.y) * m1 + (nc2 - c2.y * c2.y) * m2;
        let io22 = ib.z
            + (1.0 - e1.z * e1.z) * j1
            + (1.0 - e2.z * e2.z) * j2
            + (nc1 - c1.z * c1.z) * m1
            + (nc2 - c2.z * c2.z) * m2;
        let io01 = (0.0 - c1.x * c1.y) * m1 + (0.0 - c2.x * c2.y) * m2;
        let io02 = (0.0 - e1.x * e1.z) * j1
            + (0.0 - e2.x * e2.z) * j2
            + (0.0 - c1.x * c1.z) * m1
            + (0.0 - c2.x * c2.z) * m2;
        let io12 = (0.0 - c1.y * c1.z) * m1 + (0.0 - c2.y * c2.z) * m2;
        // (W' I_O) column by column, then (W' I_O) W row by row: row i is (W' (W' I_O)_i.')'.
        let wt_io = Mat3::from_columns(&[
            wt_mul(&w, &Vec3::new(io00, io01, io02)),
            wt_mul(&w, &Vec3::new(io01, io11, io12)),
            wt_mul(&w, &Vec3::new(io02, io12, io22)),
        ]);
        for i in 0..3 {
            let row = wt_mul(&w, &wt_io.row(i).transpose());
            m.fixed_view_mut::<1, 3>(3 + i, 3)
                .copy_from(&row.transpose());
        }
        // eta-q: W' (m_1 c_1 x dc_1/dq1 + m_2 c_2 x dc_2/dq1 + (J_1 + J_2) e_y) and
        // W' (m_2 c_2 x dc_2/dq2 + J_2 e_y). `J e_y` adds `+0` (`0 J`) to x and z: kept, it
        // makes the zeros of `c_y = 0` positive.
        let add_jey = |u: Vec3, j: f64| Vec3::new(u.x + 0.0, u.y + j, u.z + 0.0);
        let u1 = cross_in_plane(&c1, dc1[0]) * m1 + cross_in_plane(&c2, dc2[0]) * m2;
        let u1 = add_jey(add_jey(u1, j1), j2);
        let u2 = add_jey(cross_in_plane(&c2, dc2[1]) * m2, j2);
        let eq = [wt_mul(&w, &u1), wt_mul(&w, &u2)];
        for (j, col) in eq.iter().enumerate() {
            m.fixed_view_mut::<3, 1>(3, 6 + j).copy_from(col);
            m.fixed_view_mut::<1, 3>(6 + j, 3)
                .copy_from(&col.transpose());
        }
        // q-q (e_y' I_i e_y = J_i since the rods are perpendicular to e_y)
        let m66 = m1 * dc1[0].norm_squared() + m2 * dc2[0].norm_squared() + j1 + j2;
        let m67 = m2 * dc2[0].dot_in_plane(dc2[1]) + j2;
        let m77 = m2 * dc2[1].norm_squared() + j2;
        m[(6, 6)] = m66;
        m[(6, 7)] = m67;
        m[(7, 6)] = m67;
        m[(7, 7)] = m77;

        // Velocity-product terms (xi_ddot = 0); omega and alpha are in the pose.
        let (ds1, ds2) = (xi_dot[6], xi_dot[6] + xi_dot[7]);
        let cdot1 = dc1[0] * xi_dot[6];
        let cdot2 = dc2[0] * xi_dot[6] + dc2[1] * xi_dot[7];
        // d/dt (de/ds) = -s_dot e
        let cdd1 = e1 * (-0.5 * p.l_1 * ds1 * ds1);
        let cdd2 = e1 * (-p.l_1 * ds1 * ds1) + e2 * (-self.c_2 * ds2 * ds2);
        let acc = |c: &Vec3, cdot: InPlane, cdd: InPlane| {
            omega.cross(&omega.cross(c)) + cross_in_plane(&omega, cdot) * 2.0 + alpha.cross(c) + cdd
        };
        let f1 = acc(&c1, cdot1, cdd1) * m1;
        let f2 = acc(&c2, cdot2, cdd2) * m2;
        // Omega_i = omega + s_i_dot e_y, and alpha + omega x (s_i_dot e_y).
        let om1 = Vec3::new(omega.x, omega.y + ds1, omega.z);
        let om2 = Vec3::new(omega.x, omega.y + ds2, omega.z);
        let spin = |ds: f64| Vec3::new(alpha.x - omega.z * ds, alpha.y, alpha.z + omega.x * ds);
        // I_b is diagonal.
        let n0 = ib.component_mul(&alpha) + omega.cross(&ib.component_mul(&omega));
        // Thin rod: I v = J (v - e (e . v)), cheaper than the 3x3 product.
        let rod = |j: f64, e: InPlane, v: Vec3| (v - e * e.dot(&v)) * j;
        let n1 = rod(j1, e1, spin(ds1)) + om1.cross(&rod(j1, e1, om1));
        let n2 = rod(j2, e2, spin(ds2)) + om2.cross(&rod(j2, e2, om2));
        let mut h = Vec8::zeros();
        h.fixed_rows_mut::<3>(0).copy_from(&(r * (f1 + f2)));
        h.fixed_rows_mut::<3>(3)
            .copy_from(&wt_mul(&w, &(c1.cross(&f1) + c2.cross(&f2) + n0 + n1 + n2)));
        h[6] = dc1[0].dot(&f1) + dc2[0].dot(&f2) + n1.y + n2.y;
        h[7] = dc2[1].dot(&f2) + n2.y;

        // Gravity: J' (m g R' e_z) for every body.
        let gb = r.row(2).transpose() * p.g;
        let mut g = Vec8::zeros();
        g[2] = self.m_tot * p.g;
        g.fixed_rows_mut::<3>(3)
            .copy_from(&wt_mul(&w, &cm.cross(&gb)));
        g[6] = mdc[0].dot(&gb);
        g[7] = mdc[1].dot(&gb);

        Dynamics { m, h, g }
    }

    /// Kinetic energy `T`, J, computed from the body velocities directly (not from `M`), so
    /// that it is an independent check of `M`.
    pub fn kinetic_energy(&self, xi: &Vec8, xi_dot: &Vec8) -> f64 {
        let p = &self.params;
        let r = rotation(xi[3], xi[4], xi[5]);
        let w = euler_rate_matrix(xi[3], xi[4]);
        let omega = w * Vec3::new(xi_dot[3], xi_dot[4], xi_dot[5]);
        let arm = self.arm(xi[6], xi[7]);
        let pdot_b = r.transpose() * Vec3::new(xi_dot[0], xi_dot[1], xi_dot[2]);
        let qd = [xi_dot[6], xi_dot[6] + xi_dot[7]];
        let mut t = 0.5 * p.m_u * pdot_b.norm_squared() + 0.5 * omega.dot(&(self.i_b * omega));
        let masses = [p.m_1, self.m_2];
        let js = [self.j_1, self.j_2];
        for i in 0..2 {
            let cdot = arm.dc[i][0].vec() * xi_dot[6] + arm.dc[i][1].vec() * xi_dot[7];
            let v = pdot_b + omega.cross(&arm.c[i]) + cdot;
            let om = omega + Vec3::y() * qd[i];
            // thin rod: J (|om|^2 - (om . e)^2)
            let along = om.dot(&arm.e[i].vec());
            t += 0.5 * masses[i] * v.norm_squared()
                + 0.5 * js[i] * (om.norm_squared() - along * along);
        }
        t
    }

    /// Potential energy `V = g (m_u z + sum m_i p_ci_z)`, J.
    pub fn potential_energy(&self, xi: &Vec8) -> f64 {
        let p = &self.params;
        let r = rotation(xi[3], xi[4], xi[5]);
        let arm = self.arm(xi[6], xi[7]);
        let cm = arm.c[0] * p.m_1 + arm.c[1] * self.m_2;
        p.g * (self.m_tot * xi[2] + (r * cm).z)
    }

    /// Total mechanical energy `T + V`, J.
    pub fn energy(&self, s: &State) -> f64 {
        self.kinetic_energy(&s.xi, &s.xi_dot) + self.potential_energy(&s.xi)
    }

    /// `xi_ddot = M^-1 (f - h - G)` for the total generalised force `f = tau + d_ext`.
    /// `None` if `M` is not numerically positive definite (a non-finite state).
    pub fn acceleration(&self, xi: &Vec8, xi_dot: &Vec8, f: &Vec8) -> Option<Vec8> {
        let d = self.dynamics(xi, xi_dot);
        Some(MassFactor::new(&d.m)?.solve(&(f - d.h - d.g)))
    }

    /// One classical RK4 step of length `dt` from time `t`. The control `tau` is held over
    /// the step (zero-order hold); the disturbance `d_ext(t)` is evaluated at the stage times.
    pub fn rk4_step(
        &self,
        s: &State,
        t: f64,
        dt: f64,
        tau: &Vec8,
        d_ext: impl FnMut(f64) -> Vec8,
    ) -> Option<State> {
        self.rk4_step_from(s, t, dt, tau, d_ext, None)
    }

    /// [`Plant::rk4_step`] with the first-stage acceleration `k1` supplied when the caller
    /// already has it (the controller factorised `M` at this very state).
    pub fn rk4_step_from(
        &self,
        s: &State,
        t: f64,
        dt: f64,
        tau: &Vec8,
        mut d_ext: impl FnMut(f64) -> Vec8,
        k1: Option<Vec8>,
    ) -> Option<State> {
        self.rk4_step_with(s, t, dt, |t, _| tau + d_ext(t), k1)
    }

    /// [`Plant::rk4_step_from`] with the whole generalised force a function `force(t, xi)`
    /// of the stage's time and coordinates (rotor thrust fixed in the body frame maps into
    /// the coordinates at each stage's attitude).
    pub fn rk4_step_with(
        &self,
        s: &State,
        t: f64,
        dt: f64,
        mut force: impl FnMut(f64, &Vec8) -> Vec8,
        k1: Option<Vec8>,
    ) -> Option<State> {
        let mut deriv = |t: f64, xi: &Vec8, xi_dot: &Vec8| -> Option<Vec8> {
            self.acceleration(xi, xi_dot, &force(t, xi))
        };
        let h2 = 0.5 * dt;
        let k1v = s.xi_dot;
        let k1a = match k1 {
            Some(a) => a,
            None => deriv(t, &s.xi, &s.xi_dot)?,
        };
        let x2 = s.xi + k1v * h2;
        let v2 = s.xi_dot + k1a * h2;
        let k2a = deriv(t + h2, &x2, &v2)?;
        let x3 = s.xi + v2 * h2;
        let v3 = s.xi_dot + k2a * h2;
        let k3a = deriv(t + h2, &x3, &v3)?;
        let x4 = s.xi + v3 * dt;
        let v4 = s.xi_dot + k3a * dt;
        let k4a = deriv(t + dt, &x4, &v4)?;
        let sixth = dt / 6.0;
        Some(State {
            xi: s.xi + (k1v + v2 * 2.0 + v3 * 2.0 + v4) * sixth,
            xi_dot: s.xi_dot + (k1a + k2a * 2.0 + k3a * 2.0 + k4a) * sixth,
        })
    }
}

/// Body-to-world rotation `R = Rz(psi) Ry(theta) Rx(phi)`.
pub fn rotation(phi: f64, theta: f64, psi: f64) -> Mat3 {
    nalgebra::Rotation3::from_euler_angles(phi, theta, psi).into_inner()
}

/// `W(phi, theta)` with `omega_b = W [phi_dot, theta_dot, psi_dot]`.
pub fn euler_rate_matrix(phi: f64, theta: f64) -> Mat3 {
    let (sph, cph) = phi.sin_cos();
    let (sth, cth) = theta.sin_cos();
    Mat3::new(1.0, 0.0, -sth, 0.0, cph, sph * cth, 0.0, -sph, cph * cth)
}
