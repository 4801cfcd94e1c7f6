//! Survival map of the paper's controller across actuation, adaptation and sensing: every
//! cell of actuation × motor tau × servo tau × latency × `s_hold` × Gamma scale × estimator
//! is one 40-s run (or one run per seed), and the map says whether it lasted, when and why
//! it ended, its steady-state RMSE and how often the actuators saturated.
//!
//! ```text
//! cargo run --release --bin uam-survival -- [--actuation ideal,hexarotor]
//!     [--motor-tau 0,0.005,0.01,0.02,0.03,0.05] [--servo-tau 0.02]
//!     [--gamma-scale 1,0.3,0.1,0.03,0.01] [--s-hold 0.05,0.2,0.5] [--latency 0,0.005]
//!     [--estimators kfri,tsk,oracle] [--start paper|reference] [--seeds 0-7]
//!     [--duration 40] [--csv FILE] [--level actuated|realistic|underactuated|hard]
//!     [--rho-scale 1,0.5]
//! ```
//!
//! `--level NAME` runs a preset of the suite (seeded, `--seeds 0-7` unless given) with its
//! own actuation, lags and latency; `--actuation`, `--motor-tau`, `--servo-tau` and
//! `--latency` then override the level's value only when given. `--rho-scale` multiplies
//! both `rho_1` and `rho_2` (the first two actions of `UAMGains-v0`).
//!
//! The Gamma scale is [`Overrides::gamma_scale`], the third action component of
//! `UAMGains-v0`: it multiplies every adaptive gain `Gamma_i` at every update. Motor and servo
//! time constants only exist with the hexarotor; for `ideal` those axes collapse to one row.
//! Without `--seeds` every cell is the paper scenario; with `--seeds A-B` (or a list) it is
//! the randomized scenario at each seed, and the cell reports how many of them lasted.
//! `--start reference` starts the vehicle on the reference (`xi(0) = xi_d(0)`,
//! `xi_dot(0) = xi_d_dot(0)`) instead of the paper's `q = 0` against `q_d(0) = [1, -0.5]`.
//!
//! Markdown: one table per actuation × estimator × latency × servo tau, rows motor tau ×
//! `s_hold`, columns Gamma scale. A cell is `40 / x` (lasted, steady-state RMSE of x in cm)
//! or `t_end reason` (`nf` non-finite, `att` |theta| > 1.4, `err` error bound), with the
//! saturation fraction appended for the hexarotor; with seeds, `k/N` (and the median x RMSE
//! of the survivors). `--csv` writes one row per run with every figure at full precision.

use std::fmt::Write as _;
use std::process::ExitCode;
use std::time::Instant;

use rayon::prelude::*;
use uam_env::actuation::{ActuationConfig, ActuationModel};
use uam_env::metrics::Metrics;
use uam_env::reproduce;
use uam_env::{EstimatorKind, Overrides, Scenario, Sim, Termination, STATE_NAMES};

/// Which initial state a run starts from.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Start {
    /// The scenario's (the paper's: at rest at the origin, `q = 0`).
    Paper,
    /// On the reference at `t = 0`.
    Reference,
}

/// One cell of the grid (the seeds of a cell are its runs).
#[derive(Debug, Clone, Copy)]
struct Cell {
    model: ActuationModel,
    motor_tau: f64,
    servo_tau: f64,
    latency: f64,
    rho_scale: f64,
    s_hold: f64,
    gamma_scale: f64,
    kind: EstimatorKind,
}

/// The grid as given on the command line.
struct Grid {
    models: Vec<ActuationModel>,
    motor_tau: Vec<f64>,
    servo_tau: Vec<f64>,
    latency: Vec<f64>,
    rho_scale: Vec<f64>,
    s_hold: Vec<f64>,
    gamma_scale: Vec<f64>,
    kinds: Vec<EstimatorKind>,
    /// A preset of the suite as the base scenario, and which of its axes the command line set.
    level: Option<String>,
    given: Given,
    start: Start,
    /// `None`: the paper scenario once per cell.
    seeds: Option<Vec<u64>>,
    duration: f64,
    csv: Option<String>,
}

/// Which level-owned axes the command line gave explicitly.
#[derive(Default)]
struct Given {
    actuation: bool,
    motor_tau: bool,
    servo_tau: bool,
    latency: bool,
}

fn list(flag: &str, v: &str) -> Result<Vec<f64>, String> {
    v.split(',')
        .map(|x| x.parse::<f64>().map_err(|e| format!("{flag} {x}: {e}")))
        .collect()
}

