//! The desired trajectory (docs/model.md §4): the paper's values by hand, and exact derivatives.

use std::f64::consts::PI;

use uam_env::error::ConfigError;
use uam_env::reference::ReferenceConfig;
use uam_env::Vec8;

fn assert_close(a: &Vec8, b: &Vec8, tol: f64, what: &str) {
    for i in 0..8 {
        assert!(
            (a[i] - b[i]).abs() <= tol,
            "{what}[{i}]: {} vs {} (tol {tol})",
            a[i],
            b[i]
        );
    }
}

#[test]
fn paper_reference_at_t0_starts_at_rest_offsets_with_hand_velocities() {
    let r = ReferenceConfig::default().eval(0.0);
    let w_xy = PI / 9.5;
    let w_q = PI / 5.0;
    assert_close(
        &r.xi,
        &Vec8::from([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, -0.5]),
        1e-15,
        "xi",
    );
    assert_close(
        &r.xi_dot,
        &Vec8::from([w_xy, w_xy, 1.0, 0.0, 0.0, 0.0, 0.5 * w_q, 0.5 * w_q]),
        1e-15,
        "xi_dot",
    );
    assert_close(&r.xi_ddot, &Vec8::zeros(), 1e-15, "xi_ddot");
}

#[test]
fn paper_reference_at_quarter_periods_matches_hand_values() {
    // t = 4.75 s: pi t / 9.5 = pi / 2, so x = y = 1, at rest, with acceleration -(pi/9.5)^2.
    let r = ReferenceConfig::default().eval(4.75);
    let w_xy = PI / 9.5;
    for k in 0..2 {
        assert!((r.xi[k] - 1.0).abs() < 1e-15);
        assert!(r.xi_dot[k].abs() < 1e-15);
        assert!((r.xi_ddot[k] + w_xy * w_xy).abs() < 1e-15);
    }
    assert_eq!(r.xi[2], 4.75);
    assert_eq!(r.xi_dot[2], 1.0);
    assert_eq!(r.xi_ddot[2], 0.0);
    for k in 3..6 {
        assert_eq!((r.xi[k], r.xi_dot[k], r.xi_ddot[k]), (0.0, 0.0, 0.0));
    }

    // t = 2.5 s: pi t / 5 = pi / 2, so q = [1.5, 0], at rest, with acceleration -0.5 (pi/5)^2.
    let r = ReferenceConfig::default().eval(2.5);
    let w_q = PI / 5.0;
    assert!((r.xi[6] - 1.5).abs() < 1e-15);
    assert!(r.xi[7].abs() < 1e-15);
    for k in 6..8 {
        assert!(r.xi_dot[k].abs() < 1e-15);
        assert!((r.xi_ddot[k] + 0.5 * w_q * w_q).abs() < 1e-15);
    }
    // x(2.5) = sin(2.5 pi / 9.5) = sin(5 pi / 19).
    assert!((r.xi[0] - (5.0 * PI / 19.0).sin()).abs() < 1e-15);
}

fn general_config() -> ReferenceConfig {
    ReferenceConfig {
        xy_amp: [0.8, -1.3],
        xy_omega: [0.7, 1.9],
        xy_phase: [0.3, -2.0],
        z_rate: -0.4,
        yaw_amp: 0.6,
        yaw_omega: 1.1,
        joint_offset: [0.2, -0.1],
        joint_amp: [0.9, 0.35],
        joint_omega: [2.3, 0.45],
    }
}

#[test]
fn derivatives_equal_central_differences_of_the_trajectory() {
    let h = 1e-5;
    for cfg in [ReferenceConfig::default(), general_config()] {
        for i in 0..200 {
            let t = -3.0 + 0.23 * i as f64;
            let (m, c, p) = (cfg.eval(t - h), cfg.eval(t), cfg.eval(t + h));
            let v_fd = (p.xi - m.xi) / (2.0 * h);
            let a_fd = (p.xi_dot - m.xi_dot) / (2.0 * h);
            // The second difference needs a wider step: its rounding error grows as eps / h^2.
            let h2 = 1e-4;
            let (m2, p2) = (cfg.eval(t - h2), cfg.eval(t + h2));
            let a_fd2 = (p2.xi - 2.0 * c.xi + m2.xi) / (h2 * h2);
            assert_close(&c.xi_dot, &v_fd, 1e-8, "xi_dot");
            assert_close(&c.xi_ddot, &a_fd, 1e-8, "xi_ddot");
            assert_close(&c.xi_ddot, &a_fd2, 1e-5, "xi_ddot (second difference)");
        }
    }
}

#[test]
fn yaw_and_phase_options_enter_the_trajectory() {
    let cfg = general_config();
    let t = 1.7;
    let r = cfg.eval(t);
    assert!((r.xi[5] - 0.6 * (1.1 * t).sin()).abs() < 1e-15);
    assert!((r.xi[1] + 1.3 * (1.9 * t - 2.0).sin()).abs() < 1e-15);
    assert!((r.xi[2] + 0.4 * t).abs() < 1e-15);
    assert_eq!((r.xi[3], r.xi[4]), (0.0, 0.0));
}

#[test]
fn non_finite_fields_are_rejected_by_name() {
    let mut c = ReferenceConfig::default();
    assert_eq!(c.validate("reference"), Ok(()));
    c.z_rate = f64::NAN;
    let e = c.validate("reference").unwrap_err();
    assert_eq!(e.field(), "reference.z_rate");
    assert!(matches!(e, ConfigError::NotFinite { .. }));

    let mut c = ReferenceConfig::default();
    c.joint_omega[1] = f64::INFINITY;
    assert_eq!(
        c.validate("reference").unwrap_err().field(),
        "reference.joint_omega[1]"
    );
}

#[test]
fn config_round_trips_through_toml_and_json() {
    for cfg in [ReferenceConfig::default(), general_config()] {
        let toml_text = toml::to_string(&cfg).unwrap();
        assert_eq!(toml::from_str::<ReferenceConfig>(&toml_text).unwrap(), cfg);
        let json = serde_json::to_string(&cfg).unwrap();
        assert_eq!(serde_json::from_str::<ReferenceConfig>(&json).unwrap(), cfg);
    }
    // Missing fields take the paper's values; unknown fields are errors.
    let partial: ReferenceConfig = toml::from_str("z_rate = 0.5").unwrap();
    assert_eq!(
        partial,
        ReferenceConfig {
            z_rate: 0.5,
            ..ReferenceConfig::default()
        }
    );
    assert!(toml::from_str::<ReferenceConfig>("z_speed = 0.5").is_err());
    assert!(serde_json::from_str::<ReferenceConfig>(r#"{"z_speed": 0.5}"#).is_err());
}
