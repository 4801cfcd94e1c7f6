//! Physics checks of the plant against independent evaluations (docs/model.md §1–3).

use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uam_env::plant::{euler_rate_matrix, rotation, BodyParams, Plant, State};
use uam_env::{Mat8, Vec8};

fn random_state(rng: &mut ChaCha8Rng) -> (Vec8, Vec8) {
    let mut xi = Vec8::zeros();
    let mut xi_dot = Vec8::zeros();
    for k in 0..8 {
        xi[k] = rng.gen_range(-1.0..1.0);
        xi_dot[k] = rng.gen_range(-2.0..2.0);
    }
    xi[4] = rng.gen_range(-1.2..1.2);
    xi[6] = rng.gen_range(-3.0..3.0);
    xi[7] = rng.gen_range(-3.0..3.0);
    (xi, xi_dot)
}

fn rx(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}
fn ry(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}
fn rz(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// World poses of the three bodies built from docs/model.md §2 literally: (CoM, orientation).
fn poses(p: &BodyParams, xi: &Vec8) -> [(Vector3<f64>, Matrix3<f64>); 3] {
    let r = rz(xi[5]) * ry(xi[4]) * rx(xi[3]);
    let pos = Vector3::new(xi[0], xi[1], xi[2]);
    let r0 = Vector3::from(p.r_0);
    let down = Vector3::new(0.0, 0.0, -1.0);
    let e1 = ry(xi[6]) * down;
    let e2 = ry(xi[6] + xi[7]) * down;
    let c1 = r0 + e1 * (p.l_1 / 2.0);
    let c2 = r0 + e1 * p.l_1 + e2 * (p.l_2 / 2.0);
    [
        (pos, r),
        (pos + r * c1, r * ry(xi[6])),
        (pos + r * c2, r * ry(xi[6] + xi[7])),
    ]
}

/// Kinetic energy from body velocities obtained by central differences of the world poses
/// along `xi_dot` (independent of the closed-form Jacobians in the crate).
fn kinetic_energy_by_poses(p: &BodyParams, xi: &Vec8, xi_dot: &Vec8) -> f64 {
    let eps = 1e-6;
    let a = poses(p, &(xi + xi_dot * eps));
    let b = poses(p, &(xi - xi_dot * eps));
    let c = poses(p, xi);
    let masses = [p.m_u, p.m_1, p.m_2];
    let inertia = [
        Matrix3::from_diagonal(&Vector3::from(p.i_b)),
        Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 0.0)) * (p.m_1 * p.l_1 * p.l_1 / 12.0),
        Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 0.0)) * (p.m_2 * p.l_2 * p.l_2 / 12.0),
    ];
    let mut t = 0.0;
    for k in 0..3 {
        let v = (a[k].0 - b[k].0) / (2.0 * eps);
        // Body-frame angular velocity: [omega]x = R' R_dot.
        let rdot = (a[k].1 - b[k].1) / (2.0 * eps);
        let w = c[k].1.transpose() * rdot;
        let om = Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
        t += 0.5 * masses[k] * v.norm_squared() + 0.5 * om.dot(&(inertia[k] * om));
    }
    t
}

fn rel(a: f64, b: f64, scale: f64) -> f64 {
    (a - b).abs() / scale.max(1e-12)
}

#[test]
fn rotation_is_zyx_euler() {
    let (phi, theta, psi) = (0.3, -0.7, 1.9);
    let expected = rz(psi) * ry(theta) * rx(phi);
    assert!((rotation(phi, theta, psi) - expected).norm() < 1e-14);
    // omega_b = W eta_dot matches R' R_dot.
    let eta = Vector3::new(phi, theta, psi);
    let rate = Vector3::new(0.4, -1.1, 0.8);
    let eps = 1e-6;
    let rp = rotation(
        eta[0] + eps * rate[0],
        eta[1] + eps * rate[1],
        eta[2] + eps * rate[2],
    );
    let rm = rotation(
        eta[0] - eps * rate[0],
        eta[1] - eps * rate[1],
        eta[2] - eps * rate[2],
    );
    let w = expected.transpose() * (rp - rm) / (2.0 * eps);
    let om = Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
    assert!((om - euler_rate_matrix(phi, theta) * rate).norm() < 1e-8);
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let plant = Plant::default();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..200 {
        let (xi, xi_dot) = random_state(&mut rng);
        let m = plant.dynamics(&xi, &xi_dot).m;
        assert!((m - m.transpose()).norm() < 1e-14 * m.norm());
        let eig = m.symmetric_eigen().eigenvalues;
        assert!(eig.min() > 0.0, "eigenvalues {eig}");
    }
}

