//! Actuation between controller and plant, checked against hand computation and independent
//! numerics: rotor wrench and its generalised force (finite differences of the rotor points),
//! allocation, saturation limits, exact motor and servo lag, hover, and the ideal model
//! reproducing today's plant bit for bit.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uam_env::actuation::rotors::{body_wrench_from_generalized, generalized_from_body_wrench};
use uam_env::actuation::{
    ActuationConfig, ActuationModel, Actuator, Allocator, FirstOrderLag, RotorSet, Servo,
};
use uam_env::plant::{rotation, BodyParams};
use uam_env::types::{Mat3, Vec3, Vec8};
use uam_env::{Overrides, Scenario, Sim};

const DT: f64 = 1e-3;

fn m_tot_g() -> f64 {
    let b = BodyParams::default();
    (b.m_u + b.m_1 + b.m_2) * b.g
}

fn random_attitude(rng: &mut ChaCha8Rng) -> Vec8 {
    let mut xi = Vec8::zeros();
    for k in 0..3 {
        xi[k] = rng.gen_range(-2.0..2.0);
    }
    xi[3] = rng.gen_range(-0.5..0.5);
    xi[4] = rng.gen_range(-0.5..0.5);
    xi[5] = rng.gen_range(-3.0..3.0);
    xi[6] = rng.gen_range(-1.0..1.0);
    xi[7] = rng.gen_range(-1.0..1.0);
    xi
}

fn vee(m: &Mat3) -> Vec3 {
    Vec3::new(m[(2, 1)], m[(0, 2)], m[(1, 0)])
}

#[test]
fn generalized_force_of_rotor_thrusts_matches_virtual_work_by_finite_differences() {
    // Q_j = sum_i F_i . d p_i / d xi_j (point forces at the rotor hubs, world frame) plus the
    // drag couples' power tau_drag . omega_b per unit xi_dot_j, omega_b from R' dR by
    // central differences: independent of W and of the wrench matrix.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let rotors = RotorSet::hexarotor(0.275, 20f64.to_radians(), 0.016);
    for _ in 0..20 {
        let xi = random_attitude(&mut rng);
        let f: Vec<f64> = (0..6).map(|_| rng.gen_range(0.0..8.0)).collect();
        let (fb, tb) = rotors.wrench(&f);
        let q = generalized_from_body_wrench(&fb, &tb, &xi);
        let h = 1e-6;
        let r0 = rotation(xi[3], xi[4], xi[5]);
        for j in 0..8 {
            let mut xp = xi;
            let mut xm = xi;
            xp[j] += h;
            xm[j] -= h;
            let rp = rotation(xp[3], xp[4], xp[5]);
            let rm = rotation(xm[3], xm[4], xm[5]);
            let dr = (rp - rm) / (2.0 * h);
            let omega_b = vee(&(r0.transpose() * dr));
            let mut qj = 0.0;
            for (rot, fi) in rotors.rotors().iter().zip(&f) {
                let force_w = r0 * rot.axis * *fi;
                let pp = Vec3::new(xp[0], xp[1], xp[2]) + rp * rot.position;
                let pm = Vec3::new(xm[0], xm[1], xm[2]) + rm * rot.position;
                qj += force_w.dot(&((pp - pm) / (2.0 * h)));
                let drag_b = -rot.axis * (rot.spin * rot.kappa * *fi);
                qj += drag_b.dot(&omega_b);
            }
            assert!(
                (q[j] - qj).abs() < 1e-7 * (1.0 + qj.abs()),
                "channel {j}: {} vs finite differences {qj}",
                q[j]
            );
        }
    }
}

#[test]
fn hexarotor_allocation_reproduces_in_limit_wrenches() {
    let cfg = ActuationConfig::hexarotor();
    let rotors = RotorSet::from_config(&cfg);
    let alloc = Allocator::new(&rotors).expect("full rank");
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut checked = 0;
    for _ in 0..500 {
        let mut xi = random_attitude(&mut rng);
        // Near level (a tilted hexarotor's lateral authority is a few N).
        xi[3] *= 0.1;
        xi[4] *= 0.1;
        // Around hover: gravity plus a few N of force and a few tenths of N m of torque.
        let mut tau = Vec8::zeros();
        tau[2] = m_tot_g();
        for k in 0..3 {
            tau[k] += rng.gen_range(-3.0..3.0);
            tau[3 + k] = rng.gen_range(-0.3..0.3);
        }
        let (fb, tb) = body_wrench_from_generalized(&tau, &xi);
        let a = alloc.allocate(&fb, &tb, cfg.thrust_max_n);
        if a.saturated {
            continue;
        }
        checked += 1;
        assert!(a
            .thrust
            .iter()
            .all(|&f| (0.0..=cfg.thrust_max_n).contains(&f)));
        let (f2, t2) = rotors.wrench(&a.thrust);
        assert!((f2 - fb).amax() < 1e-12, "force {f2} vs {fb}");
        assert!((t2 - tb).amax() < 1e-12, "torque {t2} vs {tb}");
        let back = generalized_from_body_wrench(&f2, &t2, &xi);
        for k in 0..6 {
            assert!(
                (back[k] - tau[k]).abs() < 1e-12 * (1.0 + tau[k].abs()),
                "channel {k}: {} vs {}",
                back[k],
                tau[k]
            );
        }
    }
    assert!(
        checked > 400,
        "most near-hover commands are feasible ({checked})"
    );
}

