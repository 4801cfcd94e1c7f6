//! The cost of an episode start (`Sim::reset`: disturbance draw with the band noise's FFT,
//! mismatch, sensor noise, a fresh rule base) as a plain binary, for instruction counts and a
//! rough wall time: 200 resets of one simulation of a preset (default `realistic`).
//!
//! `cargo build --release --example reset_count &&
//!  valgrind --tool=callgrind --collect-atstart=no --toggle-collect='*measured*'
//!  target/release/examples/reset_count [PRESET]`

use uam_env::{Scenario, Sim};

#[inline(never)]
fn measured(sim: &mut Sim, n: u64) {
    for seed in 0..n {
        sim.reset(std::hint::black_box(seed));
    }
}

fn main() {
    let name = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "realistic".into());
    let sc = Scenario::preset(&name).expect("a preset name");
    let mut sim = Sim::with_seed(&sc, 7).expect("valid scenario");
    let n = 200;
    let t0 = std::time::Instant::now();
    measured(&mut sim, n);
    let us = t0.elapsed().as_secs_f64() * 1e6 / n as f64;
    println!("{name}: {us:.1} us per reset ({n} resets)");
}
