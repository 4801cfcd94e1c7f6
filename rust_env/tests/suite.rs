//! The graded suite and the hard level's physics, checked against hand computation and
//! independent numerics: every preset validates and replays bit for bit; a payload point mass
//! at the end effector changes `M` by `m J' J` and `G` by `m g J' e_z` with `J` the tip's
//! position Jacobian (central differences of a tip position written here from docs/model.md
//! §2, and by hand at a level attitude), conserves an independently computed energy, and
//! attaches in the simulation exactly at its drawn time; a degraded rotor never exceeds
//! `efficiency * thrust_max_n`, the allocation does not know about it, and its index, size and
//! time are drawn from the seed; every new field's bad value names the field and its range.

use nalgebra::{Matrix3, SMatrix, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uam_env::actuation::rotors::generalized_from_body_wrench;
use uam_env::actuation::{ActuationConfig, ActuationModel, Actuator, RotorFaultConfig};
use uam_env::disturbance::PayloadConfig;
use uam_env::plant::{BodyParams, Plant, State};
use uam_env::sensing::SensorNoiseConfig;
use uam_env::{EstimatorKind, Overrides, Scenario, Sim, ValidScenario, Vec8, PRESETS};

// ------------------------------------------------------------------ presets

fn trace(sc: &ValidScenario, seed: u64, steps: u64) -> Vec<[u64; 16]> {
    let mut sim = Sim::from_valid(sc, seed);
    let ov = Overrides::nominal(&sc.controller);
    let mut out = Vec::new();
    for _ in 0..steps {
        if sim.step(1, &ov).unwrap() == 0 {
            break;
        }
        let s = sim.state();
        out.push(std::array::from_fn(|i| {
            if i < 8 {
                s.xi[i].to_bits()
            } else {
                s.xi_dot[i - 8].to_bits()
            }
        }));
    }
    out
}

#[test]
fn every_preset_validates_and_replays_bit_for_bit() {
    for name in PRESETS {
        let sc = Scenario::preset(name).unwrap();
        sc.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
        let mut short = sc.clone();
        // Bring the hard level's events into the run so that they are replayed too.
        if let Some(p) = short.disturbance.payload.as_mut() {
            p.time_s = [0.1, 0.3];
        }
        if let Some(f) = short.actuation.rotor_fault.as_mut() {
            f.time_s = [0.1, 0.3];
        }
        let v = short.validated().unwrap();
        let (a, b) = (trace(&v, 7, 400), trace(&v, 7, 400));
        assert!(!a.is_empty(), "{name}");
        assert_eq!(a, b, "{name}: two runs of seed 7 differ");
        if name != "paper" {
            assert_ne!(
                a,
                trace(&v, 8, 400),
                "{name}: seeds 7 and 8 are the same run"
            );
        }
    }
}

#[test]
fn the_levels_are_graded_as_documented() {
    let rnd = Scenario::randomized();
    let real = Scenario::realistic();
    let act = Scenario::actuated();
    let under = Scenario::underactuated();
    let hard = Scenario::hard();
    assert_eq!(real.actuation, ActuationConfig::hexarotor());
    assert_eq!(under.actuation, ActuationConfig::quadrotor());
    assert_eq!(act.actuation.motor_time_constant_s, 0.01);
    assert_eq!((act.sensing.latency_s, real.sensing.latency_s), (0.0, 0.01));
    assert_eq!(real.disturbance, rnd.disturbance);
    assert_eq!(real.initial.xi_offset, rnd.initial.xi_offset);
    // Started on the reference.
    let r0 = real.reference.eval(0.0);
    assert_eq!(Vec8::from(real.initial.xi), r0.xi);
    assert_eq!(Vec8::from(real.initial.xi_dot), r0.xi_dot);
    // The hard level is the realistic one plus its three additions.
    let mut back = hard.clone();
    back.name = "realistic".into();
    back.disturbance.gusts = real.disturbance.gusts;
    back.disturbance.payload = None;
    back.actuation.rotor_fault = None;
    assert_eq!(back, real);
    let (g, g0) = (
        hard.disturbance.gusts.unwrap(),
        rnd.disturbance.gusts.unwrap(),
    );
    assert!(g.rate_hz > g0.rate_hz && g.magnitude[0][1] > g0.magnitude[0][1]);
}

// ------------------------------------------------------------------ payload physics

fn rot(phi: f64, theta: f64, psi: f64) -> Matrix3<f64> {
    let (s, c) = phi.sin_cos();
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c);
    let (s, c) = theta.sin_cos();
    let ry = Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c);
    let (s, c) = psi.sin_cos();
    let rz = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
    rz * ry * rx
}

