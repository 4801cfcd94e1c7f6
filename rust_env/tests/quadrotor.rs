//! The quadrotor's thrust vectoring, checked against hand computation: the ZYX decomposition
//! of a force direction, the command filter's closed-form step response, the applied force
//! along body z in closed loop, and a closed-loop flight of the paper reference.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uam_env::actuation::vectoring::{
    collective_thrust, decompose, desired_force, vectored_command,
};
use uam_env::actuation::{ActuationConfig, CommandFilter};
use uam_env::estimator::EstimatorKind;
use uam_env::plant::{rotation, BodyParams, Plant};
use uam_env::types::{Vec3, Vec8};
use uam_env::{Overrides, Scenario, Sim};

fn m_tot_g() -> f64 {
    let b = BodyParams::default();
    (b.m_u + b.m_1 + b.m_2) * b.g
}

/// `R e_z` written out for ZYX angles (z up): independent of `plant::rotation`.
fn body_z_by_hand(phi: f64, theta: f64, psi: f64) -> Vec3 {
    let (sf, cf) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = psi.sin_cos();
    Vec3::new(cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf)
}

#[test]
fn decomposition_points_body_z_along_the_force() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let limit = 75f64.to_radians();
    for _ in 0..2000 {
        let w = m_tot_g();
        // Up to 60 degrees of tilt, any yaw.
        let f = Vec3::new(
            rng.gen_range(-1.5..1.5) * w,
            rng.gen_range(-1.5..1.5) * w,
            rng.gen_range(0.9..2.0) * w,
        );
        let psi = rng.gen_range(-3.1..3.1);
        let d = decompose(&f, psi, limit);
        assert!(!d.tilt_limited);
        let z = body_z_by_hand(d.phi, d.theta, psi);
        assert!((z - f / f.norm()).amax() < 1e-12, "{z} vs {}", f / f.norm());
        assert!((rotation(d.phi, d.theta, psi).column(2) - z).amax() < 1e-15);
        // At the commanded attitude T = F . z_b is |F|.
        let (t, clipped) = collective_thrust(&f, &z, 1e3);
        assert!(!clipped);
        assert!(
            (t - f.norm()).abs() < 1e-12 * f.norm(),
            "{t} vs {}",
            f.norm()
        );
    }
    // A worked case: F = m g [tan 30°, 0, 1] at psi = 0 is a pitch of +30° (nose down
    // accelerates +x), no roll; at psi = 90° (body y along world -x) the same F is a roll
    // of +30° (body z tilts towards -y_b = +x).
    let w = m_tot_g();
    let f = Vec3::new(w * 30f64.to_radians().tan(), 0.0, w);
    let d = decompose(&f, 0.0, limit);
    assert!((d.theta - 30f64.to_radians()).abs() < 1e-15 && d.phi.abs() < 1e-15);
    let d = decompose(&f, std::f64::consts::FRAC_PI_2, limit);
    assert!((d.phi - 30f64.to_radians()).abs() < 1e-15, "{}", d.phi);
    assert!(d.theta.abs() < 1e-15, "{}", d.theta);
}

#[test]
fn an_over_tilted_or_downward_force_is_put_on_the_tilt_cone_and_flagged() {
    let limit = 45f64.to_radians();
    for (f, psi) in [
        (Vec3::new(3.0, -1.0, 1.0), 0.4),
        (Vec3::new(-2.0, 5.0, -4.0), -1.2),
        (Vec3::new(0.0, 0.0, -9.0), 0.0),
    ] {
        let d = decompose(&f, psi, limit);
        assert!(d.tilt_limited);
        let z = body_z_by_hand(d.phi, d.theta, psi);
        assert!((z.z - limit.cos()).abs() < 1e-12, "tilt {}", z.z.acos());
        // Same azimuth as F (when F has one).
        let h = (f.x * f.x + f.y * f.y).sqrt();
        if h > 0.0 {
            let az = Vec3::new(f.x / h, f.y / h, 0.0);
            let zh = Vec3::new(z.x, z.y, 0.0) / limit.sin();
            assert!((zh - az).amax() < 1e-12, "{zh} vs {az}");
        }
    }
    assert!(decompose(&Vec3::zeros(), 0.0, limit).tilt_limited);
    // The thrust is clipped to [0, T_max] and says so.
    let z = Vec3::z();
    assert_eq!(
        collective_thrust(&Vec3::new(0.0, 0.0, -1.0), &z, 48.0),
        (0.0, true)
    );
    assert_eq!(
        collective_thrust(&Vec3::new(5.0, 0.0, 60.0), &z, 48.0),
        (48.0, true)
    );
    assert_eq!(
        collective_thrust(&Vec3::new(5.0, 0.0, 30.0), &z, 48.0),
        (30.0, false)
    );
}

