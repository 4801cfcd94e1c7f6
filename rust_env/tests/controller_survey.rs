//! The survey behind docs/model.md §5's table of the new laws (ignored: about a minute):
//! every hardware level x law x estimator x seeds 0..8, 40-s episodes, printing survival,
//! the end time and the position RMSE over `[t_a, T]`.
//!
//! `cargo test --release --test controller_survey -- --ignored --nocapture`
//! (`UAM_SURVEY_LAWS=pd,geometric,mpc`, `UAM_SURVEY_LEVELS=...`,
//! `UAM_SURVEY_ESTIMATORS=...`, `UAM_SURVEY_SEEDS=8` narrow it).

use rayon::prelude::*;
use uam_env::controller::Law;
use uam_env::{EstimatorKind, Overrides, Scenario, Sim};

fn list(var: &str, default: &str) -> Vec<String> {
    std::env::var(var)
        .unwrap_or_else(|_| default.into())
        .split(',')
        .map(str::to_string)
        .collect()
}

#[test]
#[ignore]
fn survey_laws_on_the_hardware_levels() {
    let laws = list("UAM_SURVEY_LAWS", "pd,geometric");
    let levels = list("UAM_SURVEY_LEVELS", "actuated,realistic,underactuated,hard");
    let ests = list("UAM_SURVEY_ESTIMATORS", "none,oracle,kfri");
    let n_seeds: u64 = list("UAM_SURVEY_SEEDS", "8")[0]
        .parse()
        .expect("a seed count");
    for level in &levels {
        for law in &laws {
            for est in &ests {
                let mut sc = Scenario::preset(level).expect("a preset");
                sc.controller.law = Law::ALL
                    .into_iter()
                    .find(|l| l.as_str() == law)
                    .expect("a law");
                sc.estimator.kind = EstimatorKind::ALL
                    .into_iter()
                    .find(|k| k.as_str() == est)
                    .expect("an estimator");
                let rows: Vec<_> = (0..n_seeds)
                    .into_par_iter()
                    .map(|seed| {
                        let mut sim = Sim::with_seed(&sc, seed).unwrap();
                        let m = sim
                            .run(&Overrides::nominal(&sc.controller), |_| {})
                            .unwrap();
                        let pos = ["x", "y", "z"]
                            .iter()
                            .map(|k| m.steady_state_rmse[*k].powi(2))
                            .sum::<f64>()
                            .sqrt();
                        (
                            seed,
                            m.terminated,
                            m.t_end,
                            pos,
                            m.actuator_saturation_fraction,
                            sim.mpc_stats(),
                        )
                    })
                    .collect();
                let alive = rows.iter().filter(|r| r.1.is_none()).count();
                println!("{level} {law} {est}: {alive}/{n_seeds} fly 40 s");
                for (seed, term, t_end, pos, sat, mpc) in rows {
                    // The MPC's solves and fallbacks (docs/model.md §5.2).
                    let solves = mpc.map_or(String::new(), |st| {
                        format!(", {} solves, {} fallbacks", st.solves, st.fallbacks)
                    });
                    println!(
                        "  seed {seed}: {} t_end {t_end:.2} s, position RMSE {pos:.2} cm, saturated {:.3}{solves}",
                        term.map_or("alive", |t| t.as_str()),
                        sat.unwrap_or(0.0)
                    );
                }
            }
        }
    }
}
