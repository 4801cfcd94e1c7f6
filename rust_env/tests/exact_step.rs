//! The physics step's memoised disturbance (README, performance) returns the very bits of a
//! fresh evaluation (the multi-sine part comes from the step grid, `SineGrid`, tested against
//! the exact sines in tests/disturbance.rs).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uam_env::disturbance::{DisturbanceConfig, EvalCache, SineGrid};
use uam_env::Vec8;

fn bits(v: &Vec8) -> [u64; 8] {
    std::array::from_fn(|i| v[i].to_bits())
}

#[test]
fn memoised_disturbance_is_bit_identical_to_evaluating_again() {
    // Without the multi-sine family the memoised value is `eval`'s, bit for bit; with it, a
    // hit returns what a fresh cache computes for the same grid step.
    let mut no_sines = DisturbanceConfig::randomized();
    no_sines.multisine = None;
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for (seed, cfg) in (0..4).zip([no_sines, DisturbanceConfig::randomized()].iter().cycle()) {
        let d = cfg.sample(seed, 40.0);
        let mut cache = EvalCache::default();
        let dt = 1e-3;
        let mut grid = d.sine_grid(dt);
        let fresh = |s: f64, grid: &SineGrid| {
            if grid.is_empty() {
                d.eval(s)
            } else {
                d.eval_with_sines(s, grid, &mut EvalCache::default())
            }
        };
        for n in 0..2_000u64 {
            // The control update and the RK4 stage times of step n.
            let t = n as f64 * dt;
            for s in [t, t + 0.5 * dt, t + 0.5 * dt, t + dt] {
                assert_eq!(
                    bits(&d.eval_with_sines(s, &grid, &mut cache)),
                    bits(&fresh(s, &grid)),
                    "t = {s}"
                );
            }
            grid.advance();
        }
        // Times one ulp apart, and a signed zero, are distinct keys.
        for _ in 0..1_000 {
            let t: f64 = rng.gen_range(0.0..40.0);
            for s in [t, f64::from_bits(t.to_bits() + 1), t, 0.0, -0.0] {
                assert_eq!(
                    bits(&d.eval_with_sines(s, &grid, &mut cache)),
                    bits(&fresh(s, &grid)),
                    "t = {s}"
                );
            }
        }
    }
}
