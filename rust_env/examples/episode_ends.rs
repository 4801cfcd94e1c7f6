//! How episodes end, for checking the termination rules and for bit-identity checks.
//!
//! - `episode_ends ends [n_seeds]`: on every rotor level of the suite, the paper's law with
//!   the level's estimator and zero action (nominal overrides), seeds `0..n_seeds` (30): the
//!   count of each termination reason, and the largest `|tau|` and tilt any control update
//!   recorded.
//! - `episode_ends dump [n_seeds]`: on the ideal presets (`paper`, `randomized`) x every
//!   estimator x seeds `0..n_seeds` (20): the metrics (`{:?}`, which prints every `f64`
//!   round-trip exactly) and a hash of the bits of every control record's state, `tau` and
//!   `d_hat`; diff two outputs to see whether a change moved a single bit.
//!
//! - `episode_ends tilt [n_seeds]`: the largest tilt of body z from the vertical on the ideal
//!   presets before an episode ends (what a tilt bound must stay above to change nothing).
//!
//! `cargo run --release --example episode_ends -- ends`

use std::collections::BTreeMap;

use uam_env::estimator::EstimatorKind;
use uam_env::types::Vec8;
use uam_env::{Overrides, Scenario, Sim};

/// FNV-1a over the bits of a vector.
fn fold(h: &mut u64, v: &Vec8) {
    for x in v.iter() {
        *h = (*h ^ x.to_bits()).wrapping_mul(0x100_0000_01b3);
    }
}

fn ends(n_seeds: u64) {
    for name in ["actuated", "realistic", "underactuated", "hard"] {
        let sc = Scenario::preset(name).expect("a preset");
        let ov = Overrides::nominal(&sc.controller);
        let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
        let (mut tau_max, mut tilt_max) = (0.0f64, 0.0f64);
        for seed in 0..n_seeds {
            let mut sim = Sim::with_seed(&sc, seed).expect("valid preset");
            let m = sim
                .run(&ov, |r| {
                    tau_max = tau_max.max(r.tau.amax()).max(r.tau_applied.amax());
                    let (ph, th) = (r.state.xi[3], r.state.xi[4]);
                    tilt_max = tilt_max.max((ph.cos() * th.cos()).clamp(-1.0, 1.0).acos());
                })
                .expect("valid overrides");
            let why = m.terminated.map_or("truncated", |t| t.as_str());
            *counts.entry(why).or_default() += 1;
        }
        println!("{name}: {counts:?}, max |tau| recorded {tau_max:e}, max tilt recorded {tilt_max:.3} rad");
    }
}

fn dump(n_seeds: u64) {
    for name in ["paper", "randomized"] {
        for kind in EstimatorKind::ALL {
            let sc = Scenario::preset(name)
                .expect("a preset")
                .with_estimator(kind);
            let ov = Overrides::nominal(&sc.controller);
            for seed in 0..n_seeds {
                let mut sim = Sim::with_seed(&sc, seed).expect("valid preset");
                let mut h = 0xcbf2_9ce4_8422_2325u64;
                let m = sim
                    .run(&ov, |r| {
                        fold(&mut h, &r.state.xi);
                        fold(&mut h, &r.state.xi_dot);
                        fold(&mut h, &r.tau);
                        fold(&mut h, &r.d_hat);
                    })
                    .expect("valid overrides");
                println!("{name} {} {seed} {h:016x} {m:?}", kind.as_str());
            }
        }
    }
}

/// The largest tilt of body z from the vertical over every physics step that did not end
/// the episode, on the ideal presets x estimators x seeds.
fn tilt(n_seeds: u64) {
    for name in ["paper", "randomized"] {
        for kind in EstimatorKind::ALL {
            let sc = Scenario::preset(name)
                .expect("a preset")
                .with_estimator(kind);
            let ov = Overrides::nominal(&sc.controller);
            let (mut worst, mut ended) = (0.0f64, BTreeMap::<&str, usize>::new());
            for seed in 0..n_seeds {
                let mut sim = Sim::with_seed(&sc, seed).expect("valid preset");
                while sim.step(1, &ov).expect("valid overrides") == 1 && !sim.done() {
                    let (ph, th) = (sim.state().xi[3], sim.state().xi[4]);
                    worst = worst.max((ph.cos() * th.cos()).clamp(-1.0, 1.0).acos());
                }
                let why = sim.terminated().map_or("truncated", |t| t.as_str());
                *ended.entry(why).or_default() += 1;
            }
            println!(
                "{name} {}: max tilt {worst:.4} rad, {ended:?}",
                kind.as_str()
            );
        }
    }
}

/// Per episode of a rotor level: when `|tau|` first exceeded 1e3 and 1e9, with the tilt
/// and pitch then, and how the episode ended.
fn growth(name: &str, n_seeds: u64) {
    let sc = Scenario::preset(name).expect("a preset");
    let ov = Overrides::nominal(&sc.controller);
    for seed in 0..n_seeds {
        let mut sim = Sim::with_seed(&sc, seed).expect("valid preset");
        let mut first: [Option<(f64, f64, f64)>; 2] = [None, None];
        let mut peak = 0.0f64;
        let m = sim
            .run(&ov, |r| {
                let a = r.tau.amax();
                peak = peak.max(a);
                let (ph, th) = (r.state.xi[3], r.state.xi[4]);
                for (k, lim) in [1e3, 1e9].iter().enumerate() {
                    if first[k].is_none() && a > *lim {
                        first[k] = Some((r.t, uam_env::scenario::tilt(ph, th), th));
                    }
                }
            })
            .expect("valid overrides");
        println!(
            "{name} {seed}: end {:.3} {:?}, peak {peak:.3e}, >1e3 {:?}, >1e9 {:?}",
            m.t_end, m.terminated, first[0], first[1]
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n = |default: u64| args.get(2).and_then(|s| s.parse().ok()).unwrap_or(default);
    match args.get(1).map(String::as_str) {
        Some("dump") => dump(n(20)),
        Some("tilt") => tilt(n(20)),
        Some(level @ ("actuated" | "realistic" | "underactuated" | "hard")) => growth(level, n(30)),
        _ => ends(n(30)),
    }
}