#[test]
fn applied_thrusts_never_leave_their_limits_and_torque_is_kept_when_possible() {
    for model in [ActuationModel::Hexarotor, ActuationModel::Quadrotor] {
        let cfg = ActuationConfig {
            model,
            ..if model == ActuationModel::Hexarotor {
                ActuationConfig::hexarotor()
            } else {
                ActuationConfig::quadrotor()
            }
        };
        let rotors = RotorSet::from_config(&cfg);
        let alloc = Allocator::new(&rotors).unwrap();
        let mut n_sat = 0;
        for seed in 0..20 {
            let mut rng = ChaCha8Rng::seed_from_u64(100 + seed);
            let mut act = Actuator::new(&cfg, DT).unwrap();
            for _ in 0..200 {
                let xi = random_attitude(&mut rng);
                let scale = if rng.gen_bool(0.5) { 1.0 } else { 20.0 };
                let mut tau = Vec8::from_fn(|_, _| rng.gen_range(-1.0..1.0) * scale);
                tau[2] += m_tot_g();
                let sat = act.command(&tau, &xi);
                n_sat += usize::from(sat);
                for _ in 0..rng.gen_range(1..5) {
                    act.advance(&xi);
                    for (&f, &c) in act.applied_thrusts().iter().zip(act.commands()) {
                        assert!((0.0..=cfg.thrust_max_n).contains(&f), "applied {f}");
                        assert!((0.0..=cfg.thrust_max_n).contains(&c), "command {c}");
                    }
                    assert!(act
                        .servo()
                        .torques()
                        .iter()
                        .all(|t| t.abs() <= cfg.servo_torque_max_nm));
                }
                // Priority: when the torque could be kept, it was kept exactly.
                let (fb, tb) = body_wrench_from_generalized(&tau, &xi);
                let a = alloc.allocate(&fb, &tb, cfg.thrust_max_n);
                if a.saturated && a.torque_scale == 1.0 {
                    // The torque served first is kept; the yaw too unless it was cut.
                    let (_, t2) = rotors.wrench(&a.thrust);
                    let (first, _) = alloc.split_torque(&tb);
                    let (t2_first, _) = alloc.split_torque(&t2);
                    assert!((t2_first - first).amax() < 1e-9, "{t2} vs {tb}");
                    if a.yaw_scale == 1.0 {
                        assert!((t2 - tb).amax() < 1e-9, "{t2} vs {tb}");
                    }
                    assert!(a.force_scale < 1.0 || a.lateral_scale < 1.0 || a.yaw_scale < 1.0);
                }
            }
        }
        assert!(
            n_sat > 100,
            "{model:?}: the property saw saturation ({n_sat})"
        );
    }
}

#[test]
fn quadrotor_applied_force_is_along_body_z() {
    let cfg = ActuationConfig::quadrotor();
    let mut act = Actuator::new(&cfg, DT).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..500 {
        let xi = random_attitude(&mut rng);
        let mut tau = Vec8::from_fn(|_, _| rng.gen_range(-3.0..3.0));
        tau[2] += m_tot_g();
        act.command(&tau, &xi);
        let q = act.advance(&xi);
        let r = rotation(xi[3], xi[4], xi[5]);
        let f_world = Vec3::new(q[0], q[1], q[2]);
        let body_z = r.column(2).into_owned();
        let perp = f_world - body_z * f_world.dot(&body_z);
        assert!(perp.norm() < 1e-12 * (1.0 + f_world.norm()), "{perp}");
        assert!(f_world.dot(&body_z) >= 0.0, "thrust does not reverse");
    }
}

#[test]
fn motor_step_response_is_the_exact_first_order_solution() {
    let t_m = 0.03;
    let cfg = ActuationConfig {
        motor_time_constant_s: t_m,
        ..ActuationConfig::hexarotor()
    };
    let mut act = Actuator::new(&cfg, DT).unwrap();
    let xi = Vec8::zeros();
    act.command(&Vec8::zeros(), &xi); // the motors start at rest (zero command)
    let mut hover = Vec8::zeros();
    hover[2] = m_tot_g();
    act.command(&hover, &xi);
    let u: Vec<f64> = act.commands().to_vec();
    for k in 1..=200 {
        act.advance(&xi);
        let t = k as f64 * DT;
        for (i, &ui) in u.iter().enumerate() {
            let exact = ui * (1.0 - (-t / t_m).exp());
            let got = act.thrust_states()[i];
            assert!((got - exact).abs() < 1e-12, "t = {t}: {got} vs {exact}");
            // The applied thrust is the exact mean over the step of u (1 - exp(-t/T)).
            let t0 = t - DT;
            let mean = ui * (1.0 - t_m / DT * ((-t0 / t_m).exp() - (-t / t_m).exp()));
            let got = act.applied_thrusts()[i];
            assert!((got - mean).abs() < 1e-12, "t = {t}: mean {got} vs {mean}");
        }
    }
    // T = 0: no lag at all.
    let lag = FirstOrderLag::new(0.0, DT);
    let mut x = 0.0;
    assert_eq!(lag.step(&mut x, 3.5), 3.5);
    assert_eq!(x, 3.5);
}

#[test]
fn servo_lags_exactly_and_never_exceeds_its_torque_limit() {
    let (t_s, lim) = (0.02, 4.1);
    let mut servo = Servo::new(lim, t_s, DT);
    assert!(servo.command([10.0, -1.0]), "10 N m is beyond the limit");
    assert_eq!(servo.commands(), [lim, -1.0]);
    for k in 1..=300 {
        let applied = servo.advance();
        let t = k as f64 * DT;
        let g = 1.0 - (-t / t_s).exp();
        assert!((servo.torques()[0] - lim * g).abs() < 1e-12);
        assert!((servo.torques()[1] + g).abs() < 1e-12);
        assert!(applied.iter().all(|a| a.abs() <= lim));
    }
    assert!(!servo.command([-4.0, 4.0]), "within the limit");
}

