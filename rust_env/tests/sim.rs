//! Closed-loop checks: the arbitrary-time claim, determinism, batch equivalence, config
//! validation and divergence handling.

use uam_env::agent::{AgentBatch, AgentConfig, Autoreset, BatchOut, INFO_LEN, OBS_DIM};
use uam_env::controller::PostTa;
use uam_env::{EstimatorKind, Overrides, Scenario, Sim, Termination};

fn run_metrics(sc: &Scenario) -> uam_env::metrics::Metrics {
    let mut sim = Sim::new(sc).expect("valid scenario");
    sim.run(&Overrides::nominal(&sc.controller), |_| {})
        .expect("valid overrides")
}

#[test]
fn oracle_converges_by_the_arbitrary_time_and_the_time_moves_with_t_a() {
    let mut times = Vec::new();
    for t_a in [1.0, 2.0, 3.0, 5.0] {
        let mut sc = Scenario::paper().with_estimator(EstimatorKind::Oracle);
        sc.controller.t_a = t_a;
        sc.sim.duration = t_a + 2.0;
        // After t_a the 1-ms zero-order hold leaves ~1e-3 rad on q2 under the soft `hold`
        // gains (sampling, not estimation: the oracle is exact at the sample instants), so
        // "stays settled" is judged at 1e-2 while the claim at t_a is checked at 1e-3.
        sc.sim.convergence_tol = 1e-2;
        // Start away from the reference so there is something to converge.
        sc.initial.xi = [0.3, -0.2, 0.1, 0.05, -0.05, 0.1, 0.2, -0.2];
        let mut sim = Sim::new(&sc).unwrap();
        let ov = Overrides::nominal(&sc.controller);
        let mut max_at_ta = f64::NAN;
        let mut early = 0.0f64;
        sim.run(&ov, |r| {
            let e = r.terms.eps1.amax();
            if (r.t - t_a).abs() < 0.5e-3 {
                max_at_ta = e;
            }
            if r.t < 0.5 * t_a {
                early = early.max(e);
            }
        })
        .unwrap();
        let m = sim.metrics();
        assert_eq!(m.terminated, None);
        assert!(
            max_at_ta < 1e-3,
            "t_a = {t_a}: max |eps1| at t_a = {max_at_ta}"
        );
        assert!(early > 1e-2, "the error was large before t_a/2");
        let tc = m.convergence_time_s.expect("settles");
        assert!(tc <= t_a, "t_a = {t_a}: converged at {tc}");
        times.push(tc);
    }
    // Convergence happens later for later t_a (and in the last part of [0, t_a]).
    for w in times.windows(2) {
        assert!(w[1] > w[0], "convergence times {times:?}");
    }
    for (tc, t_a) in times.iter().zip([1.0, 2.0, 3.0, 5.0]) {
        assert!(
            *tc > 0.3 * t_a,
            "convergence {tc} is not driven by t_a = {t_a}"
        );
    }
}

#[test]
fn same_seed_gives_bit_identical_runs_and_other_seeds_differ() {
    let mut sc = Scenario::randomized();
    sc.sim.duration = 2.0;
    let ov = Overrides::nominal(&sc.controller);
    let trace = |seed: u64| {
        let mut sim = Sim::with_seed(&sc, seed).unwrap();
        let mut v = Vec::new();
        sim.run(&ov, |r| v.push((r.state.xi, r.tau, r.d_hat)))
            .unwrap();
        v
    };
    let a = trace(11);
    let b = trace(11);
    let c = trace(12);
    assert!(a.iter().zip(&b).all(|(x, y)| x == y));
    assert!(a.iter().zip(&c).any(|(x, y)| x != y));
}