#[test]
fn kinetic_energy_matches_body_poses_and_mass_matrix() {
    let p = BodyParams::default();
    let plant = Plant::new(p);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for _ in 0..100 {
        let (xi, xi_dot) = random_state(&mut rng);
        let m = plant.dynamics(&xi, &xi_dot).m;
        let t_m = 0.5 * xi_dot.dot(&(m * xi_dot));
        let t_direct = plant.kinetic_energy(&xi, &xi_dot);
        let t_poses = kinetic_energy_by_poses(&p, &xi, &xi_dot);
        assert!(rel(t_m, t_direct, t_direct) < 1e-12, "{t_m} vs {t_direct}");
        assert!(rel(t_m, t_poses, t_poses) < 1e-7, "{t_m} vs {t_poses}");
    }
}

/// Central differences of `f` along each coordinate of `xi`.
fn central_gradient(f: impl Fn(&Vec8) -> f64, xi: &Vec8, eps: f64) -> Vec8 {
    Vec8::from_fn(|k, _| {
        let (mut a, mut b) = (*xi, *xi);
        a[k] += eps;
        b[k] -= eps;
        (f(&a) - f(&b)) / (2.0 * eps)
    })
}

#[test]
fn gravity_is_gradient_of_potential() {
    let plant = Plant::default();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..100 {
        let (xi, xi_dot) = random_state(&mut rng);
        let g = plant.dynamics(&xi, &xi_dot).g;
        let grad = central_gradient(|x| plant.potential_energy(x), &xi, 1e-6);
        for (k, &fd) in grad.iter().enumerate() {
            assert!(
                (g[k] - fd).abs() < 1e-7 * (1.0 + g.norm()),
                "G[{k}] {} vs {fd}",
                g[k]
            );
        }
    }
}

/// `h = M_dot xi_dot - dT/dxi` at `n` random states of the bodies `p`: against the kinetic
/// energy of independently differentiated body poses, and tightly against the crate's own T.
fn assert_coriolis_is_mdot_xidot_minus_dt_dxi(p: &BodyParams, seed: u64, n: usize) {
    let plant = Plant::new(*p);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let eps = 1e-6;
    for _ in 0..n {
        let (xi, xi_dot) = random_state(&mut rng);
        let h = plant.dynamics(&xi, &xi_dot).h;
        // M_dot xi_dot = d/de M(xi + e xi_dot) xi_dot
        let mp = plant.dynamics(&(xi + xi_dot * eps), &xi_dot).m;
        let mm = plant.dynamics(&(xi - xi_dot * eps), &xi_dot).m;
        let mdot_v = (mp - mm) * xi_dot / (2.0 * eps);
        let dt_dxi = central_gradient(|x| kinetic_energy_by_poses(p, x, &xi_dot), &xi, eps);
        let expected = mdot_v - dt_dxi;
        // dT/dxi through two nested central differences: truncation ~1e-5 of the scale.
        assert!(
            (h - expected).norm() < 2e-4 * (1.0 + expected.norm()),
            "h {h} vs {expected}"
        );
        let dt2 = central_gradient(|x| plant.kinetic_energy(x, &xi_dot), &xi, eps);
        let expected2 = mdot_v - dt2;
        assert!((h - expected2).norm() < 1e-7 * (1.0 + expected2.norm()));
    }
}

#[test]
fn coriolis_vector_is_mdot_xidot_minus_dt_dxi() {
    assert_coriolis_is_mdot_xidot_minus_dt_dxi(&BodyParams::default(), 4, 100);
}

#[test]
fn mdot_minus_2c_is_skew_symmetric() {
    // With C formed as the Christoffel matrix, N = M_dot - 2C is skew, hence
    // xi_dot' (M_dot xi_dot - 2 h) = 0 for every xi_dot: the power identity.
    let plant = Plant::default();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..100 {
        let (xi, xi_dot) = random_state(&mut rng);
        let d = plant.dynamics(&xi, &xi_dot);
        let eps = 1e-6;
        let mp = plant.dynamics(&(xi + xi_dot * eps), &xi_dot).m;
        let mm = plant.dynamics(&(xi - xi_dot * eps), &xi_dot).m;
        let mdot: Mat8 = (mp - mm) / (2.0 * eps);
        let power = xi_dot.dot(&(mdot * xi_dot - d.h * 2.0));
        let scale = xi_dot.norm_squared() * mdot.norm();
        assert!(power.abs() < 1e-7 * scale, "{power}");
    }
}

