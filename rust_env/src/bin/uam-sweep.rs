//! Sweeps the settings the paper leaves open (`s_hold`, `mu_max`, the joints' `Gamma`) on
//! the paper scenario, for every estimator, and prints one markdown row per run.
//!
//! ```text
//! cargo run --release --bin uam-sweep -- [--s-hold 0.01,0.1,0.5,1,2] [--mu-max 0.5]
//!     [--gamma-joints 0.04:0.002,470:470] [--estimators kfri,tsk,none,oracle]
//!     [--post-ta hold|literal] [--duration 40] [--csv FILE]
//! ```

use std::process::ExitCode;

use rayon::prelude::*;
use uam_env::controller::PostTa;
use uam_env::reproduce;
use uam_env::{EstimatorKind, Overrides, Scenario, Sim, STATE_NAMES};

struct Point {
    s_hold: f64,
    mu_max: f64,
    gamma_q: [f64; 2],
    kind: EstimatorKind,
}

fn list(v: &str) -> Result<Vec<f64>, String> {
    v.split(',')
        .map(|x| x.parse::<f64>().map_err(|e| format!("{x}: {e}")))
        .collect()
}

fn run() -> Result<(), String> {
    let mut s_hold = vec![0.01, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0];
    let mut mu_max = vec![0.5];
    let mut gamma_q = vec![[0.04, 0.002]];
    let mut kinds = vec![
        EstimatorKind::Kfri,
        EstimatorKind::Tsk,
        EstimatorKind::None,
        EstimatorKind::Oracle,
    ];
    let mut post_ta = PostTa::Hold;
    let mut duration = 40.0;
    let mut csv: Option<String> = None;
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let v = it.next().ok_or(format!("{flag} needs a value"))?;
        match flag.as_str() {
            "--s-hold" => s_hold = list(&v)?,
            "--mu-max" => mu_max = list(&v)?,
            "--gamma-joints" => {
                gamma_q = v
                    .split(',')
                    .map(|p| {
                        let ab = list(&p.replace(':', ","))?;
                        match ab[..] {
                            [a, b] => Ok([a, b]),
                            _ => Err(format!("--gamma-joints {p}: want G7:G8")),
                        }
                    })
                    .collect::<Result<_, String>>()?
            }
            "--estimators" => {
                kinds = v
                    .split(',')
                    .map(reproduce::parse_estimator)
                    .collect::<Result<_, _>>()
                    .map_err(|e| e.to_string())?
            }
            "--post-ta" => post_ta = reproduce::parse_post_ta(&v).map_err(|e| e.to_string())?,
            "--duration" => duration = v.parse().map_err(|e| format!("{v}: {e}"))?,
            "--csv" => csv = Some(v),
            other => return Err(format!("unknown argument {other}")),
        }
    }
    let mut points = Vec::new();
    for &s in &s_hold {
        for &m in &mu_max {
            for &g in &gamma_q {
                for &kind in &kinds {
                    points.push(Point {
                        s_hold: s,
                        mu_max: m,
                        gamma_q: g,
                        kind,
                    });
                }
            }
        }
    }
    let rows: Vec<Result<(String, String), String>> = points
        .par_iter()
        .map(|p| {
            let mut sc = Scenario::paper().with_estimator(p.kind);
            sc.sim.duration = duration;
            sc.controller.post_ta = post_ta;
            sc.controller.s_hold = p.s_hold;
            sc.estimator.mu_max = p.mu_max;
            sc.estimator.gamma[6] = p.gamma_q[0];
            sc.estimator.gamma[7] = p.gamma_q[1];
            let mut sim = Sim::new(&sc).map_err(|e| e.to_string())?;
            let m = sim
                .run(&Overrides::nominal(&sc.controller), |_| {})
                .map_err(|e| e.to_string())?;
            let ss = |k: &str| m.steady_state_rmse[k];
            let peak_tau = ["x", "y", "z"]
                .iter()
                .map(|k| m.effort_peak[*k])
                .fold(0.0, f64::max);
            let end = match m.terminated {
                None => format!("{:.1}", m.t_end),
                Some(t) => format!("{:.2} ({})", m.t_end, t.as_str()),
            };
            let md = format!(
                "| {} | {} | {}:{} | {} | {} | {:.3} | {:.3} | {:.3} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.2} | {:.1} | {} |",
                p.s_hold,
                p.mu_max,
                p.gamma_q[0],
                p.gamma_q[1],
                p.kind.as_str(),
                end,
                ss("x"),
                ss("y"),
                ss("z"),
                ss("phi"),
                ss("theta"),
                ss("psi"),
                ss("q1"),
                ss("q2"),
                m.estimation_rmse["x"],
                peak_tau,
                m.rules_added
            );
            let mut c = format!(
                "{},{},{},{},{},{},{}",
                p.s_hold,
                p.mu_max,
                p.gamma_q[0],
                p.gamma_q[1],
                p.kind.as_str(),
                m.t_end,
                m.terminated.map(|t| t.as_str()).unwrap_or("")
            );
            for k in STATE_NAMES {
                c.push_str(&format!(",{}", m.steady_state_rmse[k]));
            }
            for k in STATE_NAMES {
                c.push_str(&format!(",{}", m.estimation_rmse[k]));
            }
            c.push_str(&format!(",{peak_tau},{}", m.rules_added));
            Ok((md, c))
        })
        .collect();
    println!(
        "| s_hold | mu_max | Gamma_q | estimator | t_end s | x cm | y cm | z cm | phi | theta | psi | q1 | q2 | est. RMSE x N | peak tau_xyz N | rules added |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut csv_text = String::from("s_hold,mu_max,gamma7,gamma8,estimator,t_end,terminated");
    for k in STATE_NAMES {
        csv_text.push_str(&format!(",ss_rmse_{k}"));
    }
    for k in STATE_NAMES {
        csv_text.push_str(&format!(",est_rmse_{k}"));
    }
    csv_text.push_str(",peak_tau_xyz,rules_added\n");
    for r in rows {
        let (md, c) = r?;
        println!("{md}");
        csv_text.push_str(&c);
        csv_text.push('\n');
    }
    if let Some(path) = csv {
        std::fs::write(&path, csv_text).map_err(|e| format!("{path}: {e}"))?;
    }
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("uam-sweep: {e}");
            ExitCode::FAILURE
        }
    }
}