#[test]
fn batch_equals_single_runs_on_one_and_two_threads() {
    let mut sc = Scenario::randomized();
    sc.sim.duration = 1.0;
    let seeds: Vec<u64> = (100..108).collect();
    let ov = vec![Overrides::nominal(&sc.controller); seeds.len()];
    let singles: Vec<_> = seeds
        .iter()
        .map(|&s| {
            let mut sim = Sim::with_seed(&sc, s).unwrap();
            for _ in 0..50 {
                sim.step(10, &ov[0]).unwrap();
            }
            *sim.state()
        })
        .collect();
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let states = pool.install(|| {
            // The agent batch at its default period (10 physics steps) with the zero
            // residual: the nominal controller.
            let n = seeds.len();
            let mut batch = AgentBatch::new(AgentConfig::default(), &sc, n).unwrap();
            let (mut obs, mut fin) = (vec![0.0f32; n * OBS_DIM], vec![0.0f32; n * OBS_DIM]);
            let mut info = vec![0.0; n * INFO_LEN];
            let (mut reward, mut rc) = (vec![0.0; n], vec![0i64; n]);
            let (mut term, mut trunc) = (vec![false; n], vec![false; n]);
            macro_rules! buffers {
                ($final:expr) => {
                    BatchOut {
                        obs: &mut obs,
                        reward: &mut reward,
                        terminated: &mut term,
                        truncated: &mut trunc,
                        info: &mut info,
                        rule_count: &mut rc,
                        final_obs: $final,
                        actuation: None,
                        privileged: None,
                    }
                };
            }
            batch.reset(&seeds, None, None, buffers!(None)).unwrap();
            let zeros = vec![0.0; n * 8];
            for _ in 0..50 {
                let auto = Autoreset::SameStep { seeds: &seeds };
                batch.step(&zeros, auto, buffers!(Some(&mut fin))).unwrap();
            }
            batch
                .envs()
                .iter()
                .map(|e| *e.sim().state())
                .collect::<Vec<_>>()
        });
        assert_eq!(states, singles, "{threads} threads");
    }
}

#[test]
fn invalid_configs_name_their_field() {
    type Mutation = Box<dyn Fn(&mut Scenario)>;
    let cases: Vec<(&str, Mutation)> = vec![
        ("controller.t_a", Box::new(|s| s.controller.t_a = -1.0)),
        ("sim.dt", Box::new(|s| s.sim.dt = 0.0)),
        ("sim.dt", Box::new(|s| s.sim.dt = f64::NAN)),
        (
            "controller.s_hold",
            Box::new(|s| s.controller.s_hold = 0.001),
        ),
        ("estimator.mu_max", Box::new(|s| s.estimator.mu_max = 1.5)),
        ("estimator.k", Box::new(|s| s.estimator.k = 0)),
        ("model.m_u", Box::new(|s| s.model.m_u = -1.0)),
        (
            "sim.control_divisor",
            Box::new(|s| s.sim.control_divisor = 0),
        ),
    ];
    for (field, mutate) in cases {
        let mut sc = Scenario::paper();
        mutate(&mut sc);
        let err = Sim::new(&sc).expect_err(field);
        assert!(err.field().starts_with(field), "{field}: got {err}");
        assert!(err.to_string().contains(field), "{err}");
    }
    let mut sc = Scenario::paper();
    sc.estimator.sigma1_sets[2].a = 0.5; // a > b
    let err = sc.validate().unwrap_err();
    assert!(err.field().starts_with("estimator.sigma1_sets[2]"), "{err}");
}

#[test]
fn invalid_overrides_are_errors() {
    let sc = Scenario::paper();
    let mut sim = Sim::new(&sc).unwrap();
    let mut ov = Overrides::nominal(&sc.controller);
    ov.residual[3] = f64::NAN;
    let err = sim.step(1, &ov).unwrap_err();
    assert_eq!(err.field(), "overrides.residual[3]");
    let mut ov = Overrides::nominal(&sc.controller);
    ov.rho_1 = 0.0;
    assert_eq!(sim.step(1, &ov).unwrap_err().field(), "overrides.rho_1");
    assert_eq!(sim.steps_taken(), 0, "nothing moved");
}

