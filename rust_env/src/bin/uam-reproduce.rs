//! Reproduces the paper's comparison (section IV): the paper scenario with the TSK estimator
//! with K-FRI and without, writing decimated traces and the §7 metrics. A command line over
//! [`uam_env::reproduce`], which does the work (and backs `uam-gym reproduce`).
//!
//! ```text
//! cargo run --release --bin uam-reproduce -- --out DIR [--duration 40] [--s-hold S]
//!     [--estimators kfri,tsk,none,oracle] [--post-ta hold|literal] [--scenario FILE.toml|json]
//! ```

use std::path::PathBuf;
use std::process::ExitCode;

use uam_env::reproduce::{self, Options};
use uam_env::Scenario;

const USAGE: &str = "usage: uam-reproduce --out DIR [--duration 40] [--s-hold S] \
                     [--post-ta hold|literal] [--estimators kfri,tsk,none,oracle] \
                     [--scenario FILE]";

struct Args {
    out: PathBuf,
    scenario: Option<PathBuf>,
    opts: Options,
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        out: PathBuf::from("out/reproduce"),
        scenario: None,
        opts: Options::default(),
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag} needs a value"));
        let num = |v: String| v.parse::<f64>().map_err(|e| format!("{flag} {v}: {e}"));
        match flag.as_str() {
            "--out" => args.out = PathBuf::from(value()?),
            "--duration" => args.opts.duration = Some(num(value()?)?),
            "--s-hold" => args.opts.s_hold = Some(num(value()?)?),
            "--post-ta" => {
                args.opts.post_ta =
                    Some(reproduce::parse_post_ta(&value()?).map_err(|e| e.to_string())?)
            }
            "--estimators" => {
                args.opts.estimators = value()?
                    .split(',')
                    .map(reproduce::parse_estimator)
                    .collect::<Result<_, _>>()
                    .map_err(|e| e.to_string())?
            }
            "--scenario" => args.scenario = Some(PathBuf::from(value()?)),
            "-h" | "--help" => return Err(USAGE.into()),
            other => return Err(format!("unknown argument {other}")),
        }
    }
    Ok(args)
}

fn run() -> Result<(), String> {
    let args = parse_args()?;
    let base = match &args.scenario {
        None => Scenario::paper(),
        Some(p) => reproduce::load_scenario_file(p).map_err(|e| e.to_string())?,
    };
    let rep = reproduce::run(base, &args.opts).map_err(|e| e.to_string())?;
    reproduce::write_outputs(&args.out, &rep).map_err(|e| e.to_string())?;
    for line in rep.report_lines() {
        println!("{line}");
    }
    println!("wrote {}", args.out.join("summary.json").display());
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
