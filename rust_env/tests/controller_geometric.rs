//! The geometric cascade (law `geometric`, docs/model.md §5): its thrust and attitude
//! command against a hand computation, and closed-loop flights.

use nalgebra::Rotation3;
use uam_env::controller::{ControlLaw, Geometric, GeometricGains, Law, LawInput, Overrides};
use uam_env::plant::{euler_rate_matrix, rotation, Dynamics};
use uam_env::reference::RefSample;
use uam_env::{EstimatorKind, Scenario, Sim, Vec8};

mod common;
use common::hand_mass_matrix;

type V3 = nalgebra::Vector3<f64>;

const GAINS: GeometricGains = GeometricGains {
    position_omega: 5.0,
    position_zeta: 0.8,
    attitude_omega: 18.0,
    attitude_zeta: 0.9,
    joint_omega: 11.0,
    joint_zeta: 1.2,
    predict_latency: true,
};

/// One state by hand: the position and joint PD, the desired force through the model rows
/// (attitude acceleration left out), `T = f_d . z_b`, `R_d e_z` along `f_d` with the
/// reference yaw, and, with the vehicle rotated by 0.1 rad about its body x axis from
/// `R_d` and at rest, `e_R = (sin 0.1, 0, 0)` and the Euler accelerations
/// `W^-1 (-kR e_R - kOmega e_Omega)`.
#[test]
fn geometric_thrust_and_attitude_by_hand() {
    let m = hand_mass_matrix();
    let dy = Dynamics {
        m,
        h: Vec8::from([0.13, -0.27, 0.41, -0.052, 0.066, -0.018, 0.091, -0.033]),
        g: Vec8::from([0.0, 0.0, 21.7, 0.12, -0.43, 0.0071, -0.86, 0.24]),
    };
    let d_hat_prev = Vec8::from([0.71, -0.38, 1.9, 0.043, -0.067, 0.029, -0.11, 0.085]);
    let psi_d = 0.4;
    let r = RefSample {
        xi: Vec8::from([0.4, -1.3, 2.2, 0.0, 0.0, psi_d, 1.2, -0.45]),
        xi_dot: Vec8::from([0.8, 0.25, 1.0, 0.0, 0.0, 0.0, -0.6, 0.9]),
        xi_ddot: Vec8::from([-0.37, 0.58, 0.0, 0.0, 0.0, 0.0, 0.95, -0.29]),
    };
    let e_p = [0.31, -0.47, 0.12];
    let v_p = [-0.52, 0.36, 0.91];
    let e_q = [0.74, -0.19];
    let v_q = [0.44, 0.68];
    // By hand: a_p, a_q, then f_d = h_p + G_p + M_pp a_p + M_pq a_q - d_hat_p.
    let (kx, kv) = (25.0, 2.0 * 0.8 * 5.0);
    let (kq, kqd) = (121.0, 2.0 * 1.2 * 11.0);
    let a_p: Vec<f64> = (0..3)
        .map(|k| r.xi_ddot[k] + kx * e_p[k] + kv * v_p[k])
        .collect();
    let a_q: Vec<f64> = (0..2)
        .map(|k| r.xi_ddot[6 + k] + kq * e_q[k] + kqd * v_q[k])
        .collect();
    let f: Vec<f64> = (0..3)
        .map(|i| {
            dy.h[i] + dy.g[i] - d_hat_prev[i]
                + (0..3).map(|j| m[(i, j)] * a_p[j]).sum::<f64>()
                + (0..2).map(|j| m[(i, 6 + j)] * a_q[j]).sum::<f64>()
        })
        .collect();
    let f = V3::new(f[0], f[1], f[2]);
    // R_d by its defining properties: R_d e_z = b3 = f / |f| and ZYX yaw psi_d.
    let b3 = f.normalize();
    // Positions and joints with the errors above; the attitude first level (f_d does not
    // depend on it), then R = R_d Rx(0.1), at rest.
    let mut xi = Vec8::zeros();
    for k in 0..3 {
        xi[k] = r.xi[k] - e_p[k];
    }
    xi[6] = r.xi[6] - e_q[0];
    xi[7] = r.xi[7] - e_q[1];
    let mut xi_dot = Vec8::zeros();
    for k in 0..3 {
        xi_dot[k] = r.xi_dot[k] - v_p[k];
    }
    xi_dot[6] = r.xi_dot[6] - v_q[0];
    xi_dot[7] = r.xi_dot[7] - v_q[1];
    let mut law = Geometric::new(&GAINS, f64::INFINITY, 1.2);
    let ov = Overrides::nominal(&Default::default());
    let probe = law.command(&LawInput {
        t: 0.0,
        reference: &r,
        xi: &xi,
        xi_dot: &xi_dot,
        dynamics: &dy,
        overrides: &ov,
        d_hat_prev: &d_hat_prev,
        dt: 1e-3,
    });
    let c = probe.geometric.unwrap();
    let rd = rotation(c.attitude.x, c.attitude.y, c.attitude.z);
    assert!((rd.column(2) - b3).norm() < 1e-12, "R_d e_z = f_d / |f_d|");
    assert_eq!(c.attitude.z, psi_d, "yaw is the reference's");
    for k in 0..3 {
        assert!((c.force[k] - f[k]).abs() < 1e-12, "f_d[{k}]");
    }
    let tilt = Rotation3::from_euler_angles(0.1, 0.0, 0.0).into_inner();
    let rot = rd * tilt;
    let (phi, theta, psi) = Rotation3::from_matrix_unchecked(rot).euler_angles();
    (xi[3], xi[4], xi[5]) = (phi, theta, psi);
    let out = law.command(&LawInput {
        t: 0.0,
        reference: &r,
        xi: &xi,
        xi_dot: &xi_dot,
        dynamics: &dy,
        overrides: &ov,
        d_hat_prev: &d_hat_prev,
        dt: 1e-3,
    });
    let g = out.geometric.unwrap();
    let z_b = rot.column(2).into_owned();
    assert!((g.thrust - f.dot(&z_b)).abs() < 1e-10, "T = f_d . z_b");
    assert!(
        (g.e_r - V3::new(0.1f64.sin(), 0.0, 0.0)).norm() < 1e-12,
        "e_R {:?}",
        g.e_r
    );
    assert!(
        g.e_omega.norm() < 1e-15,
        "at rest, no yaw rate: e_Omega = 0"
    );
    // At rest e_Omega = 0, so only the stiffness kR = 18^2 acts.
    let kr = 18.0 * 18.0;
    let alpha = V3::new(-kr * 0.1f64.sin(), 0.0, 0.0);
    let eta_ddot = euler_rate_matrix(phi, theta).try_inverse().unwrap() * alpha;
    for k in 0..3 {
        assert!(
            (out.terms.accel[3 + k] - eta_ddot[k]).abs() < 1e-9,
            "eta''[{k}] = {} but by hand {}",
            out.terms.accel[3 + k],
            eta_ddot[k]
        );
        assert!((out.terms.accel[k] - a_p[k]).abs() < 1e-12, "a_p[{k}]");
    }
    assert!((out.terms.accel[6] - a_q[0]).abs() < 1e-12);
    assert!((out.terms.accel[7] - a_q[1]).abs() < 1e-12);
    // The attitude rows of eps1 are against the command.
    for k in 0..3 {
        assert!((out.terms.eps1[3 + k] - (g.attitude[k] - xi[3 + k])).abs() < 1e-15);
    }
}