#[test]
fn divergence_ends_with_a_reason_not_a_nan() {
    // A residual far beyond the controller's authority throws the base over.
    let mut sc = Scenario::paper();
    sc.sim.duration = 10.0;
    let mut sim = Sim::new(&sc).unwrap();
    let mut ov = Overrides::nominal(&sc.controller);
    ov.residual[4] = 500.0;
    sim.step(10_000, &ov).unwrap();
    let why = sim.terminated().expect("diverged");
    assert!(matches!(
        why,
        Termination::AttitudeSingularity | Termination::NonFinite | Termination::ErrorBound
    ));
    assert!(
        sim.state().is_finite(),
        "the last state handed out is finite"
    );
    let m = sim.metrics();
    assert_eq!(m.terminated, Some(why));
    // Stepping a finished episode does nothing.
    assert_eq!(
        sim.step(10, &Overrides::nominal(&sc.controller)).unwrap(),
        0
    );
}

#[test]
fn scenario_round_trips_through_toml_and_json() {
    for sc in [Scenario::paper(), Scenario::randomized()] {
        let toml_text = sc.to_toml_string().unwrap();
        assert_eq!(
            Scenario::from_toml_str(&toml_text).unwrap(),
            sc,
            "{toml_text}"
        );
        let json = sc.to_json_string().unwrap();
        assert_eq!(Scenario::from_json_str(&json).unwrap(), sc);
    }
    let err = Scenario::from_toml_str("[controller]\nt_a = 0.0\n").unwrap_err();
    assert_eq!(err.field(), "controller.t_a");
    let err = Scenario::from_toml_str("[controller]\nbogus = 1\n").unwrap_err();
    assert!(err.to_string().contains("bogus"), "{err}");
}

#[test]
fn literal_post_ta_mode_is_available_and_runs() {
    let mut sc = Scenario::paper();
    sc.controller.post_ta = PostTa::Literal;
    sc.sim.duration = 5.0;
    let m = run_metrics(&sc);
    assert!(m.t_end > 0.0);
}

// ------------------------------------------------------------------ control_divisor > 1

/// The paper scenario with a short episode, errors at t = 0 and the K-FRI estimator.
fn divisor_scenario(divisor: u32) -> Scenario {
    let mut sc = Scenario::paper();
    sc.sim.duration = 0.3;
    sc.sim.control_divisor = divisor;
    sc.initial.xi = [0.12, -0.08, 0.05, 0.03, -0.04, 0.06, 0.2, -0.15];
    sc
}

fn first_record(sc: &Scenario, gamma_scale: f64) -> uam_env::sim::ControlRecord {
    let mut sim = Sim::new(sc).unwrap();
    let mut ov = Overrides::nominal(&sc.controller);
    ov.gamma_scale = gamma_scale;
    sim.step(1, &ov).unwrap();
    *sim.last_control().unwrap()
}

#[test]
fn estimator_period_is_dt_times_control_divisor() {
    // The estimator's first update from its zero parameters is one Euler step of E18, so
    // d_hat is proportional to Gamma * gamma_scale * (control period). Run A: dt = 1e-3,
    // divisor 2, gamma_scale 1 (period 2e-3). Run B: dt = 1e-3, divisor 1, gamma_scale 2
    // (period 1e-3). Both see the same state at t = 0, so their first d_hat must agree to the
    // bit (scaling by 2 is exact). An estimator stepped with dt instead of dt * divisor gives
    // run A half of run B's d_hat.
    let a = first_record(&divisor_scenario(2), 1.0);
    let b = first_record(&divisor_scenario(1), 2.0);
    assert!(a.d_hat.amax() > 1e-6, "the estimator moved: {}", a.d_hat);
    assert_eq!(a.terms, b.terms);
    assert_eq!(
        a.d_hat, b.d_hat,
        "period 2 dt with Gamma vs dt with 2 Gamma"
    );
    // And run B is twice a divisor-1 run with gamma_scale 1.
    let c = first_record(&divisor_scenario(1), 1.0);
    assert_eq!(b.d_hat, c.d_hat * 2.0);
}