/// `0-7` (inclusive) or `0,3,9`.
fn seeds(v: &str) -> Result<Vec<u64>, String> {
    let num = |x: &str| {
        x.parse::<u64>()
            .map_err(|e| format!("--seeds {x}: {e} (want A-B or a list)"))
    };
    if let Some((a, b)) = v.split_once('-') {
        let (a, b) = (num(a)?, num(b)?);
        if b < a {
            return Err(format!("--seeds {v}: empty range"));
        }
        return Ok((a..=b).collect());
    }
    v.split(',').map(num).collect()
}

fn parse(args: impl Iterator<Item = String>) -> Result<Grid, String> {
    let mut g = Grid {
        models: vec![ActuationModel::Ideal, ActuationModel::Hexarotor],
        motor_tau: vec![0.0, 0.005, 0.01, 0.02, 0.03, 0.05],
        servo_tau: vec![ActuationConfig::hexarotor().servo_time_constant_s],
        latency: vec![0.0],
        rho_scale: vec![1.0],
        s_hold: vec![0.05, 0.2, 0.5],
        gamma_scale: vec![1.0, 0.3, 0.1, 0.03, 0.01],
        kinds: vec![
            EstimatorKind::Kfri,
            EstimatorKind::Tsk,
            EstimatorKind::Oracle,
        ],
        level: None,
        given: Given::default(),
        start: Start::Paper,
        seeds: None,
        duration: 40.0,
        csv: None,
    };
    let mut it = args;
    while let Some(flag) = it.next() {
        let v = it.next().ok_or(format!("{flag} needs a value"))?;
        match flag.as_str() {
            "--actuation" => {
                g.given.actuation = true;
                g.models = v
                    .split(',')
                    .map(|m| match m {
                        "ideal" => Ok(ActuationModel::Ideal),
                        "hexarotor" => Ok(ActuationModel::Hexarotor),
                        "quadrotor" => Ok(ActuationModel::Quadrotor),
                        _ => Err(format!(
                            "--actuation {m}: allowed ideal, hexarotor, quadrotor"
                        )),
                    })
                    .collect::<Result<_, _>>()?
            }
            "--motor-tau" => {
                g.given.motor_tau = true;
                g.motor_tau = list(&flag, &v)?
            }
            "--servo-tau" => {
                g.given.servo_tau = true;
                g.servo_tau = list(&flag, &v)?
            }
            "--latency" => {
                g.given.latency = true;
                g.latency = list(&flag, &v)?
            }
            "--rho-scale" => g.rho_scale = list(&flag, &v)?,
            "--level" => {
                let base = Scenario::preset(&v).ok_or(format!(
                    "--level {v}: allowed {}",
                    uam_env::scenario::PRESETS.join(", ")
                ))?;
                g.level = Some(v);
                if !g.given.actuation {
                    g.models = vec![base.actuation.model];
                }
                if !g.given.motor_tau {
                    g.motor_tau = vec![base.actuation.motor_time_constant_s];
                }
                if !g.given.servo_tau {
                    g.servo_tau = vec![base.actuation.servo_time_constant_s];
                }
                if !g.given.latency {
                    g.latency = vec![base.sensing.latency_s];
                }
            }
            "--s-hold" => g.s_hold = list(&flag, &v)?,
            "--gamma-scale" => g.gamma_scale = list(&flag, &v)?,
            "--estimators" => {
                g.kinds = v
                    .split(',')
                    .map(reproduce::parse_estimator)
                    .collect::<Result<_, _>>()
                    .map_err(|e| e.to_string())?
            }
            "--start" => {
                g.start = match v.as_str() {
                    "paper" => Start::Paper,
                    "reference" => Start::Reference,
                    _ => return Err(format!("--start {v}: allowed paper, reference")),
                }
            }
            "--seeds" => g.seeds = Some(seeds(&v)?),
            "--duration" => g.duration = v.parse().map_err(|e| format!("--duration {v}: {e}"))?,
            "--csv" => g.csv = Some(v),
            other => return Err(format!("unknown argument {other}")),
        }
    }
    if g.level.is_some() && g.seeds.is_none() {
        g.seeds = Some((0..8).collect());
    }
    Ok(g)
}