#[test]
fn hexarotor_hover_needs_the_weight_along_z() {
    let cfg = ActuationConfig::hexarotor();
    let rotors = RotorSet::from_config(&cfg);
    let alloc = Allocator::new(&rotors).unwrap();
    let w = m_tot_g();
    let a = alloc.allocate(&Vec3::new(0.0, 0.0, w), &Vec3::zeros(), cfg.thrust_max_n);
    assert!(!a.saturated);
    let along_z: f64 = rotors
        .rotors()
        .iter()
        .zip(&a.thrust)
        .map(|(r, f)| r.axis.z * f)
        .sum();
    assert!((along_z - w).abs() < 1e-12, "{along_z} vs {w}");
    // By symmetry every rotor carries the same share: m_tot g / (6 cos tilt).
    let tilt = cfg.tilt_deg.to_radians();
    for f in &a.thrust {
        assert!((f - w / (6.0 * tilt.cos())).abs() < 1e-12, "{f}");
    }
    // Thrust-to-weight of the default vehicle ~ 2.
    let tw = 6.0 * cfg.thrust_max_n * tilt.cos() / w;
    assert!((1.9..2.2).contains(&tw), "{tw}");
}

#[test]
fn invalid_actuation_names_its_field() {
    let w = m_tot_g();
    let need = w / (6.0 * 20f64.to_radians().cos());
    let with = |c: ActuationConfig| {
        let mut sc = Scenario::paper();
        sc.actuation = c;
        sc.validate()
    };
    let hex = ActuationConfig::hexarotor();
    with(ActuationConfig {
        thrust_max_n: need * (1.0 + 1e-9),
        ..hex
    })
    .expect("just enough to hover");
    let err = with(ActuationConfig {
        thrust_max_n: need * (1.0 - 1e-6),
        ..hex
    })
    .unwrap_err();
    assert_eq!(err.field(), "actuation.thrust_max_n", "{err}");
    assert!(err.to_string().contains("hover"), "{err}");
    let cases: Vec<(&str, ActuationConfig)> = vec![
        (
            "actuation.tilt_deg",
            ActuationConfig {
                tilt_deg: 0.0,
                ..hex
            },
        ),
        (
            "actuation.motor_time_constant_s",
            ActuationConfig {
                motor_time_constant_s: -0.01,
                ..hex
            },
        ),
        (
            "actuation.servo_torque_max_nm",
            ActuationConfig {
                servo_torque_max_nm: 0.0,
                ..hex
            },
        ),
        (
            "actuation.arm_length_m",
            ActuationConfig {
                arm_length_m: f64::NAN,
                ..hex
            },
        ),
        (
            "actuation.thrust_max_n",
            ActuationConfig {
                thrust_max_n: 5.0, // 4 x 5 N < 21.56 N
                ..ActuationConfig::quadrotor()
            },
        ),
    ];
    for (field, c) in cases {
        let err = with(c).expect_err(field);
        assert_eq!(err.field(), field, "{err}");
    }
    let err =
        Scenario::from_toml_str("[actuation]\nmodel = \"hexarotor\"\nbogus = 1\n").unwrap_err();
    assert!(err.to_string().contains("bogus"), "{err}");
    let err = Scenario::from_toml_str("[actuation]\nmodel = \"octo\"\n").unwrap_err();
    assert!(err.to_string().contains("octo"), "{err}");
}

type Trace = Vec<(Vec8, Vec8, Vec8)>;

fn trace(sc: &Scenario, seed: u64, duration: f64) -> (Trace, uam_env::metrics::Metrics) {
    let mut sc = sc.clone();
    sc.sim.duration = duration;
    let mut sim = Sim::with_seed(&sc, seed).unwrap();
    let mut v = Vec::new();
    let m = sim
        .run(&Overrides::nominal(&sc.controller), |r| {
            v.push((r.state.xi, r.tau, r.d_hat))
        })
        .unwrap();
    (v, m)
}

#[test]
fn explicit_ideal_actuation_is_today_bit_for_bit() {
    for base in [Scenario::paper(), Scenario::randomized()] {
        let text = format!(
            "{}\n",
            base.to_toml_string()
                .unwrap()
                .replace("thrust_max_n = 8.0", "thrust_max_n = 1000.0")
        );
        let explicit = Scenario::from_toml_str(&text).unwrap();
        assert_eq!(explicit.actuation.model, ActuationModel::Ideal);
        assert_eq!(explicit.actuation.thrust_max_n, 1000.0);
        let (a, ma) = trace(&base, 4, 3.0);
        let (b, mb) = trace(&explicit, 4, 3.0);
        assert_eq!(a, b);
        // (Debug text: the metrics hold NaN for the empty steady-state window.)
        assert_eq!(format!("{ma:?}"), format!("{mb:?}"));
        assert_eq!(ma.rotor_thrust_rms, None);
        assert_eq!(ma.actuator_saturation_fraction, None);
    }
    // A scenario without the new sections parses to the ideal defaults.
    let sc = Scenario::from_toml_str("name = \"old\"\n").unwrap();
    assert_eq!(sc.actuation, ActuationConfig::default());
    assert_eq!(sc.actuation.model, ActuationModel::Ideal);
}

