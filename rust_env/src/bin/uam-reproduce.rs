//! Reproduces the paper's comparison (section IV): the paper scenario with the TSK estimator
//! with K-FRI and without, writing decimated traces and the §7 metrics.
//!
//! ```text
//! cargo run --release --bin uam-reproduce -- --out DIR [--duration 40] [--s-hold S]
//!     [--estimators kfri,tsk,none,oracle] [--post-ta hold|literal] [--scenario FILE.toml|json]
//! ```

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use rayon::prelude::*;
use uam_env::controller::PostTa;
use uam_env::sim::ControlRecord;
use uam_env::{EstimatorKind, Overrides, Scenario, Sim};

/// Keep one CSV row every this many control updates (10 ms at the default 1 ms).
const DECIMATE: usize = 10;

/// The paper's Table I (steady-state RMSE, STD): proposed (K-FRI), then reference (TSK).
/// cm for x, y, z; rad otherwise.
const PAPER_TABLE_I: [(&str, [f64; 4]); 8] = [
    ("x", [5.14, 6.98, 5.53, 7.01]),
    ("y", [5.99, 7.12, 6.40, 7.13]),
    ("z", [3.81, 5.54, 3.97, 5.68]),
    ("phi", [0.0493, 0.0782, 0.1155, 0.1324]),
    ("theta", [0.0491, 0.0651, 0.0858, 0.0930]),
    ("psi", [0.0282, 0.0287, 0.0595, 0.0624]),
    ("q1", [0.1049, 0.1628, 0.1858, 0.1870]),
    ("q2", [0.0332, 0.0357, 0.0426, 0.0409]),
];

/// Ours beside the paper's Table I, when both K-FRI and TSK ran.
fn table_i(results: &[(EstimatorKind, uam_env::metrics::Metrics)]) -> Option<String> {
    let get = |k| results.iter().find(|r| r.0 == k).map(|r| &r.1);
    let (kfri, tsk) = (get(EstimatorKind::Kfri)?, get(EstimatorKind::Tsk)?);
    let fmt = |v: f64| {
        if v.is_finite() {
            format!("{v:.4}")
        } else {
            "–".into()
        }
    };
    let mut t = String::from(
        "| state | K-FRI RMSE (ours) | K-FRI RMSE (paper) | TSK RMSE (ours) | TSK RMSE (paper) \
         | K-FRI STD (ours) | K-FRI STD (paper) | TSK STD (ours) | TSK STD (paper) | lower RMSE (ours) |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for (name, p) in PAPER_TABLE_I {
        let (kr, tr) = (kfri.steady_state_rmse[name], tsk.steady_state_rmse[name]);
        let better = match (kr.is_finite(), tr.is_finite()) {
            (true, true) if kr < tr => format!("K-FRI by {:.0} %", 100.0 * (tr - kr) / tr),
            (true, true) => format!("TSK by {:.0} %", 100.0 * (kr - tr) / kr),
            (true, false) => "K-FRI (TSK terminated)".into(),
            (false, true) => "TSK (K-FRI terminated)".into(),
            _ => "–".into(),
        };
        let _ = writeln!(
            t,
            "| {name}{} | {} | {} | {} | {} | {} | {} | {} | {} | {better} |",
            if ["x", "y", "z"].contains(&name) {
                " (cm)"
            } else {
                " (rad)"
            },
            fmt(kr),
            p[0],
            fmt(tr),
            p[2],
            fmt(kfri.steady_state_std[name]),
            p[1],
            fmt(tsk.steady_state_std[name]),
            p[3],
        );
    }
    let _ = writeln!(
        t,
        "\nRules added by K-FRI: {} (paper: 1056). Terminated: K-FRI {:?}, TSK {:?}.",
        kfri.rules_added, kfri.terminated, tsk.terminated
    );
    Some(t)
}

struct Args {
    out: PathBuf,
    duration: Option<f64>,
    s_hold: Option<f64>,
    post_ta: Option<PostTa>,
    estimators: Vec<EstimatorKind>,
    scenario: Option<PathBuf>,
}

fn parse_kind(s: &str) -> Result<EstimatorKind, String> {
    match s {
        "kfri" => Ok(EstimatorKind::Kfri),
        "tsk" => Ok(EstimatorKind::Tsk),
        "none" => Ok(EstimatorKind::None),
        "oracle" => Ok(EstimatorKind::Oracle),
        _ => Err(format!(
            "unknown estimator {s:?}: allowed kfri, tsk, none, oracle"
        )),
    }
}