/// World position of the tip of link 2 (docs/model.md §2: the arm hangs from `r_0` in the
/// body's x-z plane, each link along `Ry(s) [0, 0, -1]` with `s` its absolute angle).
fn tip(p: &BodyParams, xi: &Vec8) -> Vector3<f64> {
    let e = |s: f64| Vector3::new(-s.sin(), 0.0, -s.cos());
    let b = Vector3::from(p.r_0) + e(xi[6]) * p.l_1 + e(xi[6] + xi[7]) * p.l_2;
    Vector3::new(xi[0], xi[1], xi[2]) + rot(xi[3], xi[4], xi[5]) * b
}

/// `d tip / d xi` by central differences.
fn tip_jacobian(p: &BodyParams, xi: &Vec8) -> SMatrix<f64, 3, 8> {
    let h = 1e-6;
    let mut j = SMatrix::<f64, 3, 8>::zeros();
    for k in 0..8 {
        let (mut a, mut b) = (*xi, *xi);
        a[k] += h;
        b[k] -= h;
        j.set_column(k, &((tip(p, &a) - tip(p, &b)) / (2.0 * h)));
    }
    j
}

fn random_xi(rng: &mut ChaCha8Rng) -> Vec8 {
    let lim = [2.0, 2.0, 2.0, 0.6, 0.6, 3.0, 2.0, 2.0];
    Vec8::from_fn(|k, _| rng.gen_range(-lim[k]..lim[k]))
}

fn with_tip(m: f64) -> BodyParams {
    // Unequal links and an offset attachment: no symmetry hides a wrong CoM or inertia.
    BodyParams {
        m_1: 0.42,
        m_2: 0.17,
        l_1: 0.27,
        l_2: 0.13,
        r_0: [0.02, -0.015, -0.06],
        m_tip: m,
        ..BodyParams::default()
    }
}

#[test]
fn a_tip_mass_adds_m_jt_j_to_the_mass_matrix_and_m_g_jt_ez_to_gravity() {
    let m_t = 0.23;
    let (bare, loaded) = (with_tip(0.0), with_tip(m_t));
    let (p0, p1) = (Plant::new(bare), Plant::new(loaded));
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    for _ in 0..30 {
        let xi = random_xi(&mut rng);
        let j = tip_jacobian(&bare, &xi);
        let (d0, d1) = (
            p0.dynamics(&xi, &Vec8::zeros()),
            p1.dynamics(&xi, &Vec8::zeros()),
        );
        let dm = d1.m - d0.m - j.transpose() * j * m_t;
        assert!(dm.amax() < 1e-8, "M: {dm}");
        let dg = d1.g - d0.g - j.transpose() * Vector3::z() * (m_t * bare.g);
        assert!(dg.amax() < 1e-8, "G: {dg}");
    }
    assert_eq!(p1.total_mass(), p0.total_mass() + m_t);
}

#[test]
fn the_gravity_step_of_a_payload_at_a_level_attitude_is_the_hand_computed_one() {
    // At phi = theta = psi = 0 the tip's height is z + r_0z - l_1 cos q1 - l_2 cos(q1 + q2);
    // a rotation about body x (y) moves it by +b_y (-b_x) per radian, b the tip in body axes.
    let m_t = 0.3;
    let p = with_tip(0.0);
    let (q1, q2) = (0.7, -1.1);
    let xi = Vec8::from([0.4, -0.3, 1.2, 0.0, 0.0, 0.0, q1, q2]);
    let bx = p.r_0[0] - p.l_1 * q1.sin() - p.l_2 * (q1 + q2).sin();
    let by = p.r_0[1];
    let s12 = (q1 + q2).sin();
    let want = Vec8::from([
        0.0,
        0.0,
        1.0,
        by,
        -bx,
        0.0,
        p.l_1 * q1.sin() + p.l_2 * s12,
        p.l_2 * s12,
    ]) * (m_t * p.g);
    let g0 = Plant::new(p).dynamics(&xi, &Vec8::zeros()).g;
    let g1 = Plant::new(with_tip(m_t)).dynamics(&xi, &Vec8::zeros()).g;
    assert!((g1 - g0 - want).amax() < 1e-13, "{}", g1 - g0 - want);
}