#[test]
fn energy_is_conserved_without_forces() {
    let plant = Plant::default();
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let (mut xi, mut xi_dot) = random_state(&mut rng);
    xi[4] = 0.3;
    xi_dot *= 0.5;
    let mut s = State { xi, xi_dot };
    let e0 = plant.energy(&s);
    let t0 = plant.kinetic_energy(&s.xi, &s.xi_dot);
    let dt = 1e-4;
    let zero = Vec8::zeros();
    let mut worst: f64 = 0.0;
    for k in 0..20_000 {
        s = plant
            .rk4_step(&s, k as f64 * dt, dt, &zero, |_| Vec8::zeros())
            .expect("finite");
        worst = worst.max((plant.energy(&s) - e0).abs());
    }
    let scale = e0.abs().max(t0);
    assert!(worst / scale < 1e-8, "relative drift {}", worst / scale);
    // It really moved: the test is not vacuous.
    assert!((s.xi - xi).norm() > 0.1);
}

#[test]
fn free_fall_accelerates_at_g() {
    let plant = Plant::default();
    let xi = Vec8::zeros();
    let a = plant
        .acceleration(&xi, &Vec8::zeros(), &Vec8::zeros())
        .unwrap();
    // The whole system falls at g, the arm does not move relative to the base.
    assert!((a[2] + 9.8).abs() < 1e-12);
    for k in [0, 1, 3, 4, 5, 6, 7] {
        assert!(a[k].abs() < 1e-12, "a[{k}] = {}", a[k]);
    }
}

// ------------------------------------------------------------------ unequal links

/// Bodies with no symmetry: unequal link masses and lengths (so swapping `m_1`/`m_2`,
/// `l_1`/`l_2` or `j_1`/`j_2` anywhere changes `M` and `G`), an offset attachment point and a
/// non-default `g`.
fn unequal() -> BodyParams {
    BodyParams {
        m_u: 1.3,
        i_b: [0.011, 0.023, 0.031],
        m_1: 0.42,
        m_2: 0.17,
        l_1: 0.27,
        l_2: 0.13,
        r_0: [0.02, -0.015, -0.06],
        g: 9.81,
        m_tip: 0.0,
    }
}

/// `V = g sum_k m_k z_k` over the three CoMs of [`poses`] (not the plant's potential).
fn potential_by_poses(p: &BodyParams, xi: &Vec8) -> f64 {
    let b = poses(p, xi);
    p.g * (p.m_u * b[0].0.z + p.m_1 * b[1].0.z + p.m_2 * b[2].0.z)
}

#[test]
fn gravity_with_unequal_links_is_the_gradient_of_an_independent_potential() {
    let p = unequal();
    let plant = Plant::new(p);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..100 {
        let (xi, xi_dot) = random_state(&mut rng);
        let g = plant.dynamics(&xi, &xi_dot).g;
        let v = potential_by_poses(&p, &xi);
        assert!((plant.potential_energy(&xi) - v).abs() < 1e-12 * (1.0 + v.abs()));
        let grad = central_gradient(|x| potential_by_poses(&p, x), &xi, 1e-6);
        for (k, &fd) in grad.iter().enumerate() {
            assert!(
                (g[k] - fd).abs() < 1e-8 * (1.0 + g.norm()),
                "G[{k}] {} vs dV/dxi {fd}",
                g[k]
            );
        }
    }
}

#[test]
fn mass_matrix_with_unequal_links_matches_the_kinetic_energy_of_body_poses_entrywise() {
    // T(v) = v' M v / 2, so M_kk = 2 T(e_k) and M_kl = T(e_k + e_l) - T(e_k) - T(e_l), with T
    // from the poses' finite-difference velocities: every entry is checked, not a quadratic
    // form that could hide compensating errors.
    let p = unequal();
    let plant = Plant::new(p);
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let unit = |k: usize| Vec8::from_fn(|i, _| if i == k { 1.0 } else { 0.0 });
    for _ in 0..30 {
        let (xi, xi_dot) = random_state(&mut rng);
        let m = plant.dynamics(&xi, &xi_dot).m;
        let t1: Vec<f64> = (0..8)
            .map(|k| kinetic_energy_by_poses(&p, &xi, &unit(k)))
            .collect();
        for k in 0..8 {
            for l in 0..8 {
                let want = if k == l {
                    2.0 * t1[k]
                } else {
                    kinetic_energy_by_poses(&p, &xi, &(unit(k) + unit(l))) - t1[k] - t1[l]
                };
                assert!(
                    (m[(k, l)] - want).abs() < 1e-8 * m.norm(),
                    "M[{k},{l}] = {} but from T {want}",
                    m[(k, l)]
                );
            }
        }
        let t = kinetic_energy_by_poses(&p, &xi, &xi_dot);
        assert!(rel(0.5 * xi_dot.dot(&(m * xi_dot)), t, t) < 1e-7);
        assert!(rel(plant.kinetic_energy(&xi, &xi_dot), t, t) < 1e-7);
    }
}

