//! Criterion benchmarks of the core: one physics step (controller + estimator + RK4), the
//! 40-s paper run, and a batch of 1024 simulations x 10 steps.
//!
//! `cargo bench --bench sim` (add `-- --quick` for a shorter run).

use criterion::{black_box, criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use uam_env::{Batch, EstimatorKind, Overrides, Scenario, Sim};

fn one_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("step");
    for (name, sc) in [
        ("paper_kfri", Scenario::paper()),
        (
            "paper_tsk",
            Scenario::paper().with_estimator(EstimatorKind::Tsk),
        ),
        ("randomized_kfri", Scenario::randomized()),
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
        let seeds: Vec<u64> = (0..1024).collect();
        let mut batch = Batch::new(&sc, &seeds).unwrap();
        let ov = vec![Overrides::nominal(&sc.controller); 1024];
        batch.step(1000, &ov).unwrap();
        g.throughput(Throughput::Elements(1024 * 10));
        // Stepping the same batch on: 10 steps are 0.01 s of a 40-s episode, so the
        // benchmark's few hundred iterations stay mid-episode.
        g.bench_function(format!("{name}_1024x10_steps"), |b| {
            b.iter(|| batch.step(black_box(10), &ov).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, one_step, paper_run, batch);
criterion_main!(benches);