/// The thrust is clipped to the actuation's collective limit and flagged.
#[test]
fn geometric_thrust_is_clipped() {
    let dy = Dynamics {
        m: hand_mass_matrix(),
        h: Vec8::zeros(),
        g: Vec8::from([0.0, 0.0, 21.7, 0.0, 0.0, 0.0, 0.0, 0.0]),
    };
    let r = RefSample {
        xi: Vec8::zeros(),
        xi_dot: Vec8::zeros(),
        xi_ddot: Vec8::zeros(),
    };
    let mut law = Geometric::new(&GAINS, 10.0, 1.2);
    let out = law.command(&LawInput {
        t: 0.0,
        reference: &r,
        xi: &Vec8::zeros(),
        xi_dot: &Vec8::zeros(),
        dynamics: &dy,
        overrides: &Overrides::nominal(&Default::default()),
        d_hat_prev: &Vec8::zeros(),
        dt: 1e-3,
    });
    let g = out.geometric.unwrap();
    assert_eq!(g.thrust, 10.0);
    assert!(g.saturated);
}

/// On the ideal actuation with the exact model and the oracle, hovering with a heading
/// change and an offset start, the cascade converges (a wiring fault in the attitude loop
/// diverges within a second).
#[test]
fn geometric_converges_on_the_exact_model() {
    let mut sc = Scenario::paper()
        .started_on_reference()
        .with_estimator(EstimatorKind::Oracle);
    sc.controller.law = Law::Geometric;
    sc.sim.duration = 8.0;
    sc.initial.xi[0] += 0.2;
    sc.initial.xi[1] -= 0.1;
    sc.initial.xi[5] += 0.2;
    let mut sim = Sim::new(&sc).unwrap();
    let m = sim
        .run(&Overrides::nominal(&sc.controller), |_| {})
        .unwrap();
    assert_eq!(m.terminated, None);
    let (e1, _) = sim.true_errors();
    for k in [0, 1, 2, 5, 6, 7] {
        assert!(e1[k].abs() < 5e-3, "eps1[{k}] = {} at 8 s", e1[k]);
    }
}

