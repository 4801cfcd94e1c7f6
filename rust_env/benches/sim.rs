//! Criterion benchmarks of the core: one physics step (controller + estimator + RK4), the
//! same with the realistic hexarotor between controller and plant, the 40-s paper run, and
//! the product's batch (`AgentBatch`, what the vector environments step) of 1024
//! environments x one agent step (10 physics steps), and one step of each control law
//! (`law_step`); `mpc`: the MPC's solve time per update, median and p99, and its iterations
//! on every hardware level and over horizons (printed), and one solving update (criterion).
//!
//! `cargo bench --bench sim` (add `-- --quick` for a shorter run; `-- mpc` for the MPC's).

use criterion::{black_box, criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use uam_env::actuation::ActuationConfig;
use uam_env::agent::{AgentBatch, AgentConfig, Autoreset, BatchBuffers};
use uam_env::controller::Law;
use uam_env::{EstimatorKind, Overrides, Scenario, Sim};

/// The paper scenario started on the reference (ideal actuation): the baseline of the
/// hexarotor case.
fn on_reference() -> Scenario {
    Scenario::paper().started_on_reference()
}

/// The paper scenario flown by a hexarotor with the default limits, started on the
/// reference and without motor/servo lag (the paper's gains do not survive the default lags,
/// see the README), so that the benchmark stays mid-episode on a live run; the allocation,
/// motor and servo updates run every step all the same (a zero time constant is an exact
/// lag with decay 0).
fn hexarotor_scenario() -> Scenario {
    let mut sc = on_reference();
    sc.actuation = ActuationConfig {
        motor_time_constant_s: 0.0,
        servo_time_constant_s: 0.0,
        ..ActuationConfig::hexarotor()
    };
    sc
}

/// The suite's `realistic` level and its ideal counterpart (the same scenario with the ideal
/// actuation and no latency). The paper's controller loses `realistic` within 0.19-0.86 s
/// (README), so these two are warmed 100 steps and measured over 50: the rule base is young,
/// but every realistic step runs allocation, motors, servos and the latency buffer.
fn realistic_pair() -> [(&'static str, Scenario); 2] {
    let real = Scenario::preset("realistic").expect("a preset");
    let mut ideal = real.clone();
    ideal.actuation.model = uam_env::actuation::ActuationModel::Ideal;
    ideal.sensing.latency_s = 0.0;
    [("realistic_kfri", real), ("realistic_kfri_ideal", ideal)]
}

fn suite_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("suite_step");
    for (name, sc) in realistic_pair() {
        let ov = Overrides::nominal(&sc.controller);
        let mut warm = Sim::with_seed(&sc, 7).unwrap();
        warm.step(100, &ov).unwrap();
        let mut probe = warm.clone();
        probe.step(50, &ov).unwrap();
        assert!(
            probe.terminated().is_none(),
            "{name} ended inside the measured steps"
        );
        g.bench_function(name, |b| {
            b.iter_batched_ref(
                || warm.clone(),
                |sim| sim.step(black_box(50), &ov).unwrap(),
                BatchSize::SmallInput,
            )
        });
    }
    g.finish();
}

fn one_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("step");
    for (name, sc) in [
        ("paper_kfri", Scenario::paper()),
        (
            "paper_tsk",
            Scenario::paper().with_estimator(EstimatorKind::Tsk),
        ),
        ("randomized_kfri", Scenario::randomized()),
        ("on_reference_kfri_ideal", on_reference()),
        ("on_reference_kfri_hexarotor", hexarotor_scenario()),
    ] {
        let ov = Overrides::nominal(&sc.controller);
        let mut warm = Sim::with_seed(&sc, 7).unwrap();
        // Mid-episode, with the rule base grown, as an agent sees it.
        warm.step(5_000, &ov).unwrap();
        g.bench_function(name, |b| {
            b.iter_batched_ref(
                || warm.clone(),
                |sim| sim.step(black_box(100), &ov).unwrap(),
                BatchSize::SmallInput,
            )
        });
    }
    g.finish();
}

/// One physics step of each law, with no estimator so that the law's own cost shows: on
/// the paper's scenario started on the reference (ideal actuation), and on `realistic`
/// (hexarotor, latency; the paper's law loses it within a second, so all three are warmed
/// 100 steps and measured over 50, as `suite_step`).
fn law_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("law_step");
    for law in Law::ALL {
        for (level, sc, warm_steps, steps) in [
            ("on_reference_none", on_reference(), 1_000, 100),
            (
                "realistic_none",
                Scenario::preset("realistic").expect("a preset"),
                100,
                50,
            ),
        ] {
            let mut sc = sc.with_estimator(EstimatorKind::None);
            sc.controller.law = law;
            let ov = Overrides::nominal(&sc.controller);
            let mut warm = Sim::with_seed(&sc, 7).unwrap();
            warm.step(warm_steps, &ov).unwrap();
            let mut probe = warm.clone();
            probe.step(steps, &ov).unwrap();
            let name = format!("{level}_{}", law.as_str());
            assert!(
                probe.terminated().is_none(),
                "{name} ended inside the measured steps"
            );
            g.bench_function(name, |b| {
                b.iter_batched_ref(
                    || warm.clone(),
                    |sim| sim.step(black_box(steps), &ov).unwrap(),
                    BatchSize::SmallInput,
                )
            });
        }
    }
    g.finish();
}

