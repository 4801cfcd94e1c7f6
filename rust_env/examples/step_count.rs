//! The criterion `step` benches' workload (benches/sim.rs) as a plain binary, for instruction
//! counts: warm 5000 steps with seed 7, then `n` physics steps inside `measured`.
//!
//! `CARGO_PROFILE_RELEASE_DEBUG=true cargo build --release --example step_count &&
//!  valgrind --tool=callgrind --collect-atstart=no --toggle-collect='*measured*'
//!  target/release/examples/step_count [paper|paper_tsk|randomized|hexarotor] [n]`

use uam_env::actuation::ActuationConfig;
use uam_env::{EstimatorKind, Overrides, Scenario, Sim};

#[inline(never)]
fn measured(sim: &mut Sim, n: u64, ov: &Overrides) -> u64 {
    sim.step(std::hint::black_box(n), ov)
        .expect("valid overrides")
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let sc = match args.get(1).map(String::as_str) {
        Some("randomized") => Scenario::randomized(),
        Some("paper_tsk") => Scenario::paper().with_estimator(EstimatorKind::Tsk),
        Some("hexarotor") => {
            let mut sc = Scenario::paper().started_on_reference();
            sc.actuation = ActuationConfig {
                motor_time_constant_s: 0.0,
                servo_time_constant_s: 0.0,
                ..ActuationConfig::hexarotor()
            };
            sc
        }
        _ => Scenario::paper(),
    };
    let n: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1000);
    let ov = Overrides::nominal(&sc.controller);
    let mut sim = Sim::with_seed(&sc, 7).expect("valid scenario");
    sim.step(5_000, &ov).expect("valid overrides");
    let t0 = std::time::Instant::now();
    let taken = measured(&mut sim, n, &ov);
    let dt = t0.elapsed().as_secs_f64();
    println!(
        "{taken} steps, {:.3} us/step, t = {}, state x = {:e}",
        dt * 1e6 / taken as f64,
        sim.t(),
        sim.state().xi[0]
    );
}