/// A separate estimator stepped on one update of a run: its errors and `M^-1 delta` at the
/// update's state (the plant without mismatch), `gamma_scale` 1, period `period`.
fn replay_estimate(
    est: &mut uam_env::estimator::AnyEstimator,
    plant: &uam_env::plant::Plant,
    rec: &uam_env::sim::ControlRecord,
    period: f64,
) -> uam_env::types::Vec8 {
    let m = plant.dynamics(&rec.state.xi, &rec.state.xi_dot).m;
    let minv_delta = m.lu().solve(&rec.terms.delta).unwrap();
    uam_env::estimator::Estimator::step(
        est,
        &uam_env::estimator::EstimatorInput {
            eps1: &rec.terms.eps1,
            eps2: &rec.terms.eps2,
            minv_delta: &minv_delta,
            gamma_scale: 1.0,
            dt: period,
            d_true: &rec.d,
            xi_dot: &rec.measured.xi_dot,
            dynamics: &plant.dynamics(&rec.measured.xi, &rec.measured.xi_dot),
            tau_prev: None,
            delay: 0,
        },
    )
}

#[test]
fn control_updates_every_divisor_steps_hold_tau_and_step_the_estimator_at_that_period() {
    // Replays a divisor-3 run: (1) the updates happen at t = k * 3 dt; (2) between them the
    // plant is three RK4 steps with the update's tau held (disturbance at the stage times);
    // (3) a separate estimator fed each update's errors and M^-1 delta with dt = 3e-3
    // reproduces every d_hat of the run (an estimator stepped with 1e-3 would drift off at
    // once).
    let divisor = 3;
    let sc = divisor_scenario(divisor);
    let dt = sc.sim.dt;
    let period = dt * divisor as f64;
    let plant = uam_env::plant::Plant::new(sc.model);
    let dist = sc.disturbance.sample(sc.seed, sc.sim.duration);
    let mut est = uam_env::estimator::AnyEstimator::new(&sc.estimator).unwrap();
    let mut sim = Sim::new(&sc).unwrap();
    let ov = Overrides::nominal(&sc.controller);
    let mut records = Vec::new();
    sim.run(&ov, |r| records.push(*r)).unwrap();
    assert_eq!(sim.terminated(), None);
    assert_eq!(
        records.len() as u64,
        sc.sim.n_steps().div_ceil(divisor as u64)
    );
    for (k, rec) in records.iter().enumerate() {
        assert!(
            (rec.t - k as f64 * period).abs() < 1e-12,
            "update {k} at t = {}",
            rec.t
        );
        // (3) The estimator at period dt * divisor.
        let d_hat = replay_estimate(&mut est, &plant, rec, period);
        assert!(
            (d_hat - rec.d_hat).amax() <= 1e-9 * (1.0 + rec.d_hat.amax()),
            "update {k}: replayed d_hat {d_hat} vs the run's {}",
            rec.d_hat
        );
        // (2) Zero-order hold over `divisor` physics steps.
        if let Some(next) = records.get(k + 1) {
            let mut s = rec.state;
            for j in 0..divisor {
                let t = rec.t + j as f64 * dt;
                s = plant
                    .rk4_step(&s, t, dt, &rec.tau, |x| dist.eval(x))
                    .unwrap();
            }
            let err = (s.xi - next.state.xi).amax() + (s.xi_dot - next.state.xi_dot).amax();
            assert!(err < 1e-12, "update {k}: held-tau replay off by {err}");
        }
    }
    assert!(records.last().unwrap().d_hat.amax() > 1e-3);
}

