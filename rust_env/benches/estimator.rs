//! Criterion benchmarks of the TSK/K-FRI estimator step (`cargo bench --bench estimator`).
//!
//! - `matched_step/initial_25`: one matched step on the paper's 25-rule base;
//! - `matched_step/grown_4000`: one matched step on a base grown to 4000 rules by a
//!   deterministic raster sweep of observations;
//! - `unmatched_step/initial_25`, `unmatched_step/grown_4000`: one unmatched step that
//!   scans the base for the K closest rules, interpolates and appends a rule (the base grows
//!   from 25 to 100, resp. from 4000 to 4200 rules, and is reset outside the timed region);
//! - `unmatched_step/full_fallback_4000`: one unmatched step on a full 4000-rule base
//!   (K-closest fallback, nothing added);
//! - `run/40000_steps`: a 40-s run at dt = 1e-3 on a synthetic decaying error trajectory.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use uam_env::estimator::{AnyEstimator, Estimator, EstimatorConfig, EstimatorInput, TskEstimator};
use uam_env::plant::Dynamics;
use uam_env::types::{Mat8, Vec8};

const DT: f64 = 1e-3;

struct Obs {
    e1: Vec8,
    e2: Vec8,
    z: Vec8,
    d: Vec8,
    dynamics: Dynamics,
}

impl Obs {
    fn new(s1: f64, s2: f64) -> Self {
        let mut e1 = Vec8::from_element(0.1 * s1);
        let mut e2 = Vec8::from_element(-0.1 * s2);
        e1[4] = -s1;
        e2[1] = s2;
        Obs {
            e1,
            e2,
            z: Vec8::from_fn(|i, _| 1e-3 * (i as f64 - 3.5)),
            d: Vec8::zeros(),
            dynamics: Dynamics {
                m: Mat8::identity(),
                h: Vec8::zeros(),
                g: Vec8::zeros(),
            },
        }
    }

    fn input(&self) -> EstimatorInput<'_> {
        EstimatorInput {
            eps1: &self.e1,
            eps2: &self.e2,
            minv_delta: &self.z,
            gamma_scale: 1.0,
            dt: DT,
            d_true: &self.d,
            xi_dot: &self.d,
            dynamics: &self.dynamics,
            tau_prev: None,
            delay: 0,
        }
    }
}

/// Grows the default K-FRI estimator to `target` rules by sweeping sigma_2 rows over
/// sigma_1 in [0, 3]; returns the estimator and the largest sigma_2 the sweep reached.
fn grown(target: usize) -> (AnyEstimator, f64) {
    let mut est = AnyEstimator::new(&EstimatorConfig::default()).expect("default is valid");
    let mut s2 = 0.0;
    'sweep: loop {
        let mut s1 = 0.0;
        while s1 <= 3.0 {
            est.step(&Obs::new(s1, s2).input());
            if est.rule_count() >= target {
                break 'sweep;
            }
            s1 += 0.04;
        }
        s2 += 0.15;
    }
    (est, s2)
}

fn firing(est: &AnyEstimator, s1: f64, s2: f64) -> usize {
    est.as_tsk().map_or(0, |t| {
        t.rules()
            .filter(|r| r.sigma1.membership(s1) > 0.0 && r.sigma2.membership(s2) > 0.0)
            .count()
    })
}

fn matched(c: &mut Criterion) {
    let mut g = c.benchmark_group("matched_step");

    let mut est = AnyEstimator::new(&EstimatorConfig::default()).expect("default is valid");
    let obs = Obs::new(0.05, 0.2);
    assert!(est.as_tsk().is_some_and(|t| t.is_matched(0.05, 0.2)));
    eprintln!("initial_25: {} firing rules", firing(&est, 0.05, 0.2));
    g.bench_function("initial_25", |b| {
        b.iter(|| est.step(black_box(&obs.input())))
    });

    let (mut est, s2_max) = grown(4000);
    let (q1, q2) = (1.5, 0.5 * s2_max);
    assert!(est.as_tsk().is_some_and(|t| t.is_matched(q1, q2)));
    eprintln!(
        "grown_4000: {} rules over sigma_2 in [0, {s2_max:.2}]; {} firing at ({q1}, {q2:.2})",
        est.rule_count(),
        firing(&est, q1, q2)
    );
    let obs = Obs::new(q1, q2);
    g.bench_function("grown_4000", |b| {
        b.iter(|| est.step(black_box(&obs.input())))
    });
    g.finish();
}