#[test]
fn a_fast_unsaturated_hexarotor_converges_to_the_ideal_plant() {
    // With no lag and no limits in reach, the hexarotor applies the commanded force up to
    // the allocation's rounding, except that it holds the body wrench over a physics step
    // (mapped at every RK4 stage's attitude) where the ideal plant holds the generalised
    // force (both over the control period, here the physics step): the two differ at
    // first order in it. Start on the reference (the paper's start, q = 0 against
    // q_d = [1, -0.5], asks for lateral forces no tilted hexarotor has).
    let start = Scenario::paper().started_on_reference();
    let hexarotor = ActuationConfig {
        motor_time_constant_s: 0.0,
        servo_time_constant_s: 0.0,
        thrust_max_n: 1e3,
        servo_torque_max_nm: 1e3,
        ..ActuationConfig::hexarotor()
    };
    let mut worst = Vec::new();
    for dt in [1e-3, 5e-4, 2.5e-4] {
        let mut ideal = start.clone();
        ideal.sim.dt = dt;
        let mut sc = ideal.clone();
        sc.actuation = hexarotor;
        // (At 1.38 s the arm's pitch torque drives a rotor to zero thrust: saturation.)
        let (a, _) = trace(&ideal, 0, 1.3);
        let (b, m) = trace(&sc, 0, 1.3);
        assert_eq!(a.len(), b.len());
        assert_eq!(m.actuator_saturation_fraction, Some(0.0));
        worst.push(
            a.iter()
                .zip(&b)
                .map(|(x, y)| (x.0 - y.0).amax())
                .fold(0.0f64, f64::max),
        );
    }
    // Measured 4.2e-6 m or rad at 1 ms, halving with the step.
    assert!(worst[0] < 1e-5, "{worst:?}");
    for w in worst.windows(2) {
        let r = w[0] / w[1];
        assert!((1.8..2.2).contains(&r), "not first order: {worst:?}");
    }
}

#[test]
fn a_lag_free_hexarotor_with_realistic_limits_flies_the_paper_reference() {
    // The default limits (8 N per rotor, 4.1 N m per joint) without motor or servo lag, from
    // the reference's start: the allocation saturates briefly (a rotor at zero thrust) and
    // the run completes. (With the default 30-ms / 20-ms lags the paper's gains diverge
    // within 1.5 s: the lag enters the estimator's adaptive loop; see the README.)
    let mut sc = Scenario::paper().started_on_reference();
    sc.actuation = ActuationConfig {
        motor_time_constant_s: 0.0,
        servo_time_constant_s: 0.0,
        ..ActuationConfig::hexarotor()
    };
    let limit = sc.actuation.thrust_max_n;
    let mut sim = Sim::new(&sc).unwrap();
    let (mut sum_z, mut n, mut n_sat) = (0.0, 0usize, 0usize);
    let rotors = RotorSet::from_config(&sc.actuation);
    let m = sim
        .run(&Overrides::nominal(&sc.controller), |r| {
            n += 1;
            n_sat += usize::from(r.saturated);
            sum_z += r.tau_applied[2];
        })
        .unwrap();
    assert_eq!(m.terminated, None);
    let w = m_tot_g();
    // The reference climbs at constant speed: the mean vertical force is the weight.
    let mean_z = sum_z / n as f64;
    assert!((mean_z - w).abs() < 0.02 * w, "{mean_z} vs {w}");
    let frac = m.actuator_saturation_fraction.unwrap();
    assert_eq!(frac, n_sat as f64 / n as f64);
    assert!(frac > 0.0 && frac < 0.05, "{frac}");
    let rms = m.rotor_thrust_rms.unwrap();
    assert!(rms > w / 6.0 && rms < limit, "{rms}");
    assert!(m.rotor_thrust_peak.unwrap() <= limit);
    // The accessors: the applied generalised force is the map of the applied thrusts.
    assert_eq!(sim.rotor_thrusts().len(), 6);
    assert_eq!(sim.rotor_commands().len(), 6);
    let (fb, tb) = rotors.wrench(sim.rotor_thrusts());
    let q = sim.tau_applied();
    let fb_norm = fb.norm();
    assert!((Vec3::new(q[0], q[1], q[2]).norm() - fb_norm).abs() < 1e-12 * fb_norm);
    assert!(tb.iter().all(|v| v.is_finite()));
    // Hand check of the power proxy's units: sum f^1.5 of six hover thrusts is below the mean.
    let hover = w / (6.0 * sc.actuation.tilt_deg.to_radians().cos());
    assert!(m.rotor_power_proxy.unwrap() >= 6.0 * hover.powf(1.5) * 0.9);
}

/// The paper's bodies on `cfg`'s rotors, no disturbance, at rest with the arm hanging down.
fn open_loop_scenario(cfg: ActuationConfig, duration: f64) -> Scenario {
    let mut sc = Scenario::paper();
    sc.actuation = cfg;
    sc.disturbance.paper = false;
    sc.sim.duration = duration;
    sc
}