impl Grid {
    /// Every cell, in output order: actuation, estimator, latency, servo tau (the tables),
    /// then motor tau, `s_hold` (the rows), then Gamma scale (the columns).
    fn cells(&self) -> Vec<Cell> {
        let mut out = Vec::new();
        for &model in &self.models {
            // The lags exist only with rotors: the ideal plant has one motor/servo row.
            let (motor, servo) = if model == ActuationModel::Ideal {
                (&[0.0][..], &[0.0][..])
            } else {
                (&self.motor_tau[..], &self.servo_tau[..])
            };
            for &kind in &self.kinds {
                for &latency in &self.latency {
                    for &servo_tau in servo {
                        for &motor_tau in motor {
                            for &rho_scale in &self.rho_scale {
                                for &s_hold in &self.s_hold {
                                    for &gamma_scale in &self.gamma_scale {
                                        out.push(Cell {
                                            model,
                                            motor_tau,
                                            servo_tau,
                                            latency,
                                            rho_scale,
                                            s_hold,
                                            gamma_scale,
                                            kind,
                                        });
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        out
    }

    /// The scenario of a cell: the paper's (or the randomized family's) with the cell's
    /// settings. Validation happens in `Sim::with_seed`.
    fn scenario(&self, c: &Cell) -> Scenario {
        let mut sc = match (&self.level, &self.seeds) {
            (Some(level), _) => Scenario::preset(level).unwrap_or_else(Scenario::paper),
            (None, None) => Scenario::paper(),
            (None, Some(_)) => Scenario::randomized(),
        }
        .with_estimator(c.kind);
        sc.sim.duration = self.duration;
        sc.controller.s_hold = c.s_hold;
        sc.sensing.latency_s = c.latency;
        sc.actuation.model = c.model;
        sc.actuation.motor_time_constant_s = c.motor_tau;
        sc.actuation.servo_time_constant_s = c.servo_tau;
        if self.start == Start::Reference {
            sc = sc.started_on_reference();
        }
        sc
    }
}

/// One run of a cell: the paper's controller with the cell's `rho` and `Gamma` scales as
/// the only overrides.
fn run(sc: &Scenario, seed: u64, c: &Cell) -> Result<Metrics, String> {
    let mut sim = Sim::with_seed(sc, seed).map_err(|e| e.to_string())?;
    let nominal = Overrides::nominal(&sc.controller);
    let ov = Overrides {
        rho_1: c.rho_scale * nominal.rho_1,
        rho_2: c.rho_scale * nominal.rho_2,
        gamma_scale: c.gamma_scale,
        ..nominal
    };
    sim.run(&ov, |_| {}).map_err(|e| e.to_string())
}

fn reason(t: Termination) -> &'static str {
    match t {
        Termination::NonFinite => "nf",
        Termination::AttitudeSingularity => "att",
        Termination::ErrorBound => "err",
        Termination::Tilt => "tilt",
    }
}

/// Short number: `40`, `1.18`, `0.0035`.
fn short(v: f64) -> String {
    if !v.is_finite() {
        "–".into()
    } else if v == v.round() || v >= 100.0 {
        format!("{v:.0}")
    } else if v >= 0.1 {
        format!("{v:.2}")
    } else {
        format!("{v:.4}")
    }
}

/// The markdown cell of one run.
fn md_cell(m: &Metrics) -> String {
    let mut s = match m.terminated {
        None => format!("{} / {}", short(m.t_end), short(m.steady_state_rmse["x"])),
        Some(t) => format!("{:.2} {}", m.t_end, reason(t)),
    };
    if let Some(f) = m.actuator_saturation_fraction {
        let _ = write!(s, " / {:.0}%", 100.0 * f);
    }
    s
}

/// The markdown cell of a cell's seeds: survivors out of runs, and the survivors' median x.
fn md_cell_seeds(ms: &[Metrics]) -> String {
    let mut x: Vec<f64> = ms
        .iter()
        .filter(|m| m.terminated.is_none())
        .map(|m| m.steady_state_rmse["x"])
        .collect();
    x.sort_by(f64::total_cmp);
    let k = x.len();
    let mut s = format!("{k}/{}", ms.len());
    if k > 0 {
        let med = if k % 2 == 1 {
            x[k / 2]
        } else {
            0.5 * (x[k / 2 - 1] + x[k / 2])
        };
        let _ = write!(s, " / {}", short(med));
    }
    s
}

fn model_name(m: ActuationModel) -> &'static str {
    match m {
        ActuationModel::Ideal => "ideal",
        ActuationModel::Hexarotor => "hexarotor",
        ActuationModel::Quadrotor => "quadrotor",
    }
}

fn csv_header() -> String {
    let mut h = String::from(
        "level,actuation,estimator,latency_s,servo_tau_s,motor_tau_s,rho_scale,s_hold,gamma_scale,seed,t_end,terminated",
    );
    for k in STATE_NAMES {
        let _ = write!(h, ",ss_rmse_{k}");
    }
    h.push_str(",saturation_fraction\n");
    h
}

fn csv_row(level: &str, c: &Cell, seed: u64, m: &Metrics) -> String {
    let mut r = format!(
        "{level},{},{},{},{},{},{},{},{},{},{},{}",
        model_name(c.model),
        c.kind.as_str(),
        c.latency,
        c.servo_tau,
        c.motor_tau,
        c.rho_scale,
        c.s_hold,
        c.gamma_scale,
        seed,
        m.t_end,
        m.terminated.map(|t| t.as_str()).unwrap_or("")
    );
    for k in STATE_NAMES {
        let _ = write!(r, ",{}", m.steady_state_rmse[k]);
    }
    match m.actuator_saturation_fraction {
        Some(f) => {
            let _ = writeln!(r, ",{f}");
        }
        None => r.push_str(",\n"),
    }
    r
}

fn main_inner() -> Result<(), String> {
    let g = parse(std::env::args().skip(1))?;
    let started = Instant::now();
    let cells = g.cells();
    let seed_list = g
        .seeds
        .clone()
        .unwrap_or_else(|| vec![Scenario::paper().seed]);
    // Parallel over (cell, seed); collect keeps the order, so the output is deterministic.
    let jobs: Vec<(usize, u64)> = (0..cells.len())
        .flat_map(|i| seed_list.iter().map(move |&s| (i, s)))
        .collect();
    let results: Vec<Metrics> = jobs
        .par_iter()
        .map(|&(i, seed)| run(&g.scenario(&cells[i]), seed, &cells[i]))
        .collect::<Result<_, _>>()?;
    let per_cell: Vec<&[Metrics]> = results.chunks(seed_list.len()).collect();

    let mut md = String::new();
    let ncol = g.gamma_scale.len();
    let rows_per_table = g.s_hold.len() * g.rho_scale.len();
    let level = g.level.as_deref().unwrap_or(if g.seeds.is_some() {
        "randomized"
    } else {
        "paper"
    });
    let mut i = 0;
    while i < cells.len() {
        let c = cells[i];
        let hexa = c.model != ActuationModel::Ideal;
        let n_rows = rows_per_table * if hexa { g.motor_tau.len() } else { 1 };
        let _ = write!(
            md,
            "### {level}: {}, {}, latency {} ms",
            c.kind.as_str(),
            model_name(c.model),
            1e3 * c.latency
        );
        if hexa {
            let _ = write!(md, ", servo tau {} ms", 1e3 * c.servo_tau);
        }
        md.push_str("\n\n| motor tau | rho x | s_hold |");
        for gs in &g.gamma_scale {
            let _ = write!(md, " Gamma x{gs} |");
        }
        md.push_str("\n|---|---|---|");
        md.push_str(&"---|".repeat(ncol));
        md.push('\n');
        for r in 0..n_rows {
            let row = &cells[i + r * ncol];
            let motor = if hexa {
                format!("{} ms", 1e3 * row.motor_tau)
            } else {
                "–".into()
            };
            let _ = write!(md, "| {motor} | {} | {} |", row.rho_scale, row.s_hold);
            for k in 0..ncol {
                let ms = per_cell[i + r * ncol + k];
                let text = if g.seeds.is_some() {
                    md_cell_seeds(ms)
                } else {
                    md_cell(&ms[0])
                };
                let _ = write!(md, " {text} |");
            }
            md.push('\n');
        }
        md.push('\n');
        i += n_rows * ncol;
    }
    print!("{md}");
    if let Some(path) = &g.csv {
        let mut text = csv_header();
        for (&(ci, seed), m) in jobs.iter().zip(&results) {
            text.push_str(&csv_row(level, &cells[ci], seed, m));
        }
        std::fs::write(path, text).map_err(|e| format!("{path}: {e}"))?;
    }
    eprintln!(
        "uam-survival: {} runs in {:.1} s",
        jobs.len(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

fn main() -> ExitCode {
    match main_inner() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("uam-survival: {e}");
            ExitCode::FAILURE
        }
    }
}