/// Times `est.step` on a sequence of `budget` distinct unmatched observations (each one
/// interpolates and appends a rule), then resets the estimator outside the timed region and
/// starts over; the base's vectors keep their capacity across resets, as in a long run.
fn time_interpolating_steps(est: &mut AnyEstimator, budget: usize, iters: u64) -> Duration {
    let obs: Vec<Obs> = (0..budget)
        .map(|n| Obs::new(50.0 + n as f64, 500.0 + 5.0 * n as f64))
        .collect();
    est.reset();
    let start_count = est.rule_count();
    let mut total = Duration::ZERO;
    let mut n = 0;
    for _ in 0..iters {
        if n == budget {
            est.reset();
            n = 0;
        }
        let input = obs[n].input();
        let t0 = Instant::now();
        black_box(est.step(black_box(&input)));
        total += t0.elapsed();
        n += 1;
    }
    assert_eq!(est.rule_count(), start_count + n, "every step added a rule");
    total
}

fn unmatched(c: &mut Criterion) {
    let mut g = c.benchmark_group("unmatched_step");

    // From 25 rules, 75 interpolations (a base of 25 to 100 rules), then reset.
    let mut small = AnyEstimator::new(&EstimatorConfig::default()).expect("default is valid");
    g.bench_function("initial_25", |b| {
        b.iter_custom(|iters| time_interpolating_steps(&mut small, 75, iters))
    });

    // From the grown 4000-rule base (as the initial base, room for 8192), 200 interpolations.
    let (big, _) = grown(4000);
    let rules: Vec<_> = big.as_tsk().expect("kfri").rules().collect();
    let roomy = EstimatorConfig {
        max_rules: 8192,
        ..EstimatorConfig::default()
    };
    let mut big = AnyEstimator::from_tsk(
        TskEstimator::from_rules(&roomy, rules.clone()).expect("valid base"),
    );
    g.bench_function("grown_4000", |b| {
        b.iter_custom(|iters| time_interpolating_steps(&mut big, 200, iters))
    });

    // The same 4000 rules in an estimator capped at 4000: the K-closest fallback.
    let capped = EstimatorConfig {
        max_rules: 4000,
        ..EstimatorConfig::default()
    };
    let mut full =
        AnyEstimator::from_tsk(TskEstimator::from_rules(&capped, rules).expect("valid base"));
    let far = Obs::new(50.0, 500.0); // outside every rule
    g.bench_function("full_fallback_4000", |b| {
        b.iter(|| full.step(black_box(&far.input())))
    });
    assert_eq!(full.rule_count(), 4000);
    g.finish();
}

fn run(c: &mut Criterion) {
    let fresh = AnyEstimator::new(&EstimatorConfig::default()).expect("default is valid");
    // A decaying, oscillating error trajectory: sigma_1 from 0.5 to ~0, sigma_2 from 1.5.
    let obs: Vec<Obs> = (0..40_000)
        .map(|n| {
            let t = n as f64 * DT;
            let decay = (-t / 3.0).exp();
            let s1 = 0.5 * decay + 0.01 * (1.0 + (3.0 * t).sin());
            let s2 = 1.5 * decay + 0.05 * (1.0 + (5.0 * t).cos());
            Obs::new(s1, s2)
        })
        .collect();
    c.bench_function("run/40000_steps", |b| {
        b.iter_batched(
            || fresh.clone(),
            |mut e| {
                let mut acc = Vec8::zeros();
                for o in &obs {
                    acc += e.step(black_box(&o.input()));
                }
                (e, acc)
            },
            BatchSize::SmallInput,
        )
    });
}

criterion_group!(benches, matched, unmatched, run);
criterion_main!(benches);
