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
            parsed.map_err(|e| e.to_string())?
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
            Ok((kind, csv, metrics))
        })
        .collect::<Result<_, _>>()?;
    let mut summary = serde_json::Map::new();
    for (kind, csv, metrics) in results {
        let name = kind_name(kind);
        let path = args.out.join(format!("{name}.csv"));
        std::fs::write(&path, csv).map_err(|e| format!("{}: {e}", path.display()))?;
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