#[test]
fn open_loop_step_command_gives_the_exact_first_order_thrust_at_every_step() {
    let t_m = 0.03;
    let cfg = ActuationConfig {
        motor_time_constant_s: t_m,
        ..ActuationConfig::hexarotor()
    };
    let mut sim = Sim::new(&open_loop_scenario(cfg, 1.0)).unwrap();
    // One control period at zero thrust: the motors start at rest.
    assert!(!sim.step_open_loop(&[0.0; 6], [0.0; 2], |_| {}).unwrap());
    assert!(sim.rotor_thrusts().iter().all(|&f| f == 0.0));
    // A step to 1..6 N, rotor 5 commanded beyond the limit (clamped to 8 N before the lag).
    let cmd = [1.0, 2.0, 3.0, 4.0, 5.0, 20.0];
    let u = [1.0, 2.0, 3.0, 4.0, 5.0, cfg.thrust_max_n];
    let mut checked = 0;
    for k in 1..=300 {
        let mut rows = Vec::new();
        let sat = sim
            .step_open_loop(&cmd, [0.0; 2], |s| {
                let act = s.actuator().unwrap();
                rows.push((act.thrust_states().to_vec(), act.applied_thrusts().to_vec()))
            })
            .unwrap();
        assert!(sat, "rotor 5 was clamped");
        assert_eq!(sim.rotor_commands(), &u[..]);
        let [(states, applied)] = rows.as_slice() else {
            panic!("one physics step per control period");
        };
        let t = k as f64 * DT;
        for i in 0..6 {
            let exact = u[i] * (1.0 - (-t / t_m).exp());
            assert!(
                (states[i] - exact).abs() < 1e-12,
                "t = {t}: {} vs {exact}",
                states[i]
            );
            let t0 = t - DT;
            let mean = u[i] * (1.0 - t_m / DT * ((-t0 / t_m).exp() - (-t / t_m).exp()));
            assert!(
                (applied[i] - mean).abs() < 1e-12,
                "t = {t}: {} vs {mean}",
                applied[i]
            );
            assert!((0.0..=cfg.thrust_max_n).contains(&applied[i]));
            checked += 1;
        }
    }
    assert_eq!(checked, 1800);
}

#[test]
fn open_loop_hover_thrust_keeps_the_quadrotor_at_rest() {
    let cfg = ActuationConfig::quadrotor();
    let mut sim = Sim::new(&open_loop_scenario(cfg, 1.0)).unwrap();
    // Four untilted rotors through the base origin, the arm hanging straight below it: equal
    // thrusts m_tot g / 4 balance gravity with no torque, the drag torques cancel in pairs.
    let hover = [m_tot_g() / 4.0; 4];
    let mut steps = 0;
    while !sim.done() {
        let sat = sim
            .step_open_loop(&hover, [0.0; 2], |_| steps += 1)
            .unwrap();
        assert!(!sat);
    }
    assert_eq!(steps, 1000);
    let s = sim.state();
    assert!(s.xi.amax() < 1e-12, "xi {}", s.xi);
    assert!(s.xi_dot.amax() < 1e-12, "xi_dot {}", s.xi_dot);
    // A 1 % weaker hover accelerates down at about 1 % of g, as it must.
    let mut sim = Sim::new(&open_loop_scenario(cfg, 1.0)).unwrap();
    let weak = hover.map(|f| 0.99 * f);
    while !sim.done() {
        sim.step_open_loop(&weak, [0.0; 2], |_| {}).unwrap();
    }
    let v_z = sim.state().xi_dot[2];
    assert!((v_z + 0.01 * BodyParams::default().g).abs() < 1e-9, "{v_z}");
}

#[test]
fn open_loop_commands_are_checked() {
    let mut ideal = Sim::new(&open_loop_scenario(ActuationConfig::default(), 0.1)).unwrap();
    let err = ideal.step_open_loop(&[], [0.0; 2], |_| {}).unwrap_err();
    assert_eq!(err.field(), "actuation.model", "{err}");
    let mut sim = Sim::new(&open_loop_scenario(ActuationConfig::quadrotor(), 0.1)).unwrap();
    let err = sim.step_open_loop(&[1.0; 6], [0.0; 2], |_| {}).unwrap_err();
    assert_eq!(err.field(), "rotor_commands", "{err}");
    assert!(err.to_string().contains("exactly 4"), "{err}");
    let err = sim
        .step_open_loop(&[1.0, 1.0, f64::NAN, 1.0], [0.0; 2], |_| {})
        .unwrap_err();
    assert_eq!(err.field(), "rotor_commands[2]", "{err}");
    let err = sim
        .step_open_loop(&[1.0; 4], [0.0, f64::INFINITY], |_| {})
        .unwrap_err();
    assert_eq!(err.field(), "servo_commands[1]", "{err}");
    assert_eq!(sim.steps_taken(), 0, "nothing was stepped");
    // A servo torque beyond the limit is clamped before the lag and reported.
    let lim = ActuationConfig::quadrotor().servo_torque_max_nm;
    assert!(sim
        .step_open_loop(&[5.0; 4], [2.0 * lim, 0.0], |_| {})
        .unwrap());
    assert_eq!(sim.actuator().unwrap().servo().commands(), [lim, 0.0]);
}

#[test]
fn quadrotor_allocation_reproduces_in_limit_collective_wrenches() {
    let cfg = ActuationConfig::quadrotor();
    let rotors = RotorSet::from_config(&cfg);
    let alloc = Allocator::new(&rotors).expect("rank 4");
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut checked = 0;
    for _ in 0..500 {
        // Collective thrust around hover, roll and pitch torques of a few tenths of N m, yaw
        // a few hundredths (it comes from the drag torque, kappa = 0.016 m per N).
        let fb = Vec3::new(0.0, 0.0, m_tot_g() + rng.gen_range(-8.0..8.0));
        let tb = Vec3::new(
            rng.gen_range(-0.4..0.4),
            rng.gen_range(-0.4..0.4),
            rng.gen_range(-0.05..0.05),
        );
        let a = alloc.allocate(&fb, &tb, cfg.thrust_max_n);
        if a.saturated {
            continue;
        }
        checked += 1;
        assert!(a.thrust[..4]
            .iter()
            .all(|&f| (0.0..=cfg.thrust_max_n).contains(&f)));
        let (f2, t2) = rotors.wrench(&a.thrust[..4]);
        assert!((f2 - fb).amax() < 1e-12, "force {f2} vs {fb}");
        assert!((t2 - tb).amax() < 1e-12, "torque {t2} vs {tb}");
    }
    assert!(checked > 400, "most such commands are feasible ({checked})");
}