/// The tilt-prioritised error (module docs, step 5): a level vehicle whose heading is 1.2 rad
/// off the reference's must tilt its body z towards `f_d` about the axis `z_b x b3_d`, as
/// if the heading were right. The body-frame `e_R` is minus that rotation, so its roll and
/// pitch part, taken to the world frame, is anti-parallel to `z_b x b3_d` with the size of
/// the tilt's sine. (Against the full `R_d` it would be turned by the heading error:
/// `cos 1.2 = 0.36`.)
#[test]
fn geometric_tilt_error_ignores_the_heading_error() {
    let m = hand_mass_matrix();
    let dy = Dynamics {
        m,
        h: Vec8::zeros(),
        g: Vec8::from([0.0, 0.0, 21.6, 0.0, 0.0, 0.0, 0.0, 0.0]),
    };
    let psi_d = 0.3;
    let r = RefSample {
        xi: Vec8::from([0.25, -0.15, 0.0, 0.0, 0.0, psi_d, 0.5, -0.4]),
        xi_dot: Vec8::zeros(),
        xi_ddot: Vec8::zeros(),
    };
    let mut xi = Vec8::zeros();
    xi[5] = psi_d + 1.2;
    xi[6] = r.xi[6];
    xi[7] = r.xi[7];
    let mut law = Geometric::new(&GAINS, f64::INFINITY, 1.2);
    let ov = Overrides::nominal(&Default::default());
    let out = law.command(&LawInput {
        t: 0.0,
        reference: &r,
        xi: &xi,
        xi_dot: &Vec8::zeros(),
        dynamics: &dy,
        overrides: &ov,
        d_hat_prev: &Vec8::zeros(),
        dt: 1e-3,
    });
    let g = out.geometric.unwrap();
    let rot = rotation(xi[3], xi[4], xi[5]);
    let z_b = rot.column(2).into_owned();
    let b3 = g.force.normalize();
    let axis = z_b.cross(&b3);
    let e_xy = rot * V3::new(g.e_r.x, g.e_r.y, 0.0);
    assert!(axis.norm() > 0.05, "a real tilt: {axis:?}");
    let cos = -e_xy.dot(&axis) / (e_xy.norm() * axis.norm());
    assert!(cos > 0.99, "tilt error along the tilt axis: cos {cos}");
    // |axis| = sin of the tilt; e_R's size is the same to second order in the heading.
    assert!(
        (e_xy.norm() - axis.norm()).abs() < 0.02 * axis.norm(),
        "{} vs {}",
        e_xy.norm(),
        axis.norm()
    );
    // The heading error is e_R's z part (about sin 1.2: R_d is tilted, the vehicle level).
    assert!((g.e_r.z - 1.2f64.sin()).abs() < 0.1, "e_R z {}", g.e_r.z);
}