#[test]
fn the_simulated_d_ext_is_the_disturbance_within_the_sine_grid_tolerance() {
    // Without mismatch, sensing or actuation the reported lumped disturbance is exactly the
    // d_ext the plant felt at the update: with only the paper's term it is that term's
    // value bit for bit; with multi-sines (rotated on the step grid) it is the pure
    // `eval(t)` within the documented tolerance per unit amplitude, and never bit-equal
    // throughout (the grid is in use).
    use uam_env::disturbance::{MultiSineConfig, SINE_GRID_TOLERANCE};
    let mut sines = Scenario::paper();
    sines.disturbance.multisine = Some(MultiSineConfig::default());
    for (sc, exact) in [(Scenario::paper(), true), (sines, false)] {
        let ov = Overrides::nominal(&sc.controller);
        let mut sim = Sim::with_seed(&sc, 3).unwrap();
        let e = sim.disturbance().clone();
        let amp: f64 = 1.0
            + e.multisine_components()
                .iter()
                .map(|c| c.amplitude)
                .sum::<f64>();
        let (mut n, mut differ) = (0, 0);
        sim.step_with(5000, &ov, |rec| {
            let want = e.eval(rec.t);
            if exact {
                assert_eq!(rec.d, want, "t = {}", rec.t);
            } else {
                assert!(
                    (rec.d - want).amax() <= SINE_GRID_TOLERANCE * amp,
                    "t = {}",
                    rec.t
                );
            }
            n += 1;
            differ += usize::from(rec.d != want);
        })
        .unwrap();
        assert_eq!(n, 5000);
        assert_eq!(differ == 0, exact, "{differ} of {n} updates differ");
    }
}

// ------------------------------------------------------------------ tilt termination

/// Tilt of body z from the vertical from the rotation matrix (independent of the Euler
/// shortcut `acos(cos phi cos theta)` the simulation uses).
fn tilt_of(xi: &uam_env::Vec8) -> f64 {
    let z = uam_env::plant::rotation(xi[3], xi[4], xi[5]) * uam_env::types::Vec3::z();
    z.z.clamp(-1.0, 1.0).acos()
}

#[test]
fn an_open_loop_rolling_quadrotor_ends_tilt_with_every_recorded_quantity_finite() {
    // Rotors 0 and 1 (azimuths 45 and 135 degrees, +y) at full thrust, 2 and 3 off: a roll
    // torque. The pitch stays small, so without the tilt bound the vehicle would roll
    // through the vertical and on, with nothing to end the episode.
    let mut sc = Scenario::preset("underactuated").unwrap();
    sc.disturbance = Default::default();
    sc.sensing = Default::default();
    sc.sim.duration = 5.0;
    let bound = sc
        .sim
        .tilt_bound(sc.actuation.model)
        .expect("rotors: bounded");
    assert_eq!(bound, std::f64::consts::FRAC_PI_2);
    let mut sim = Sim::new(&sc).unwrap();
    let m = sc.actuation.thrust_max_n;
    let mut seen = Vec::new();
    while !sim.done() {
        sim.step_open_loop(&[m, m, 0.0, 0.0], [0.0; 2], |s| {
            seen.push((*s.state(), s.rotor_thrusts().to_vec(), s.terminated()))
        })
        .unwrap();
    }
    assert_eq!(sim.terminated(), Some(Termination::Tilt));
    let (last, before) = seen.split_last().unwrap();
    assert!(before.len() > 50, "it took a while to roll over");
    for (state, thrusts, why) in before {
        assert_eq!(*why, None);
        assert!(tilt_of(&state.xi) <= bound + 1e-12, "{:?}", state.xi);
        assert!(state.is_finite() && thrusts.iter().all(|f| f.is_finite()));
    }
    assert!(
        tilt_of(&last.0.xi) > bound - 1e-12,
        "ended at tilt {}",
        tilt_of(&last.0.xi)
    );
    assert!(
        last.0.xi[4].abs() < 0.5,
        "mostly a roll, the chart far from its bound: theta {}",
        last.0.xi[4]
    );
    assert!(last.0.is_finite() && sim.state().is_finite());
    assert_eq!(sim.metrics().terminated, Some(Termination::Tilt));
    assert_eq!(Termination::Tilt.as_str(), "tilt");
}

