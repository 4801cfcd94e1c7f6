//! One 40-s run, nothing written: the workload for instruction counts.
//!
//! `cargo build --release --example paper_run && valgrind --tool=callgrind
//!  target/release/examples/paper_run [kfri|tsk|none|oracle] [paper|randomized]`

use uam_env::{EstimatorKind, Overrides, Scenario, Sim};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let kind = match args.get(1).map(String::as_str) {
        Some("tsk") => EstimatorKind::Tsk,
        Some("none") => EstimatorKind::None,
        Some("oracle") => EstimatorKind::Oracle,
        _ => EstimatorKind::Kfri,
    };
    let sc = match args.get(2).map(String::as_str) {
        Some("randomized") => Scenario::randomized(),
        _ => Scenario::paper(),
    }
    .with_estimator(kind);
    let mut sim = Sim::new(&sc).expect("valid scenario");
    let t0 = std::time::Instant::now();
    let m = sim
        .run(&Overrides::nominal(&sc.controller), |_| {})
        .expect("valid overrides");
    println!(
        "{kind:?}: {} steps in {:.1} ms, terminated {:?}",
        sim.steps_taken(),
        t0.elapsed().as_secs_f64() * 1e3,
        m.terminated
    );
}