fn kind_name(k: EstimatorKind) -> &'static str {
    match k {
        EstimatorKind::Kfri => "kfri",
        EstimatorKind::Tsk => "tsk",
        EstimatorKind::None => "none",
        EstimatorKind::Oracle => "oracle",
    }
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        out: PathBuf::from("out/reproduce"),
        duration: None,
        s_hold: None,
        post_ta: None,
        estimators: vec![EstimatorKind::Kfri, EstimatorKind::Tsk],
        scenario: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag} needs a value"));
        let num = |v: String| v.parse::<f64>().map_err(|e| format!("{flag} {v}: {e}"));
        match flag.as_str() {
            "--out" => args.out = PathBuf::from(value()?),
            "--duration" => args.duration = Some(num(value()?)?),
            "--s-hold" => args.s_hold = Some(num(value()?)?),
            "--post-ta" => {
                args.post_ta = Some(match value()?.as_str() {
                    "hold" => PostTa::Hold,
                    "literal" => PostTa::Literal,
                    v => return Err(format!("--post-ta {v}: allowed hold, literal")),
                })
            }
            "--estimators" => {
                args.estimators = value()?
                    .split(',')
                    .map(parse_kind)
                    .collect::<Result<_, _>>()?
            }
            "--scenario" => args.scenario = Some(PathBuf::from(value()?)),
            "-h" | "--help" => {
                return Err(
                    "usage: uam-reproduce --out DIR [--duration 40] [--s-hold S] \
                     [--post-ta hold|literal] [--estimators kfri,tsk,none,oracle] \
                     [--scenario FILE]"
                        .into(),
                )
            }
            other => return Err(format!("unknown argument {other}")),
        }
    }
    Ok(args)
}

fn load_scenario(args: &Args) -> Result<Scenario, String> {
    let mut sc = match &args.scenario {
        None => Scenario::paper(),
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
            let parsed = if p.extension().is_some_and(|e| e == "json") {
                Scenario::from_json_str(&text)
            } else {
                Scenario::from_toml_str(&text)
            };
            parsed.map_err(|e| e.to_string())?.into_inner()
        }
    };
    if let Some(d) = args.duration {
        sc.sim.duration = d;
    }
    if let Some(s) = args.s_hold {
        sc.controller.s_hold = s;
    }
    if let Some(m) = args.post_ta {
        sc.controller.post_ta = m;
    }
    sc.validate().map_err(|e| e.to_string())?;
    Ok(sc)
}

fn csv_header() -> String {
    let mut h = String::from("t");
    for group in ["xi", "xi_d", "d", "d_hat", "tau"] {
        for n in uam_env::STATE_NAMES {
            let _ = write!(h, ",{group}_{n}");
        }
    }
    h.push_str(",rules\n");
    h
}

fn csv_row(out: &mut String, r: &ControlRecord) {
    let _ = write!(out, "{}", r.t);
    for v in [&r.state.xi, &r.reference.xi, &r.d, &r.d_hat, &r.tau] {
        for x in v.iter() {
            let _ = write!(out, ",{x:.9e}");
        }
    }
    let _ = writeln!(out, ",{}", r.rule_count);
}

fn run() -> Result<(), String> {
    let args = parse_args()?;
    let base = load_scenario(&args)?;
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let results: Vec<_> = args
        .estimators
        .par_iter()
        .map(|&kind| -> Result<_, String> {
            let sc = base.clone().with_estimator(kind);
            let mut sim = Sim::new(&sc).map_err(|e| e.to_string())?;
            let mut csv = csv_header();
            let mut k = 0usize;
            let metrics = sim
                .run(&Overrides::nominal(&sc.controller), |r| {
                    if k.is_multiple_of(DECIMATE) {
                        csv_row(&mut csv, r);
                    }
                    k += 1;
                })
                .map_err(|e| e.to_string())?;
            let rules = sim.estimator().rule_base_json();
            Ok((kind, csv, metrics, rules))
        })
        .collect::<Result<_, _>>()?;
    let metrics_only: Vec<_> = results.iter().map(|(k, _, m, _)| (*k, m.clone())).collect();
    if let Some(t) = table_i(&metrics_only) {
        let path = args.out.join("table_i.md");
        std::fs::write(&path, t).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    let mut summary = serde_json::Map::new();
    for (kind, csv, metrics, rules) in results {
        let name = kind_name(kind);
        let path = args.out.join(format!("{name}.csv"));
        std::fs::write(&path, csv).map_err(|e| format!("{}: {e}", path.display()))?;
        if !rules.is_null() {
            // The final rule base, for inspection (antecedents and consequents).
            let path = args.out.join(format!("{name}_rules.json"));
            let text = serde_json::to_string(&rules).map_err(|e| e.to_string())?;
            std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))?;
        }
        let v = serde_json::to_value(&metrics).map_err(|e| e.to_string())?;
        println!(
            "{name:>6}: t_end {:.3} s, terminated {:?}, rules added {}, ss RMSE x {:.4} cm, q1 {:.4} rad",
            metrics.t_end,
            metrics.terminated,
            metrics.rules_added,
            metrics.steady_state_rmse["x"],
            metrics.steady_state_rmse["q1"],
        );
        summary.insert(name.to_string(), v);
    }
    summary.insert(
        "meta".into(),
        serde_json::json!({
            "scenario": base,
            "units": "steady_state_* in cm for x, y, z and rad otherwise; SI elsewhere",
            "disturbance_completion": "d_ext = [s, s, s, 0.2 s, 0.2 s, 0.2 s, 0.2 s, 0.2 s], s = sin(pi t / 8) (MODEL.md §4)",
        }),
    );
    let path = args.out.join("summary.json");
    let text = serde_json::to_string_pretty(&serde_json::Value::Object(summary))
        .map_err(|e| e.to_string())?;
    std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))?;
    println!("wrote {}", path.display());
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("uam-reproduce: {e}");
            ExitCode::FAILURE
        }
    }
}