/// The rotor models a level runs: its own, or both presets for an ideal level.
fn rotor_levels() -> Vec<(String, Scenario)> {
    let mut out = Vec::new();
    for name in uam_env::PRESETS {
        let sc = Scenario::preset(name).unwrap();
        if sc.actuation.model != ActuationModel::Ideal {
            out.push((name.to_string(), sc));
            continue;
        }
        for cfg in [ActuationConfig::hexarotor(), ActuationConfig::quadrotor()] {
            let mut s = sc.clone();
            s.actuation = cfg;
            out.push((format!("{name} + {:?}", cfg.model), s));
        }
    }
    out
}

#[test]
fn closed_loop_thrusts_stay_in_limits_over_random_actions_seeds_and_levels() {
    let levels = rotor_levels();
    assert!(levels.len() >= 4);
    let mut updates_at_limit = 0;
    for (name, mut sc) in levels {
        sc.sim.duration = 1.0;
        let (t_max, s_max) = (sc.actuation.thrust_max_n, sc.actuation.servo_torque_max_nm);
        for seed in 0..4u64 {
            let mut sim = Sim::with_seed(&sc, seed).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(1000 + seed);
            let nominal = Overrides::nominal(&sc.controller);
            while !sim.done() {
                // A random agent: residual up to 4x the default authority (2 N, 0.4 N m) and
                // gain factors in [0.5, 2], held for 10 physics steps.
                let mut ov = nominal;
                ov.rho_1 *= rng.gen_range(0.5..2.0);
                ov.rho_2 *= rng.gen_range(0.5..2.0);
                ov.gamma_scale = rng.gen_range(0.5..2.0);
                ov.residual = Vec8::from_fn(|k, _| {
                    let a = if k < 3 { 8.0 } else { 1.6 };
                    rng.gen_range(-a..a)
                });
                for _ in 0..10 {
                    if sim.step(1, &ov).unwrap() == 0 {
                        break;
                    }
                    updates_at_limit += usize::from(sim.saturated());
                    let ok = |f: &f64| (0.0..=t_max).contains(f);
                    assert!(sim.rotor_thrusts().iter().all(ok), "{name} seed {seed}");
                    assert!(sim.rotor_commands().iter().all(ok), "{name} seed {seed}");
                    let servo = sim.actuator().unwrap().servo();
                    assert!(servo.torques().iter().all(|t| t.abs() <= s_max));
                }
            }
        }
    }
    assert!(
        updates_at_limit > 100,
        "the property saw saturation ({updates_at_limit})"
    );
}

// ------------------------------------------------------------ saturated allocation

/// The saturation priority problem solved as before the closed form, by bisection on the
/// roll and pitch torque scale to `steps` halvings: an independent formulation of the same
/// problem. Returns `(lambda, s_z, s_xy, s_yaw, thrust)`.
fn bisected_allocation(
    alloc: &Allocator,
    fb: &Vec3,
    tb: &Vec3,
    u_max: f64,
    steps: usize,
) -> (f64, f64, f64, f64, Vec<f64>) {
    let n = alloc.len();
    let zero = Vec3::zeros();
    let exact = alloc.solve(fb, tb);
    if exact[..n].iter().all(|u| (0.0..=u_max).contains(u)) {
        return (1.0, 1.0, 1.0, 1.0, exact[..n].to_vec());
    }
    // The quadrotor serves yaw last, the hexarotor with roll and pitch.
    let (first, yaw) = if n == 4 {
        (Vec3::new(tb.x, tb.y, 0.0), Vec3::new(0.0, 0.0, tb.z))
    } else {
        (*tb, Vec3::zeros())
    };
    let u_t = alloc.solve(&zero, &first);
    let u_z = alloc.solve(&Vec3::new(0.0, 0.0, fb.z), &zero);
    let u_xy = alloc.solve(&Vec3::new(fb.x, fb.y, 0.0), &zero);
    let u_yaw = alloc.solve(&zero, &yaw);
    let interval = |l: f64| scale_interval(&u_t[..n], l, &u_z[..n], u_max);
    let lambda = if interval(1.0).is_some() {
        1.0
    } else {
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..steps {
            let mid = 0.5 * (lo + hi);
            if interval(mid).is_some() {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    };
    let s_z = interval(lambda).map_or(0.0, |(_, hi)| hi);
    let mut base: Vec<f64> = (0..n).map(|i| lambda * u_t[i] + s_z * u_z[i]).collect();
    // A rotor that a scale put at a limit may sit an ulp beyond it; the next interval is
    // taken from the limit itself (else a rotor that the next part does not load, as every
    // rotor of the quadrotor for the lateral force, would leave no room at all).
    let next = |part: &[f64], base: &mut Vec<f64>| {
        let clamped: Vec<f64> = base.iter().map(|b| b.clamp(0.0, u_max)).collect();
        let s = scale_interval(&clamped, 1.0, &part[..n], u_max).map_or(0.0, |(_, hi)| hi);
        for i in 0..n {
            base[i] += s * part[i];
        }
        s
    };
    let s_xy = next(&u_xy, &mut base);
    let s_yaw = if n == 4 {
        next(&u_yaw, &mut base)
    } else {
        lambda
    };
    let thrust = base.iter().map(|b| b.clamp(0.0, u_max)).collect();
    (lambda, s_z, s_xy, s_yaw, thrust)
}

/// The scales `s in [0, 1]` with `0 <= lambda base[i] + s dir[i] <= u_max` for every `i`, as
/// `[lo, hi]`, or `None`.
fn scale_interval(base: &[f64], lambda: f64, dir: &[f64], u_max: f64) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for (&b, &d) in base.iter().zip(dir) {
        let b = lambda * b;
        if d > 0.0 {
            lo = lo.max(-b / d);
            hi = hi.min((u_max - b) / d);
        } else if d < 0.0 {
            lo = lo.max((u_max - b) / d);
            hi = hi.min(-b / d);
        } else if !(0.0..=u_max).contains(&b) {
            return None;
        }
    }
    (lo <= hi).then_some((lo, hi))
}

/// Random body wrenches from well inside the limits to far outside (both signs of the
/// body-z force, zero included), for both rotor sets.
fn random_wrenches(seed: u64, count: usize) -> Vec<(ActuationConfig, Vec3, Vec3)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    for cfg in [ActuationConfig::hexarotor(), ActuationConfig::quadrotor()] {
        for k in 0..count {
            let big = [0.3, 1.0, 3.0, 10.0][k % 4];
            let fz = match k % 7 {
                0 => 0.0,
                1 => -rng.gen_range(0.0..20.0),
                _ => rng.gen_range(0.0..4.0 * m_tot_g()),
            };
            let fb = Vec3::new(
                rng.gen_range(-5.0..5.0) * big,
                rng.gen_range(-5.0..5.0) * big,
                fz,
            );
            let tb = Vec3::new(
                rng.gen_range(-0.5..0.5) * big,
                rng.gen_range(-0.5..0.5) * big,
                rng.gen_range(-0.1..0.1) * big,
            );
            out.push((cfg, fb, tb));
        }
    }
    out
}