/// A closed-loop quadrotor thrown over by a roll residual beyond its authority: the
/// largest `|tau|` recorded, the end, and whether every recorded quantity was finite.
fn thrown_over(max_tilt: Option<f64>, seed: u64) -> (f64, Option<Termination>, bool) {
    let mut sc = Scenario::preset("underactuated")
        .unwrap()
        .with_estimator(EstimatorKind::None);
    sc.disturbance = Default::default();
    sc.sensing = Default::default();
    sc.sim.max_tilt = max_tilt;
    let mut ov = Overrides::nominal(&sc.controller);
    ov.residual[3] = 2.0;
    let mut sim = Sim::with_seed(&sc, seed).unwrap();
    let (mut peak, mut finite) = (0.0f64, true);
    sim.run(&ov, |r| {
        peak = peak.max(r.tau.amax()).max(r.tau_applied.amax());
        finite &= r.state.is_finite()
            && [
                r.tau,
                r.tau_applied,
                r.d,
                r.d_hat,
                r.terms.eps1,
                r.terms.eps2,
            ]
            .iter()
            .all(|v| v.iter().all(|x| x.is_finite()));
    })
    .unwrap();
    (peak, sim.terminated(), finite)
}

#[test]
fn a_thrown_over_quadrotor_ends_tilt_before_its_command_grows_without_bound() {
    for seed in 0..3 {
        let (peak, why, finite) = thrown_over(None, seed);
        assert_eq!(why, Some(Termination::Tilt), "seed {seed}");
        assert!(finite, "seed {seed}");
        // The vehicle's whole collective thrust is 48 N: 1e4 is far above any command a
        // flying vehicle sees, far below the 1e160-1e298 the same run reaches unbounded.
        assert!(peak < 1e4, "seed {seed}: |tau| reached {peak:e}");
        // Without the bound (just under pi) the same run goes on to absurd commands.
        let (loose, ..) = thrown_over(Some(3.1), seed);
        assert!(
            loose > 1e100,
            "seed {seed}: unbounded run peaked at {loose:e}"
        );
    }
}

#[test]
fn the_tilt_bound_is_validated_and_off_for_the_ideal_actuation_unless_given() {
    for bad in [
        0.0,
        -0.1,
        std::f64::consts::PI,
        4.0,
        f64::NAN,
        f64::INFINITY,
    ] {
        let mut sc = Scenario::preset("realistic").unwrap();
        sc.sim.max_tilt = Some(bad);
        let err = sc.validate().expect_err("bad max_tilt");
        assert_eq!(err.field(), "sim.max_tilt", "{err}");
    }
    // The ideal presets: no bound (bit-identical to before the bound); rotor levels: pi/2.
    for name in uam_env::PRESETS {
        let sc = Scenario::preset(name).unwrap();
        let b = sc.sim.tilt_bound(sc.actuation.model);
        if sc.actuation.model == uam_env::actuation::ActuationModel::Ideal {
            assert_eq!(b, None, "{name}");
        } else {
            assert_eq!(b, Some(std::f64::consts::FRAC_PI_2), "{name}");
        }
    }
    // An initial attitude at or beyond the bound is refused, naming the roll.
    let mut sc = Scenario::preset("underactuated").unwrap();
    sc.initial.xi[3] = 1.56; // + the offset 0.02: beyond pi/2
    assert!(sc.validate().is_err_and(|e| e.field() == "initial.xi[3]"));
    sc.initial.xi[3] = 1.54;
    assert!(sc.validate().is_ok());
    sc.initial.xi[3] = 1.0;
    sc.initial.xi[4] = 0.9; // acos(cos 1 cos 0.9) = 1.2 (+ the offsets)
    assert!(sc.validate().is_ok());
    sc.initial.xi[4] = 1.2; // acos(cos 1 cos 1.2) = 1.37; with offsets 0.02: 1.385
    sc.sim.max_tilt = Some(1.38);
    assert!(sc.validate().is_err_and(|e| e.field() == "initial.xi[3]"));
    sc.sim.max_tilt = Some(1.39);
    assert!(sc.validate().is_ok());
    // Given explicitly, it also bounds the ideal actuation: the paper's run, thrown over.
    let mut sc = Scenario::paper();
    sc.sim.duration = 5.0;
    sc.sim.max_tilt = Some(0.5);
    let mut sim = Sim::new(&sc).unwrap();
    let mut ov = Overrides::nominal(&sc.controller);
    ov.residual[3] = 200.0;
    sim.step(5_000, &ov).unwrap();
    assert_eq!(sim.terminated(), Some(Termination::Tilt));
    assert!(tilt_of(&sim.state().xi) > 0.5 && sim.state().xi[4].abs() <= sc.sim.max_abs_theta);
    // And it round-trips through the readers; absent stays absent.
    let text = sc.to_toml_string().unwrap();
    assert!(text.contains("max_tilt = 0.5"), "{text}");
    assert_eq!(Scenario::from_toml_str(&text).unwrap(), sc);
    let paper = Scenario::paper().to_toml_string().unwrap();
    assert!(!paper.contains("max_tilt"));
}