#[test]
fn a_plant_with_a_tip_mass_conserves_an_independently_computed_energy() {
    // T + V of the bare arm plus the point mass's own 0.5 m |J xi_dot|^2 + m g z_tip.
    let m_t = 0.25;
    let (bare, loaded) = (with_tip(0.0), with_tip(m_t));
    let (p0, p1) = (Plant::new(bare), Plant::new(loaded));
    let energy = |s: &State| {
        let h = 1e-5;
        let v =
            (tip(&bare, &(s.xi + s.xi_dot * h)) - tip(&bare, &(s.xi - s.xi_dot * h))) / (2.0 * h);
        p0.energy(s) + 0.5 * m_t * v.norm_squared() + m_t * bare.g * tip(&bare, &s.xi).z
    };
    let mut s = State {
        xi: Vec8::from([0.1, -0.2, 0.3, 0.15, -0.25, 0.4, 0.5, -0.6]),
        xi_dot: Vec8::from([0.3, -0.1, 0.2, 0.4, -0.3, 0.5, -0.8, 1.1]),
    };
    let e0 = energy(&s);
    let dt = 1e-4;
    for k in 0..10_000 {
        s = p1
            .rk4_step(&s, k as f64 * dt, dt, &Vec8::zeros(), |_| Vec8::zeros())
            .unwrap();
    }
    let drift = (energy(&s) - e0).abs() / e0.abs();
    assert!(drift < 1e-8, "relative drift {drift}");
    // And the energy the plant reports is the same function.
    let diff = (p1.energy(&s) - energy(&s)).abs();
    assert!(diff < 1e-9 * e0.abs(), "{diff} of {e0}");
}

fn payload_scenario() -> Scenario {
    let mut sc = Scenario::paper();
    sc.sim.duration = 1.0;
    sc.disturbance.payload = Some(PayloadConfig {
        mass_kg: [0.1, 0.3],
        time_s: [0.2, 0.7],
    });
    sc
}

#[test]
fn the_payload_attaches_at_its_drawn_time_and_steps_gravity_by_m_g_jt_ez() {
    let sc = payload_scenario().validated().unwrap();
    let ov = Overrides::nominal(&sc.controller);
    let nominal = Plant::new(sc.model);
    let mut drawn = Vec::new();
    for seed in 0..6 {
        let mut sim = Sim::from_valid(&sc, seed);
        let p = sim.payload().unwrap();
        assert!((0.1..=0.3).contains(&p.mass_kg) && (0.2..=0.7).contains(&p.time_s));
        assert_eq!(
            Sim::from_valid(&sc, seed).payload(),
            Some(p),
            "not from the seed"
        );
        drawn.push(p);
        // The first physics step at or after the drawn time.
        let k = (p.time_s / sc.sim.dt).ceil() as u64;
        sim.step(k, &ov).unwrap();
        assert_eq!(sim.plant().params.m_tip, 0.0, "seed {seed}: attached early");
        sim.step(1, &ov).unwrap();
        assert_eq!(
            sim.plant().params.m_tip,
            p.mass_kg,
            "seed {seed}: not attached"
        );
        let xi = sim.state().xi;
        let j = tip_jacobian(&sc.model, &xi);
        let want = j.transpose() * Vector3::z() * (p.mass_kg * sc.model.g);
        let dg =
            sim.plant().dynamics(&xi, &Vec8::zeros()).g - nominal.dynamics(&xi, &Vec8::zeros()).g;
        assert!((dg - want).amax() < 1e-8, "seed {seed}: {}", dg - want);
        // The controller's model stays nominal: the lumped d now carries the payload.
        let mut last = None;
        sim.step_with(1, &ov, |r| last = Some(r.d)).unwrap();
        assert!(
            last.unwrap()[2] < -0.5 * p.mass_kg * sc.model.g,
            "seed {seed}"
        );
    }
    for i in 0..drawn.len() {
        for j in 0..i {
            assert_ne!(drawn[i].mass_kg, drawn[j].mass_kg);
            assert_ne!(drawn[i].time_s, drawn[j].time_s);
        }
    }
}

// ------------------------------------------------------------------ degraded rotor

fn faulted(model: ActuationModel) -> Scenario {
    // The oracle keeps the loop flying under the random residuals below.
    let mut sc = Scenario::paper()
        .started_on_reference()
        .with_estimator(EstimatorKind::Oracle);
    sc.sim.duration = 1.2;
    sc.actuation = match model {
        ActuationModel::Quadrotor => ActuationConfig::quadrotor(),
        _ => ActuationConfig::hexarotor(),
    };
    sc.actuation.rotor_fault = Some(RotorFaultConfig {
        efficiency: [0.5, 0.8],
        time_s: [0.1, 0.4],
    });
    sc
}

