//! The physics step's memoised disturbance (README, performance) returns the very bits of a
//! fresh evaluation.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uam_env::disturbance::{DisturbanceConfig, EvalCache};
use uam_env::Vec8;

fn bits(v: &Vec8) -> [u64; 8] {
    std::array::from_fn(|i| v[i].to_bits())
}

#[test]
fn memoised_disturbance_is_bit_identical_to_evaluating_again() {
    let cfg = DisturbanceConfig::randomized();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for seed in 0..4 {
        let d = cfg.sample(seed, 40.0);
        let mut cache = EvalCache::default();
        let dt = 1e-3;
        for n in 0..2_000u64 {
            // The RK4 stage times of step n, then the control update of step n + 1.
            let t = n as f64 * dt;
            for s in [t, t + 0.5 * dt, t + 0.5 * dt, t + dt, (n + 1) as f64 * dt] {
                assert_eq!(
                    bits(&d.eval_cached(s, &mut cache)),
                    bits(&d.eval(s)),
                    "t = {s}"
                );
            }
        }
        // Times one ulp apart, and a signed zero, are distinct keys.
        for _ in 0..1_000 {
            let t: f64 = rng.gen_range(0.0..40.0);
            for s in [t, f64::from_bits(t.to_bits() + 1), t, 0.0, -0.0] {
                assert_eq!(
                    bits(&d.eval_cached(s, &mut cache)),
                    bits(&d.eval(s)),
                    "t = {s}"
                );
            }
        }
    }
}