#[test]
fn saturated_allocation_equals_the_converged_bisection_of_the_priority_problem() {
    let (mut saturated, mut torque_cut) = (0, 0);
    for (cfg, fb, tb) in random_wrenches(11, 3000) {
        let alloc = Allocator::new(&RotorSet::from_config(&cfg)).unwrap();
        let m = cfg.thrust_max_n;
        let a = alloc.allocate(&fb, &tb, m);
        let (lambda, s_z, s_xy, s_yaw, thrust) = bisected_allocation(&alloc, &fb, &tb, m, 200);
        let what = format!("{:?} f_b {fb:?} tau_b {tb:?}", cfg.model);
        assert!(
            (a.torque_scale - lambda).abs() <= 1e-12,
            "lambda {what}: {a:?} vs {lambda}"
        );
        assert!(
            (a.force_scale - s_z).abs() <= 1e-12,
            "s_z {what}: {a:?} vs {s_z}"
        );
        assert!(
            (a.lateral_scale - s_xy).abs() <= 1e-12,
            "s_xy {what}: {a:?} vs {s_xy}"
        );
        assert!(
            (a.yaw_scale - s_yaw).abs() <= 1e-12,
            "s_yaw {what}: {a:?} vs {s_yaw}"
        );
        for (i, (&f, &g)) in a.thrust.iter().zip(&thrust).enumerate() {
            assert!((f - g).abs() <= 1e-12 * m, "rotor {i} {what}: {f} vs {g}");
        }
        saturated += usize::from(a.saturated);
        torque_cut += usize::from(a.torque_scale < 1.0);
    }
    assert!(
        saturated > 2000 && torque_cut > 500,
        "{saturated} saturated, {torque_cut} with the torque cut"
    );
}

/// `x` nudged up by a small relative amount (and an absolute one at 0): far below what a
/// search to a tolerance leaves (8 bisection steps: 4e-3), far above the rounding of a
/// thrust of a few N.
fn nudged(x: f64) -> f64 {
    x * (1.0 + 1e-8) + 1e-8
}

#[test]
fn saturated_scales_are_the_largest_feasible_and_the_result_is_feasible() {
    let (mut n_lambda, mut n_z, mut n_xy, mut n_yaw) = (0, 0, 0, 0);
    for (cfg, fb, tb) in random_wrenches(12, 3000) {
        let alloc = Allocator::new(&RotorSet::from_config(&cfg)).unwrap();
        let (n, m) = (alloc.len(), cfg.thrust_max_n);
        let a = alloc.allocate(&fb, &tb, m);
        let what = format!("{:?} f_b {fb:?} tau_b {tb:?}: {a:?}", cfg.model);
        let zero = Vec3::zeros();
        let (first, yaw) = alloc.split_torque(&tb);
        let u_t = alloc.solve(&zero, &first);
        let u_z = alloc.solve(&Vec3::new(0.0, 0.0, fb.z), &zero);
        let u_xy = alloc.solve(&Vec3::new(fb.x, fb.y, 0.0), &zero);
        let u_yaw = alloc.solve(&zero, &yaw);
        // The hexarotor's yaw scale is its torque scale (its u_yaw is zero).
        let syaw_part = if alloc.yaw_last() { a.yaw_scale } else { 0.0 };
        let (l, sz, sxy, syaw) = (a.torque_scale, a.force_scale, a.lateral_scale, syaw_part);
        for s in [l, sz, sxy, a.yaw_scale] {
            assert!((0.0..=1.0).contains(&s), "scale {s} {what}");
        }
        let u = |i: usize, l: f64, sz: f64, sxy: f64, syaw: f64| {
            l * u_t[i] + sz * u_z[i] + sxy * u_xy[i] + syaw * u_yaw[i]
        };
        // Feasible: the command is the four parts so scaled, in the limits before the
        // clipping (which only removes rounding).
        for i in 0..n {
            let ui = u(i, l, sz, sxy, syaw);
            assert!(
                (-1e-12..=m + 1e-12).contains(&ui),
                "rotor {i} at {ui} {what}"
            );
            assert!((a.thrust[i] - ui).abs() <= 1e-12, "rotor {i} {what}");
            assert!((0.0..=m).contains(&a.thrust[i]), "rotor {i} {what}");
        }
        if !a.saturated {
            assert_eq!((l, sz, sxy, a.yaw_scale), (1.0, 1.0, 1.0, 1.0));
            continue;
        }
        if !alloc.yaw_last() {
            assert_eq!(a.yaw_scale, l, "{what}");
        }
        // Optimal, in the order of priority: a larger roll and pitch torque scale leaves no
        // body-z scale in [0, 1]; with the scales before it kept, a larger body-z, lateral or
        // yaw scale puts some rotor out of its range.
        let out = |x: f64| !(0.0..=m).contains(&x);
        if l < 1.0 {
            n_lambda += 1;
            let up = nudged(l);
            assert!(
                scale_interval(&u_t[..n], up, &u_z[..n], m).is_none(),
                "torque scale {up} still feasible {what}"
            );
        }
        if sz < 1.0 {
            n_z += 1;
            let up = nudged(sz);
            assert!(
                (0..n).any(|i| out(u(i, l, up, 0.0, 0.0))),
                "body-z scale {up} still feasible {what}"
            );
        }
        if sxy < 1.0 {
            n_xy += 1;
            let up = nudged(sxy);
            assert!(
                (0..n).any(|i| out(u(i, l, sz, up, 0.0))),
                "lateral scale {up} still feasible {what}"
            );
        }
        if alloc.yaw_last() && syaw < 1.0 {
            n_yaw += 1;
            let up = nudged(syaw);
            assert!(
                (0..n).any(|i| out(u(i, l, sz, sxy, up))),
                "yaw scale {up} still feasible {what}"
            );
        }
    }
    assert!(
        n_lambda > 500 && n_z > 500 && n_xy > 200 && n_yaw > 200,
        "the optimality checks ran ({n_lambda}, {n_z}, {n_xy}, {n_yaw})"
    );
}