#[test]
fn command_filter_step_is_the_critically_damped_second_order_response() {
    let (w, h, u) = (20.0, 1e-3, 0.3);
    let mut f = CommandFilter::new(w, h);
    f.reset_to(0.0);
    for k in 0..=2000 {
        let t = k as f64 * h;
        let (x, v, a) = f.output();
        let e = (-w * t).exp();
        // x = u (1 - (1 + w t) e^-wt), x' = u w^2 t e^-wt, x'' = u w^2 (1 - w t) e^-wt
        let (xe, ve, ae) = (
            u * (1.0 - (1.0 + w * t) * e),
            u * w * w * t * e,
            u * w * w * (1.0 - w * t) * e,
        );
        if k > 0 {
            assert!((x - xe).abs() < 1e-9, "t = {t}: x {x} vs {xe}");
            assert!((v - ve).abs() < 1e-9, "t = {t}: v {v} vs {ve}");
            assert!((a - ae).abs() < 1e-9, "t = {t}: a {a} vs {ae}");
        }
        f.step(u);
    }
    // From a moving state (after one step towards u) to -u:
    // e(t) = (e0 + (v1 + w e0) t) e^-wt, x'(t) = (v1 - w (v1 + w e0) t) e^-wt.
    let mut g = CommandFilter::new(w, h);
    g.reset_to(0.0);
    g.step(u);
    let (x1, v1, _) = g.output();
    assert!(v1 > 0.0);
    let e0 = x1 + u;
    for k in 1..=300 {
        g.step(-u);
        let t = k as f64 * h;
        let ex = (-w * t).exp();
        let xe = -u + (e0 + (v1 + w * e0) * t) * ex;
        let ve = (v1 - w * (v1 + w * e0) * t) * ex;
        let (x, v, _) = g.output();
        assert!((x - xe).abs() < 1e-9 && (v - ve).abs() < 1e-9, "t = {t}");
    }
}

#[test]
fn vectored_command_keeps_the_attitude_and_joint_accelerations_of_e16() {
    // tau = M a + b (b = h + G - d_hat). Sending T z_b on p instead, the vectored rows give
    // the accelerations a on the Euler angles and joints when the base feels T z_b: solve
    // M x = tau_v - b with the plant's own factorisation and compare x[3..] with a[3..].
    let plant = Plant::new(BodyParams::default());
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    for _ in 0..200 {
        let xi = Vec8::from_fn(|k, _| match k {
            3 | 4 => rng.gen_range(-0.5..0.5),
            _ => rng.gen_range(-2.0..2.0),
        });
        let xi_dot = Vec8::from_fn(|_, _| rng.gen_range(-1.0..1.0));
        let dynn = plant.dynamics(&xi, &xi_dot);
        let a = Vec8::from_fn(|_, _| rng.gen_range(-3.0..3.0));
        let b = dynn.h + dynn.g + Vec8::from_fn(|_, _| rng.gen_range(-1.0..1.0));
        let tau = dynn.m * a + b;
        // F by hand: the p rows of M a + b without roll and pitch accelerations.
        let mut a_no = a;
        a_no[3] = 0.0;
        a_no[4] = 0.0;
        let f_hand = dynn.m * a_no + b;
        let f = desired_force(&tau, &dynn.m, &a);
        assert!((f - Vec3::new(f_hand[0], f_hand[1], f_hand[2])).amax() < 1e-12);
        let thrust = rng.gen_range(5.0..40.0);
        let tau_v = vectored_command(&tau, &dynn.m, thrust, &xi);
        let z_b = body_z_by_hand(xi[3], xi[4], xi[5]);
        let p = Vec3::new(tau_v[0], tau_v[1], tau_v[2]);
        assert!((p - z_b * thrust).amax() < 1e-12);
        let x = dynn.m.cholesky().unwrap().solve(&(tau_v - b));
        for k in 3..8 {
            assert!((x[k] - a[k]).abs() < 1e-9, "row {k}: {} vs {}", x[k], a[k]);
        }
    }
}

/// The paper scenario from the reference, as a quadrotor without motor lag and with generous
/// limits, the oracle estimator.
fn lag_free_quadrotor(duration: f64) -> Scenario {
    let mut sc = Scenario::paper().started_on_reference();
    sc.sim.duration = duration;
    sc.estimator.kind = EstimatorKind::Oracle;
    sc.actuation = ActuationConfig {
        motor_time_constant_s: 0.0,
        servo_time_constant_s: 0.0,
        thrust_max_n: 1e3,
        servo_torque_max_nm: 1e3,
        ..ActuationConfig::quadrotor()
    };
    sc
}