#[test]
fn coriolis_vector_with_unequal_links_is_mdot_xidot_minus_dt_dxi() {
    assert_coriolis_is_mdot_xidot_minus_dt_dxi(&unequal(), 9, 50);
}

#[test]
fn energy_is_conserved_without_forces_with_unequal_links() {
    let plant = Plant::new(unequal());
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    let (mut xi, mut xi_dot) = random_state(&mut rng);
    xi[4] = -0.4;
    xi_dot *= 0.5;
    let mut s = State { xi, xi_dot };
    let e0 = plant.energy(&s);
    let scale = e0.abs().max(plant.kinetic_energy(&s.xi, &s.xi_dot));
    let dt = 1e-4;
    let mut worst: f64 = 0.0;
    for k in 0..10_000 {
        s = plant
            .rk4_step(&s, k as f64 * dt, dt, &Vec8::zeros(), |_| Vec8::zeros())
            .expect("finite");
        worst = worst.max((plant.energy(&s) - e0).abs());
    }
    assert!(worst / scale < 1e-8, "relative drift {}", worst / scale);
    assert!((s.xi - xi).norm() > 0.1);
}

/// `cholesky_in_place` / `cholesky_solve` against nalgebra's Cholesky, bit for bit: SPD
/// matrices (mass matrices and random ones, some with exact zeros), and failures on
/// indefinite, singular and NaN ones.
#[test]
fn cholesky_replica_is_bit_identical_to_nalgebra() {
    use nalgebra::SMatrix;
    use uam_env::plant::{cholesky_in_place, cholesky_solve};
    fn check<const N: usize>(m: SMatrix<f64, N, N>, b: nalgebra::SVector<f64, N>) {
        let mut l = m;
        let ours = cholesky_in_place(&mut l).then(|| cholesky_solve(&l, &b));
        let theirs = m.cholesky().map(|c| c.solve(&b));
        match (ours, theirs) {
            (Some(x), Some(y)) => {
                for (a, e) in x.iter().zip(y.iter()) {
                    assert_eq!(a.to_bits(), e.to_bits(), "{m} {b}");
                }
            }
            (None, None) => {}
            (o, t) => panic!("{o:?} vs {t:?} for {m}"),
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let plant = Plant::default();
    for i in 0..2000 {
        let (xi, xi_dot) = random_state(&mut rng);
        let b = Vec8::from_fn(|_, _| rng.gen_range(-5.0..5.0));
        check(plant.dynamics(&xi, &xi_dot).m, b);
        let a = Mat8::from_fn(|_, _| {
            if rng.gen_bool(0.3) {
                0.0
            } else {
                rng.gen_range(-1.0..1.0)
            }
        });
        // SPD, indefinite (shifted) or with a zero pivot.
        let mut m = a * a.transpose() + Mat8::identity() * (i % 3) as f64;
        if i % 7 == 0 {
            m -= Mat8::identity() * 2.0;
        }
        if i % 11 == 0 {
            m[(3, 3)] = f64::NAN;
        }
        check(m, b);
        let m5 = m.fixed_view::<5, 5>(1, 2).into_owned();
        let m5 = m5 * m5.transpose() + nalgebra::Matrix5::identity() * (i % 2) as f64;
        check(m5, b.fixed_rows::<5>(0).into_owned());
    }
    check(Mat8::zeros(), Vec8::repeat(1.0));
}

// ------------------------------------------------------------------ the closed form's bits

/// `Plant::dynamics` written as plain nalgebra expressions (docs/model.md §3.2), as the crate
/// had it before the products with `W`'s and the arm plane's structural zeros were written
/// out by hand. Plant's derived parameters as `Plant::new` computes them.
fn reference_dynamics(p: &BodyParams, xi: &Vec8, xi_dot: &Vec8) -> (Mat8, Vec8, Vec8) {
    type Mat3 = Matrix3<f64>;
    type Vec3 = Vector3<f64>;
    let (m2, l2, mt) = (p.m_2, p.l_2, p.m_tip);
    let rod_j2 = m2 * l2 * l2 / 12.0;
    let (m_2, c_2, j_2) = if mt == 0.0 {
        (m2, 0.5 * l2, rod_j2)
    } else {
        let m = m2 + mt;
        let c = (m2 * 0.5 * l2 + mt * l2) / m;
        (
            m,
            c,
            rod_j2 + m2 * (0.5 * l2 - c).powi(2) + mt * (l2 - c).powi(2),
        )
    };
    let m_tot = p.m_u + p.m_1 + p.m_2 + mt;
    let j_1 = p.m_1 * p.l_1 * p.l_1 / 12.0;
    let i_b = Mat3::from_diagonal(&Vec3::from(p.i_b));
    let r_0 = Vec3::from(p.r_0);

    let (sph, cph) = xi[3].sin_cos();
    let (sth, cth) = xi[4].sin_cos();
    let (sps, cps) = xi[5].sin_cos();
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
    let omega = w * Vec3::new(dph, dth, dps);
    let alpha = Vec3::new(
        -cth * dth * dps,
        -sph * dph * dth + (cph * cth * dph - sph * sth * dth) * dps,
        -cph * dph * dth + (-sph * cth * dph - cph * sth * dth) * dps,
    );
    let (s1, c1) = xi[6].sin_cos();
    let (s2, c2) = (xi[6] + xi[7]).sin_cos();
    let e1 = Vec3::new(-s1, 0.0, -c1);
    let e2 = Vec3::new(-s2, 0.0, -c2);
    let de1 = Vec3::new(-c1, 0.0, s1);
    let de2 = Vec3::new(-c2, 0.0, s2);
    let c1 = r_0 + e1 * (0.5 * p.l_1);
    let c2 = r_0 + e1 * p.l_1 + e2 * c_2;
    let dc1 = [de1 * (0.5 * p.l_1), Vec3::zeros()];
    let dc2 = [de1 * p.l_1 + de2 * c_2, de2 * c_2];
    let (m1, m2) = (p.m_1, m_2);
    let skew_sq = |c: &Vec3| Mat3::identity() * c.norm_squared() - c * c.transpose();

    let i1 = (Mat3::identity() - e1 * e1.transpose()) * j_1;
    let i2 = (Mat3::identity() - e2 * e2.transpose()) * j_2;
    let ey = Vec3::y();
    let i1y = ey * j_1;
    let i2y = ey * j_2;
    let cm = c1 * m1 + c2 * m2;
    let mut m = Mat8::zeros();
    m.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(Mat3::identity() * m_tot));
    let cmx_w = Mat3::from_columns(&[
        cm.cross(&w.column(0).into_owned()),
        cm.cross(&w.column(1).into_owned()),
        cm.cross(&w.column(2).into_owned()),
    ]);
    let pe = -(r * cmx_w);
    m.fixed_view_mut::<3, 3>(0, 3).copy_from(&pe);
    m.fixed_view_mut::<3, 3>(3, 0).copy_from(&pe.transpose());
    for j in 0..2 {
        let col = r * (dc1[j] * m1 + dc2[j] * m2);
        m.fixed_view_mut::<3, 1>(0, 6 + j).copy_from(&col);
        m.fixed_view_mut::<1, 3>(6 + j, 0)
            .copy_from(&col.transpose());
    }
    let i_o = i_b + i1 + i2 + skew_sq(&c1) * m1 + skew_sq(&c2) * m2;
    let wt = w.transpose();
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&(wt * i_o * w));
    let eq = [
        wt * (c1.cross(&dc1[0]) * m1 + c2.cross(&dc2[0]) * m2 + i1y + i2y),
        wt * (c2.cross(&dc2[1]) * m2 + i2y),
    ];
    for (j, col) in eq.iter().enumerate() {
        m.fixed_view_mut::<3, 1>(3, 6 + j).copy_from(col);
        m.fixed_view_mut::<1, 3>(6 + j, 3)
            .copy_from(&col.transpose());
    }
    let m66 = m1 * dc1[0].norm_squared() + m2 * dc2[0].norm_squared() + j_1 + j_2;
    let m67 = m2 * dc2[0].dot(&dc2[1]) + j_2;
    let m77 = m2 * dc2[1].norm_squared() + j_2;
    m[(6, 6)] = m66;
    m[(6, 7)] = m67;
    m[(7, 6)] = m67;
    m[(7, 7)] = m77;

    let (ds1, ds2) = (xi_dot[6], xi_dot[6] + xi_dot[7]);
    let cdot1 = dc1[0] * xi_dot[6];
    let cdot2 = dc2[0] * xi_dot[6] + dc2[1] * xi_dot[7];
    let cdd1 = e1 * (-0.5 * p.l_1 * ds1 * ds1);
    let cdd2 = e1 * (-p.l_1 * ds1 * ds1) + e2 * (-c_2 * ds2 * ds2);
    let acc = |c: &Vec3, cdot: &Vec3, cdd: &Vec3| {
        omega.cross(&omega.cross(c)) + omega.cross(cdot) * 2.0 + alpha.cross(c) + cdd
    };
    let f1 = acc(&c1, &cdot1, &cdd1) * m1;
    let f2 = acc(&c2, &cdot2, &cdd2) * m2;
    let om1 = omega + ey * ds1;
    let om2 = omega + ey * ds2;
    let n0 = i_b * alpha + omega.cross(&(i_b * omega));
    let rod = |j: f64, e: &Vec3, v: Vec3| (v - e * e.dot(&v)) * j;
    let n1 = rod(j_1, &e1, alpha + omega.cross(&(ey * ds1))) + om1.cross(&rod(j_1, &e1, om1));
    let n2 = rod(j_2, &e2, alpha + omega.cross(&(ey * ds2))) + om2.cross(&rod(j_2, &e2, om2));
    let mut h = Vec8::zeros();
    h.fixed_rows_mut::<3>(0).copy_from(&(r * (f1 + f2)));
    h.fixed_rows_mut::<3>(3)
        .copy_from(&(wt * (c1.cross(&f1) + c2.cross(&f2) + n0 + n1 + n2)));
    h[6] = dc1[0].dot(&f1) + dc2[0].dot(&f2) + n1.y + n2.y;
    h[7] = dc2[1].dot(&f2) + n2.y;

    let gb = r.row(2).transpose() * p.g;
    let mut g = Vec8::zeros();
    g[2] = m_tot * p.g;
    g.fixed_rows_mut::<3>(3).copy_from(&(wt * cm.cross(&gb)));
    g[6] = (dc1[0] * m1 + dc2[0] * m2).dot(&gb);
    g[7] = (dc2[1] * m2).dot(&gb);
    (m, h, g)
}