#[test]
fn the_estimate_the_law_receives_is_the_estimators_low_passed_by_output_tau_s() {
    // Replays a run with `estimator.output_tau_s = 0.02`: an estimator fed each update's
    // errors gives the raw estimate, and the first-order low-pass written out here
    // (y += (1 - e^(-T/tau)) (x - y), from the first raw value) must give every d_hat the
    // run reported and the law used. Then the filter is not the identity: the raw and the
    // filtered estimate part by more than the tolerance.
    let mut sc = divisor_scenario(2);
    let tau = 0.02;
    sc.estimator.output_tau_s = tau;
    let period = sc.sim.dt * 2.0;
    let plant = uam_env::plant::Plant::new(sc.model);
    let mut est = uam_env::estimator::AnyEstimator::new(&sc.estimator).unwrap();
    let mut sim = Sim::new(&sc).unwrap();
    let mut records = Vec::new();
    sim.run(&Overrides::nominal(&sc.controller), |r| records.push(*r))
        .unwrap();
    let a = 1.0 - (-period / tau).exp();
    let mut y: Option<uam_env::types::Vec8> = None;
    let mut parted = 0.0_f64;
    for (k, rec) in records.iter().enumerate() {
        let raw = replay_estimate(&mut est, &plant, rec, period);
        let f = match y {
            None => raw,
            Some(prev) => prev + (raw - prev) * a,
        };
        y = Some(f);
        assert!(
            (f - rec.d_hat).amax() <= 1e-9 * (1.0 + f.amax()),
            "update {k}: filtered {f} vs the run's {}",
            rec.d_hat
        );
        parted = parted.max((raw - f).amax());
    }
    assert!(
        parted > 1e-3,
        "raw and filtered estimates never parted: {parted}"
    );
}

#[test]
fn a_negative_or_huge_output_time_constant_is_refused_by_name() {
    for bad in [-0.01, f64::NAN, 2e3] {
        let mut sc = Scenario::paper();
        sc.estimator.output_tau_s = bad;
        let Err(err) = Sim::new(&sc) else {
            panic!("output_tau_s = {bad} was accepted");
        };
        assert_eq!(err.field(), "estimator.output_tau_s", "{err}");
    }
}

// ---------------------------------------------------------------------------------------------
// Disturbance observer (kind `observer`, docs/model.md §6.9)
// ---------------------------------------------------------------------------------------------

/// `level` with law `law` and the observer, `duration` s.
fn observer_scenario(level: &str, law: uam_env::controller::Law, duration: f64) -> Scenario {
    let mut sc = Scenario::preset(level)
        .unwrap()
        .with_estimator(EstimatorKind::Observer);
    sc.controller.law = law;
    sc.sim.duration = duration;
    sc
}

fn records_of(sc: &Scenario, seed: u64) -> Vec<uam_env::sim::ControlRecord> {
    let mut sim = Sim::with_seed(sc, seed).unwrap();
    let mut records = Vec::new();
    sim.run(&Overrides::nominal(&sc.controller), |r| records.push(*r))
        .unwrap();
    assert_eq!(
        sim.terminated(),
        None,
        "{} {:?}",
        sc.name,
        sc.controller.law
    );
    records
}