#[test]
fn closed_loop_force_stays_along_body_z_and_the_law_tracks_the_commanded_attitude() {
    let sc = lag_free_quadrotor(10.0);
    let mut sim = Sim::new(&sc).unwrap();
    assert_eq!(sim.commanded_attitude(), None);
    let (mut worst_perp, mut worst_p, mut worst_att) = (0.0f64, 0.0f64, 0.0f64);
    let (mut sum_t, mut n) = (0.0, 0usize);
    let m = sim
        .run(&Overrides::nominal(&sc.controller), |r| {
            let s = &r.state.xi;
            let z_b = body_z_by_hand(s[3], s[4], s[5]);
            let f = Vec3::new(r.tau_applied[0], r.tau_applied[1], r.tau_applied[2]);
            let perp = f - z_b * f.dot(&z_b);
            worst_perp = worst_perp.max(perp.norm() / f.norm());
            let e = r.reference.xi - r.state.xi;
            worst_p = worst_p.max(e[0].abs()).max(e[1].abs()).max(e[2].abs());
            let c = r.attitude_command.expect("quadrotor records its command");
            worst_att = worst_att
                .max((c.attitude.x - s[3]).abs())
                .max((c.attitude.y - s[4]).abs());
            // The law's yaw is the reference's; the command sent carries T z_b on p.
            assert_eq!(c.attitude.z, r.reference.xi[5]);
            assert_eq!(c.raw.z, r.reference.xi[5]);
            let sent = Vec3::new(r.tau[0], r.tau[1], r.tau[2]);
            assert!((sent - z_b * c.thrust).amax() < 1e-12 * c.thrust);
            sum_t += c.thrust;
            n += 1;
        })
        .unwrap();
    assert_eq!(m.terminated, None, "{:?}", m.terminated);
    assert!(
        worst_perp < 1e-12,
        "applied force off body z by {worst_perp}"
    );
    // 2 cm: 2 % of the reference's 1-m lateral amplitude. The error is the lateral force the
    // rotors lack while the attitude follows the filtered command (lag ~ 2/w = 0.1 s), which
    // the paper's gains (rho_1 / s^2 < 1 s^-2 in the first second) correct slowly.
    assert!(worst_p < 0.02, "position error {worst_p} m");
    // With the oracle and no lag the attitude follows its command up to the one-update lag
    // and the lateral force gap's coupling through the arm: well below a degree.
    assert!(
        worst_att < 0.5f64.to_radians(),
        "attitude error {worst_att}"
    );
    // The reference climbs at a constant rate: the mean thrust is about the weight.
    let w = m_tot_g();
    assert!(
        (sum_t / n as f64 - w).abs() < 0.02 * w,
        "{} vs {w}",
        sum_t / n as f64
    );
    assert_eq!(m.actuator_saturation_fraction, Some(0.0));
    let last = sim.last_control().unwrap().attitude_command.unwrap();
    assert_eq!(sim.commanded_attitude(), Some(last.attitude));
}

#[test]
fn an_unreachable_thrust_counts_as_saturation() {
    // Rotors just strong enough to hover level: the climb and the arm's torque cannot be
    // met every update, and the clipped thrust is counted.
    let mut sc = lag_free_quadrotor(0.5);
    sc.actuation.thrust_max_n = m_tot_g() / 4.0 * 1.001;
    let mut sim = Sim::new(&sc).unwrap();
    let mut sat = 0usize;
    let t_max = 4.0 * sc.actuation.thrust_max_n;
    sim.run(&Overrides::nominal(&sc.controller), |r| {
        let c = r.attitude_command.unwrap();
        assert!((0.0..=t_max).contains(&c.thrust));
        // A clipped thrust or limited tilt is a saturated update.
        assert!(!c.saturated || r.saturated);
        sat += usize::from(r.saturated);
    })
    .unwrap();
    assert!(sat > 0, "some update saturated");
}

#[test]
fn invalid_vectoring_fields_name_themselves() {
    let with = |c: ActuationConfig| {
        let mut sc = Scenario::paper();
        sc.actuation = c;
        sc.validate()
    };
    let q = ActuationConfig::quadrotor();
    for (field, c) in [
        (
            "actuation.attitude_filter_omega_rad_s",
            ActuationConfig {
                attitude_filter_omega_rad_s: 0.0,
                ..q
            },
        ),
        (
            "actuation.tilt_limit_deg",
            ActuationConfig {
                tilt_limit_deg: 90.0,
                ..q
            },
        ),
    ] {
        let err = with(c).expect_err(field);
        assert_eq!(err.field(), field, "{err}");
    }
}

/// What the paper's K-FRI controller does on the default quadrotor (30-ms motors, 20-ms
/// servos, 12 N per rotor), from the paper's start and from the reference. A termination is
/// the result; `cargo test --release --test quadrotor -- --ignored --nocapture` prints it.
#[test]
#[ignore]
fn report_kfri_on_the_default_quadrotor() {
    for on_reference in [false, true] {
        let mut sc = Scenario::paper();
        if on_reference {
            sc = sc.started_on_reference();
        }
        sc.actuation = ActuationConfig::quadrotor();
        let mut sim = Sim::new(&sc).unwrap();
        let m = sim
            .run(&Overrides::nominal(&sc.controller), |_| {})
            .unwrap();
        println!(
            "kfri, quadrotor defaults, start {}: t_end = {} s, terminated = {:?}, saturated {:.3} of updates",
            if on_reference { "on the reference" } else { "paper" },
            m.t_end,
            m.terminated,
            m.actuator_saturation_fraction.unwrap_or(f64::NAN)
        );
    }
}