/// The hand-written closed form gives the bits of the plain nalgebra expressions at generic
/// states: the terms left out are products with structural zeros, every other operation is
/// the same in the same order. At states with exact zeros (angles or rates exactly 0) those
/// dropped `x * 0` terms may decide the sign of an exact zero, so there `-0 == +0` is allowed.
#[test]
fn closed_form_is_bit_identical_to_the_plain_nalgebra_expressions() {
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let mut tip = unequal();
    tip.m_tip = 0.08;
    let planar_tip = BodyParams {
        m_tip: 0.05,
        ..BodyParams::default()
    };
    for p in [BodyParams::default(), unequal(), tip, planar_tip] {
        let plant = Plant::new(p);
        for i in 0..2000 {
            let mut xi = Vec8::from_fn(|_, _| rng.gen_range(-3.0..3.0));
            let mut xi_dot = Vec8::from_fn(|_, _| rng.gen_range(-10.0..10.0));
            let with_zeros = i % 10 == 0;
            if with_zeros {
                for v in xi.iter_mut().chain(xi_dot.iter_mut()) {
                    if rng.gen_bool(0.4) {
                        *v = if rng.gen_bool(0.5) { 0.0 } else { -0.0 };
                    }
                }
            }
            let d = plant.dynamics(&xi, &xi_dot);
            let (m, h, g) = reference_dynamics(&p, &xi, &xi_dot);
            let pairs = d.m.iter().zip(m.iter());
            let pairs = pairs.chain(d.h.iter().zip(h.iter()));
            for (k, (a, e)) in pairs.chain(d.g.iter().zip(g.iter())).enumerate() {
                let same = if with_zeros && *e == 0.0 {
                    *a == 0.0
                } else {
                    a.to_bits() == e.to_bits()
                };
                assert!(same, "entry {k}: {a:e} vs {e:e} at {xi} {xi_dot} ({p:?})");
            }
        }
    }
}