#[test]
fn a_degraded_rotor_never_exceeds_efficiency_times_its_limit_in_the_loop() {
    // The closed loop (the oracle's law on the hexarotor and the quadrotor): from the drawn
    // onset on, the drawn rotor's factor is the drawn one and its thrust is bounded by it;
    // every other rotor stays healthy and inside [0, thrust_max_n]. (The bound at the limit
    // itself: the actuator test below.)
    for model in [ActuationModel::Hexarotor, ActuationModel::Quadrotor] {
        let sc = faulted(model).validated().unwrap();
        let t_max = sc.actuation.thrust_max_n;
        let ov = Overrides::nominal(&sc.controller);
        let mut checked = 0;
        for seed in 0..6 {
            let mut sim = Sim::from_valid(&sc, seed);
            let f = sim.rotor_fault().unwrap();
            let k_on = (f.time_s / sc.sim.dt).ceil() as u64;
            while !sim.done() {
                let k = sim.steps_taken();
                sim.step(1, &ov).unwrap();
                let eff = sim.actuator().unwrap().efficiencies().to_vec();
                for (i, &u) in sim.rotor_thrusts().iter().enumerate() {
                    let lim = if i == f.rotor && k >= k_on {
                        assert_eq!(eff[i], f.efficiency);
                        checked += 1;
                        f.efficiency * t_max
                    } else {
                        assert_eq!(eff[i], 1.0, "{model:?} seed {seed} rotor {i} step {k}");
                        t_max
                    };
                    assert!((0.0..=lim * (1.0 + 1e-12)).contains(&u), "{u} > {lim}");
                }
            }
        }
        assert!(
            checked > 1000,
            "{model:?}: the fault was hardly active ({checked} steps)"
        );
    }
}

#[test]
fn the_allocation_does_not_know_of_the_fault_and_the_thrust_drops_by_its_factor() {
    let cfg = ActuationConfig::hexarotor();
    let (mut healthy, mut hurt) = (
        Actuator::new(&cfg, 1e-3).unwrap(),
        Actuator::new(&cfg, 1e-3).unwrap(),
    );
    hurt.degrade(2, 0.6);
    let xi = Vec8::from([0.0, 0.0, 1.0, 0.1, -0.05, 0.3, 0.8, -0.4]);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    // Random commands, held 0.2 s (several motor time constants), most of them infeasible.
    let mut at_limit = 0;
    for step in 0..4000 {
        if step % 200 == 0 {
            let tau = Vec8::from_fn(|i, _| {
                let a = if i < 3 { 30.0 } else { 2.0 };
                rng.gen_range(-a..a) + if i == 2 { 21.6 } else { 0.0 }
            });
            assert_eq!(healthy.command(&tau, &xi), hurt.command(&tau, &xi));
            assert_eq!(
                healthy.commands(),
                hurt.commands(),
                "the allocation changed"
            );
        }
        let (_, q_hurt) = (healthy.advance(&xi), hurt.advance(&xi));
        let (a, b) = (healthy.applied_thrusts(), hurt.applied_thrusts());
        for i in 0..6 {
            let want = if i == 2 { 0.6 * a[i] } else { a[i] };
            assert_eq!(b[i].to_bits(), want.to_bits(), "rotor {i}");
        }
        assert!(b[2] <= 0.6 * cfg.thrust_max_n * (1.0 + 1e-12));
        if b[2] > 0.95 * 0.6 * cfg.thrust_max_n {
            at_limit += 1;
        }
        // What reaches the plant is the wrench of the degraded thrusts.
        let (fb, tb) = hurt.rotors().wrench(b);
        let q = generalized_from_body_wrench(&fb, &tb, &xi);
        assert!((q - q_hurt).fixed_rows::<6>(0).amax() < 1e-12);
    }
    assert!(
        at_limit > 20,
        "the degraded rotor hardly reached its bound ({at_limit})"
    );
}