#[test]
fn quadrotor_roll_torque_saturation_matches_hand_computation() {
    // A pure roll torque on the X quadrotor splits as +a on two rotors and -a on the other
    // two; the collective thrust T as b = T / 4 on each. Feasible (lambda, s):
    // s b - lambda a >= 0 and s b + lambda a <= M. The largest lambda: with b >= M / 2,
    // s b = M / 2 gives lambda a = M / 2; with b < M / 2, s = 1 gives lambda a = b. Then
    // s = min(1, (M - lambda a) / b).
    let cfg = ActuationConfig::quadrotor();
    let alloc = Allocator::new(&RotorSet::from_config(&cfg)).unwrap();
    let m = cfg.thrust_max_n;
    let zero = Vec3::zeros();
    for (t, tau_x) in [
        (30.0, 5.0),
        (40.0, 20.0),
        (10.0, 3.0),
        (47.0, 0.5),
        (47.0, 5.0),
        (47.0, 100.0),
    ] {
        let u_t = alloc.solve(&zero, &Vec3::new(tau_x, 0.0, 0.0));
        let a = u_t[0].abs();
        for &u in &u_t[..4] {
            assert!((u.abs() - a).abs() < 1e-12 && u != 0.0, "{u_t:?}");
        }
        assert!((u_t[..4].iter().sum::<f64>()).abs() < 1e-12);
        let b = t / 4.0;
        let lambda: f64 = if b >= m / 2.0 { m / (2.0 * a) } else { b / a }.min(1.0);
        let s = ((m - lambda * a) / b).min(1.0);
        let got = alloc.allocate(&Vec3::new(0.0, 0.0, t), &Vec3::new(tau_x, 0.0, 0.0), m);
        assert!(got.saturated, "T {t}, tau_x {tau_x}");
        assert!(
            (got.torque_scale - lambda).abs() < 1e-14,
            "T {t}, tau_x {tau_x}: {got:?} vs {lambda}"
        );
        assert!(
            (got.force_scale - s).abs() < 1e-14,
            "T {t}, tau_x {tau_x}: {got:?} vs {s}"
        );
    }
}

/// The quadrotor's yaw authority by hand: each rotor carries `T / 4` and a yaw torque `t`
/// adds `+-t / (4 c)` to it, so `t` is bounded by the room below (`T / 4`) and above
/// (`f_max - T / 4`): `c min(T, 4 f_max - T)`, and 0 outside `[0, 4 f_max]`.
#[test]
fn quadrotor_yaw_authority_matches_hand_computation() {
    let cfg = ActuationConfig::quadrotor();
    let alloc = Allocator::new(&RotorSet::from_config(&cfg)).unwrap();
    let (c, f_max) = (cfg.torque_coefficient_m, cfg.thrust_max_n);
    for t in [0.0f64, 5.0, 21.6, 24.0, 30.0, 47.0, 48.0] {
        let want = c * t.min(4.0 * f_max - t);
        let got = alloc.yaw_authority(t, f_max);
        assert!((got - want).abs() < 1e-12, "T {t}: {got} vs {want}");
    }
    assert_eq!(alloc.yaw_authority(-1.0, f_max), 0.0);
    assert_eq!(alloc.yaw_authority(49.0, f_max), 0.0);
    // The hexarotor's tilted rotors give it 7 times the quadrotor's yaw (2.5 N m in hover).
    let hex = ActuationConfig::hexarotor();
    let alloc = Allocator::new(&RotorSet::from_config(&hex)).unwrap();
    let hex_yaw = alloc.yaw_authority(21.6, hex.thrust_max_n);
    assert!(hex_yaw > 5.0 * c * 21.6, "{hex_yaw}");
}