#[test]
fn observer_replay_pairs_each_measured_acceleration_with_the_command_that_caused_it() {
    // Every law, without latency (`randomized`: noise and mismatch) and with 10 updates of it
    // (`realistic`: rotors, servos, 10 ms): the run's d_hat is the observer's formula written
    // out here over the records: the measured velocities' difference through the nominal
    // model at the measured state, minus the command sent `n` updates before the previous
    // (n = latency / T), low-passed with a = 1 - exp(-T / observer_tau_s); 0 until update
    // n + 1. A command one update off, or the latency ignored, moves d_hat by the commands'
    // step (newtons), far above the 1e-9 of rounding.
    use uam_env::controller::Law;
    for level in ["randomized", "realistic"] {
        for law in Law::ALL {
            let sc = observer_scenario(level, law, 0.3);
            let period = sc.sim.control_period();
            let n = sc.sensing.delay_updates(period);
            assert_eq!(n, if level == "realistic" { 10 } else { 0 });
            let nominal = uam_env::plant::Plant::new(sc.model);
            let a = 1.0 - (-period / sc.estimator.observer_tau_s).exp();
            let recs = records_of(&sc, 1000);
            let mut d_hat = uam_env::types::Vec8::zeros();
            for k in 0..recs.len() {
                if k > n {
                    let (m, v) = (&recs[k].measured, recs[k - 1].measured.xi_dot);
                    let dn = nominal.dynamics(&m.xi, &m.xi_dot);
                    let d_meas =
                        dn.m * ((m.xi_dot - v) / period) + dn.h + dn.g - recs[k - 1 - n].tau;
                    d_hat += (d_meas - d_hat) * a;
                }
                let got = recs[k].d_hat;
                assert!(
                    (got - d_hat).amax() <= 1e-9 * (1.0 + d_hat.amax()),
                    "{level} {law:?} update {k}: run {got} vs replay {d_hat}"
                );
            }
            assert!(d_hat.amax() > 0.1, "{level} {law:?}: the observer moved");
        }
    }
}

#[test]
fn observer_tracks_the_lumped_disturbance_on_the_exact_model() {
    // `paper` started on the reference: exact model, ideal actuation, no noise or latency,
    // so d = d_ext (the paper's sin(pi t / 8), 0.2 of it on the last five channels). Each
    // update's d_meas is the mean of d over the period that ended, which is d at its midpoint
    // to O(T^2); the estimate is that low-passed. Against the same filter run on
    // (d_{k-1} + d_k) / 2 from the records over 10 s: measured within 2.03e-4 N (paper,
    // pd, mpc) and 2.13e-4 N (geometric), the same for every law: the differencing's
    // mean-value error along the reference's motion (M_n, h_n, G_n at the end of the
    // period, T / 2 of it, a 10 s pattern). Tolerance 5e-4 N. The estimate's lag behind d
    // itself, ~tau |d'| = 0.05 pi / 8 = 2e-2 N, is what comparing with the filter removes.
    use uam_env::controller::Law;
    for law in Law::ALL {
        let sc = observer_scenario("paper", law, 10.0).started_on_reference();
        let a = 1.0 - (-sc.sim.control_period() / sc.estimator.observer_tau_s).exp();
        let recs = records_of(&sc, 0);
        let mut y = uam_env::types::Vec8::zeros();
        let mut worst = 0.0f64;
        for k in 1..recs.len() {
            let mid = (recs[k - 1].d + recs[k].d) * 0.5;
            y += (mid - y) * a;
            worst = worst.max((recs[k].d_hat - y).amax());
        }
        assert!(worst < 5e-4, "{law:?}: off the low-passed d by {worst} N");
    }
}

#[test]
fn observer_runs_are_bit_identical_per_seed_and_reset_clears_them() {
    use uam_env::controller::Law;
    let sc = observer_scenario("realistic", Law::Pd, 0.5);
    let a = records_of(&sc, 1003);
    assert_eq!(a, records_of(&sc, 1003));
    assert_ne!(a, records_of(&sc, 1004));
    // A reset to the same seed after another episode replays it exactly.
    let mut sim = Sim::with_seed(&sc, 1004).unwrap();
    let ov = Overrides::nominal(&sc.controller);
    sim.run(&ov, |_| {}).unwrap();
    sim.reset(1003);
    let mut b = Vec::new();
    sim.run(&ov, |r| b.push(*r)).unwrap();
    assert_eq!(a, b);
}
