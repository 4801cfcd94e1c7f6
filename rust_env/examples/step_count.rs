//! The criterion `step` benches' workload (benches/sim.rs) as a plain binary, for instruction
//! counts: warm 5000 steps with seed 7, then `n` physics steps inside `measured`; the suite's
//! `realistic` (and `realistic_ideal`: the same with the ideal actuation and no latency) as
//! the `suite_step` benches: warm 100 steps, then `n` (at most 50 before the run is lost).
//!
//! `CARGO_PROFILE_RELEASE_DEBUG=true cargo build --release --example step_count &&
//!  valgrind --tool=callgrind --collect-atstart=no --toggle-collect='*measured*'
//!  target/release/examples/step_count [paper|paper_tsk|randomized|hexarotor|realistic|
//!  realistic_ideal] [n]`

use uam_env::actuation::ActuationConfig;
use uam_env::{EstimatorKind, Overrides, Scenario, Sim};

#[inline(never)]
fn measured(sim: &mut Sim, n: u64, ov: &Overrides) -> u64 {
    sim.step(std::hint::black_box(n), ov)
        .expect("valid overrides")
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map(String::as_str);
    let sc = match name {
        Some("randomized") => Scenario::randomized(),
        Some("realistic") => Scenario::preset("realistic").expect("a preset"),
        Some("realistic_ideal") => {
            let mut sc = Scenario::preset("realistic").expect("a preset");
            sc.actuation.model = uam_env::actuation::ActuationModel::Ideal;
            sc.sensing.latency_s = 0.0;
            sc
        }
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
    let warm = if name.is_some_and(|n| n.starts_with("realistic")) {
        100
    } else {
        5_000
    };
    sim.step(warm, &ov).expect("valid overrides");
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