fn paper_run(c: &mut Criterion) {
    let mut g = c.benchmark_group("paper_run_40s");
    g.sample_size(10);
    for kind in [EstimatorKind::Kfri, EstimatorKind::Tsk] {
        let sc = Scenario::paper().with_estimator(kind);
        let ov = Overrides::nominal(&sc.controller);
        g.bench_function(format!("{kind:?}"), |b| {
            b.iter(|| {
                let mut sim = Sim::new(&sc).unwrap();
                sim.run(&ov, |_| {}).unwrap().t_end
            })
        });
    }
    g.finish();
}

fn batch(c: &mut Criterion) {
    let mut g = c.benchmark_group("batch");
    g.sample_size(10);
    for (name, sc) in [
        ("paper", Scenario::paper()),
        ("randomized", Scenario::randomized()),
    ] {
        let n = 1024;
        let seeds: Vec<u64> = (0..n as u64).collect();
        let mut batch = AgentBatch::new(AgentConfig::default(), &sc, n).unwrap();
        let mut buf = BatchBuffers::new(n);
        let zeros = vec![0.0; n * batch.act_dim()];
        let auto = Autoreset::SameStep { seeds: &seeds };
        batch.reset(&seeds, None, None, buf.out(true)).unwrap();
        // 1000 physics steps in: past the start-up transient, the rule bases grown.
        for _ in 0..100 {
            batch.step(&zeros, auto, buf.out(true)).unwrap();
        }
        g.throughput(Throughput::Elements(n as u64 * 10));
        // One agent step is 0.01 s of a 40-s episode, so the benchmark's few hundred
        // iterations stay mid-episode (and an episode that ended is reset, SB3-style).
        g.bench_function(format!("{name}_1024x10_steps"), |b| {
            b.iter(|| batch.step(black_box(&zeros), auto, buf.out(true)).unwrap())
        });
    }
    g.finish();
}

/// The control updates of a 10-s closed-loop MPC episode on `level` (estimator `none`),
/// each timed alone: `(solve update times, other update times, iterations per solve)`, s.
fn mpc_update_times(level: &str, horizon: usize) -> (Vec<f64>, Vec<f64>, Vec<u32>) {
    let mut sc = Scenario::preset(level)
        .expect("a preset")
        .with_estimator(EstimatorKind::None);
    sc.controller.law = Law::Mpc;
    sc.controller.mpc.horizon = horizon;
    sc.controller.mpc.moves = sc.controller.mpc.moves.min(horizon);
    sc.sim.duration = 10.0;
    let ov = Overrides::nominal(&sc.controller);
    let mut sim = Sim::with_seed(&sc, 7).unwrap();
    let divisor = u64::from(sc.sim.control_divisor);
    let (mut solve, mut other, mut iters) = (Vec::new(), Vec::new(), Vec::new());
    while !sim.done() {
        let before = sim.mpc_stats().unwrap().solves;
        let t0 = std::time::Instant::now();
        sim.step(divisor, &ov).unwrap();
        let dt = t0.elapsed().as_secs_f64();
        let st = sim.mpc_stats().unwrap();
        if st.solves > before {
            solve.push(dt);
            iters.push(st.last_iterations);
        } else {
            other.push(dt);
        }
    }
    (solve, other, iters)
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn mpc(c: &mut Criterion) {
    println!(
        "mpc: cargo bench --bench sim -- mpc (one thread; 10-s episodes, seed 7, estimator none)"
    );
    let report = |level: &str, horizon: usize| {
        let (mut s, mut o, it) = mpc_update_times(level, horizon);
        let mut it: Vec<f64> = it.into_iter().map(f64::from).collect();
        println!(
            "mpc {level} horizon {horizon}: {} solves, solving update median {:.3} ms p99 {:.3} ms max {:.3} ms; \
             held update median {:.4} ms; iterations median {} p99 {} max {}",
            s.len(),
            1e3 * quantile(&mut s, 0.5),
            1e3 * quantile(&mut s, 0.99),
            1e3 * quantile(&mut s, 1.0),
            1e3 * quantile(&mut o, 0.5),
            quantile(&mut it, 0.5),
            quantile(&mut it, 0.99),
            quantile(&mut it, 1.0),
        );
    };
    for level in ["actuated", "realistic", "underactuated", "hard"] {
        report(level, 20);
    }
    for horizon in [10, 40, 80] {
        report("hard", horizon);
    }
    let mut g = c.benchmark_group("mpc");
    for level in ["realistic", "hard"] {
        let mut sc = Scenario::preset(level)
            .expect("a preset")
            .with_estimator(EstimatorKind::None);
        sc.controller.law = Law::Mpc;
        let ov = Overrides::nominal(&sc.controller);
        let mut warm = Sim::with_seed(&sc, 7).unwrap();
        // 1 s in, at an update that solves (every 10 updates from the first).
        warm.step(1000, &ov).unwrap();
        g.bench_function(format!("solving_update_{level}"), |b| {
            b.iter_batched_ref(
                || warm.clone(),
                |sim| sim.step(black_box(1), &ov).unwrap(),
                BatchSize::SmallInput,
            )
        });
    }
    g.finish();
}

criterion_group!(benches, one_step, suite_step, law_step, paper_run, batch, mpc);
criterion_main!(benches);