#[test]
fn the_faulted_rotor_its_factor_and_time_are_drawn_from_the_seed() {
    let sc = faulted(ActuationModel::Hexarotor).validated().unwrap();
    let faults: Vec<_> = (0..60)
        .map(|s| Sim::from_valid(&sc, s).rotor_fault().unwrap())
        .collect();
    assert_eq!(Sim::from_valid(&sc, 3).rotor_fault(), Some(faults[3]));
    let mut seen = [false; 6];
    for f in &faults {
        seen[f.rotor] = true;
        assert!((0.5..=0.8).contains(&f.efficiency) && (0.1..=0.4).contains(&f.time_s));
    }
    assert_eq!(seen, [true; 6], "some rotor is never drawn");
    for i in 0..faults.len() {
        for j in 0..i {
            assert_ne!(faults[i].efficiency, faults[j].efficiency);
            assert_ne!(faults[i].time_s, faults[j].time_s);
        }
    }
    // The fault draws on its own stream: the disturbance and the offsets do not move.
    let mut off = sc.clone().into_inner();
    off.actuation.rotor_fault = None;
    let off = off.validated().unwrap();
    let (a, b) = (Sim::from_valid(&sc, 4), Sim::from_valid(&off, 4));
    assert_eq!(a.state(), b.state());
    assert_eq!(a.plant().params, b.plant().params);
}

// ------------------------------------------------------------------ validation

#[test]
fn bad_values_of_every_new_field_name_the_field_and_its_range() {
    let hard = Scenario::hard;
    type Case = (Box<dyn Fn(&mut Scenario)>, &'static str, &'static str);
    let cases: Vec<Case> = vec![
        (
            Box::new(|s| s.disturbance.payload.as_mut().unwrap().mass_kg[0] = -0.1),
            "disturbance.payload.mass_kg[0]",
            "[0, 5]",
        ),
        (
            Box::new(|s| s.disturbance.payload.as_mut().unwrap().mass_kg = [0.3, 0.1]),
            "disturbance.payload.mass_kg[1]",
            "[disturbance.payload.mass_kg[0] = 0.3, 5]",
        ),
        (
            Box::new(|s| s.disturbance.payload.as_mut().unwrap().mass_kg[1] = 9.0),
            "disturbance.payload.mass_kg[1]",
            ", 5]",
        ),
        (
            Box::new(|s| s.disturbance.payload.as_mut().unwrap().time_s[0] = -1.0),
            "disturbance.payload.time_s[0]",
            "[0, inf)",
        ),
        (
            Box::new(|s| s.disturbance.payload.as_mut().unwrap().time_s[1] = f64::NAN),
            "disturbance.payload.time_s[1]",
            "finite",
        ),
        (
            Box::new(|s| s.actuation.rotor_fault.as_mut().unwrap().efficiency[1] = 1.2),
            "actuation.rotor_fault.efficiency[1]",
            ", 1]",
        ),
        (
            Box::new(|s| s.actuation.rotor_fault.as_mut().unwrap().efficiency[0] = -0.2),
            "actuation.rotor_fault.efficiency[0]",
            "[0, 1]",
        ),
        (
            Box::new(|s| s.actuation.rotor_fault.as_mut().unwrap().time_s = [9.0, 2.0]),
            "actuation.rotor_fault.time_s[1]",
            "inf)",
        ),
        (
            Box::new(|s| s.actuation.model = ActuationModel::Ideal),
            "actuation.rotor_fault",
            "hexarotor",
        ),
        (
            Box::new(|s| s.model.m_tip = -0.5),
            "model.m_tip",
            "[0, inf)",
        ),
        (
            Box::new(|s| {
                let mut n = SensorNoiseConfig::default();
                n.xi_std[3] = -1.0;
                s.sensing.noise = Some(n)
            }),
            "sensing.noise.xi_std[3]",
            "[0, inf)",
        ),
    ];
    for (f, field, range) in &cases {
        let mut sc = hard();
        f(&mut sc);
        let e = sc.validate().unwrap_err();
        assert_eq!(e.field(), *field, "{e}");
        let text = e.to_string();
        assert!(text.contains(range), "{field}: {text}");
    }
    // The same through the readers, as a partial document over the preset.
    let e = Scenario::from_json_str(
        r#"{"name": "hard", "disturbance": {"payload": {"mass_kg": [0.1, 7]}}}"#,
    )
    .unwrap_err();
    assert_eq!(e.field(), "disturbance.payload.mass_kg[1]");
    let sc = Scenario::from_json_str(
        r#"{"name": "hard", "actuation": {"rotor_fault": {"efficiency": [0.3, 0.4]}}}"#,
    )
    .unwrap();
    let f = sc.actuation.rotor_fault.unwrap();
    assert_eq!(
        (f.efficiency, f.time_s),
        ([0.3, 0.4], RotorFaultConfig::default().time_s)
    );
}
