//! The paper's comparison (section IV) as data: the scenario run once per estimator with a
//! decimated trace, the §7 metrics of each run, Table I beside the paper's values and the
//! final rule bases.
//!
//! Everything here returns values; only [`write_outputs`] touches the file system. The
//! `uam-reproduce` binary and `uam_gym._core.reproduce` are thin layers over [`run`], so an
//! installed wheel reproduces the paper without cargo.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use thiserror::Error;

use crate::controller::{Overrides, PostTa};
use crate::error::ConfigError;
use crate::estimator::EstimatorKind;
use crate::metrics::Metrics;
use crate::scenario::Scenario;
use crate::sim::{ControlRecord, Sim};
use crate::types::{Vec8, STATE_NAMES};

/// Keep one trace row every this many control updates (10 ms at the default 1 ms).
pub const DECIMATE: usize = 10;

/// Most trace rows one run may keep (about 0.4 GB in memory, 0.6 GB of CSV): a longer run
/// is refused instead of exhausting memory.
pub const MAX_TRACE_ROWS: u64 = 1_000_000;

/// The estimators run when none are named: the paper's pair.
pub const DEFAULT_ESTIMATORS: [EstimatorKind; 2] = [EstimatorKind::Kfri, EstimatorKind::Tsk];

/// Every estimator name, in the order they are listed in messages.
fn estimator_names() -> String {
    EstimatorKind::ALL.map(|k| k.as_str()).join(", ")
}

/// The paper's Table I (steady-state RMSE, STD): proposed (K-FRI), then reference (TSK).
/// cm for x, y, z; rad otherwise.
pub const PAPER_TABLE_I: [(&str, [f64; 4]); 8] = [
    ("x", [5.14, 6.98, 5.53, 7.01]),
    ("y", [5.99, 7.12, 6.40, 7.13]),
    ("z", [3.81, 5.54, 3.97, 5.68]),
    ("phi", [0.0493, 0.0782, 0.1155, 0.1324]),
    ("theta", [0.0491, 0.0651, 0.0858, 0.0930]),
    ("psi", [0.0282, 0.0287, 0.0595, 0.0624]),
    ("q1", [0.1049, 0.1628, 0.1858, 0.1870]),
    ("q2", [0.0332, 0.0357, 0.0426, 0.0409]),
];

/// Rules the paper's K-FRI run added.
pub const PAPER_RULES_ADDED: usize = 1056;

/// `summary.json`'s note on units.
const UNITS: &str = "steady_state_* in cm for x, y, z and rad otherwise; SI elsewhere";

/// `summary.json`'s note on the disturbance the paper leaves incomplete.
const DISTURBANCE_COMPLETION: &str = "d_ext = [s, s, s, 0.2 s, 0.2 s, 0.2 s, 0.2 s, 0.2 s], \
                                      s = sin(pi t / 8) (docs/model.md §4)";

/// Why a reproduction could not be run or written.
#[derive(Debug, Error)]
pub enum ReproduceError {
    /// A setting is invalid (the scenario, an override or the estimator list).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Reading the scenario file or writing an output failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// An output could not be serialised to JSON.
    #[error("could not serialise {what}: {source}")]
    Serialise {
        /// Which output.
        what: String,
        /// What serde said.
        source: serde_json::Error,
    },
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> ReproduceError + '_ {
    move |source| ReproduceError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn ser_err(what: String) -> impl FnOnce(serde_json::Error) -> ReproduceError {
    move |source| ReproduceError::Serialise { what, source }
}

/// An estimator by its config name ([`EstimatorKind::as_str`]: `kfri`, `tsk`, `none`,
/// `oracle`, `observer`).
pub fn parse_estimator(name: &str) -> Result<EstimatorKind, ConfigError> {
    EstimatorKind::ALL
        .into_iter()
        .find(|k| k.as_str() == name)
        .ok_or_else(|| {
            ConfigError::invalid(
                "estimators",
                format!("unknown estimator {name:?}: allowed {}", estimator_names()),
            )
        })
}

/// A post-`t_a` mode by its config name (`hold`, `literal`).
pub fn parse_post_ta(name: &str) -> Result<PostTa, ConfigError> {
    match name {
        "hold" => Ok(PostTa::Hold),
        "literal" => Ok(PostTa::Literal),
        _ => Err(ConfigError::invalid(
            "controller.post_ta",
            format!("unknown mode {name:?}: allowed hold, literal"),
        )),
    }
}

/// A scenario file: JSON if its name ends in `.json`, TOML otherwise.
pub fn load_scenario_file(path: &Path) -> Result<Scenario, ReproduceError> {
    let text = std::fs::read_to_string(path).map_err(io_err(path))?;
    let parsed = if path.extension().is_some_and(|e| e == "json") {
        Scenario::from_json_str(&text)
    } else {
        Scenario::from_toml_str(&text)
    };
    Ok(parsed?.into_inner())
}

/// What a reproduction changes in its base scenario, and which estimators it runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Flight time, s (`sim.duration`); `None` keeps the scenario's.
    pub duration: Option<f64>,
    /// Post-`t_a` time to go, s (`controller.s_hold`); `None` keeps the scenario's.
    pub s_hold: Option<f64>,
    /// Post-`t_a` mode (`controller.post_ta`); `None` keeps the scenario's.
    pub post_ta: Option<PostTa>,
    /// The estimators to run, each once, in this order.
    pub estimators: Vec<EstimatorKind>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            duration: None,
            s_hold: None,
            post_ta: None,
            estimators: DEFAULT_ESTIMATORS.to_vec(),
        }
    }
}

impl Options {
    /// `base` with these overrides, validated.
    pub fn apply(&self, mut base: Scenario) -> Result<Scenario, ConfigError> {
        if let Some(d) = self.duration {
            base.sim.duration = d;
        }
        if let Some(s) = self.s_hold {
            base.controller.s_hold = s;
        }
        if let Some(m) = self.post_ta {
            base.controller.post_ta = m;
        }
        base.validate()?;
        Ok(base)
    }
}

/// The decimated trace of one run: one entry per kept control update, columns as arrays.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trace {
    /// Time of the update, s.
    pub t: Vec<f64>,
    /// True generalised coordinates.
    pub xi: Vec<Vec8>,
    /// Reference coordinates.
    pub xi_d: Vec<Vec8>,
    /// True lumped disturbance, N / N m.
    pub d: Vec<Vec8>,
    /// Its estimate, N / N m.
    pub d_hat: Vec<Vec8>,
    /// Applied generalised force, N / N m.
    pub tau: Vec<Vec8>,
    /// Rules in the estimator's base.
    pub rules: Vec<usize>,
}

impl Trace {
    /// The vector columns with their CSV prefixes, in CSV order.
    pub const GROUPS: [&'static str; 5] = ["xi", "xi_d", "d", "d_hat", "tau"];

    fn with_capacity(n: usize) -> Self {
        Trace {
            t: Vec::with_capacity(n),
            xi: Vec::with_capacity(n),
            xi_d: Vec::with_capacity(n),
            d: Vec::with_capacity(n),
            d_hat: Vec::with_capacity(n),
            tau: Vec::with_capacity(n),
            rules: Vec::with_capacity(n),
        }
    }

    /// Appends one control update.
    pub fn push(&mut self, r: &ControlRecord) {
        self.t.push(r.t);
        self.xi.push(r.state.xi);
        self.xi_d.push(r.reference.xi);
        self.d.push(r.d);
        self.d_hat.push(r.d_hat);
        self.tau.push(r.tau);
        self.rules.push(r.rule_count);
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// True when no row was kept.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// The vector columns in the order of [`Trace::GROUPS`].
    pub fn groups(&self) -> [&[Vec8]; 5] {
        [&self.xi, &self.xi_d, &self.d, &self.d_hat, &self.tau]
    }

    /// The CSV header: `t`, then `<group>_<state>` for every group and state, then `rules`.
    pub fn csv_header() -> String {
        let mut h = String::from("t");
        for group in Self::GROUPS {
            for n in STATE_NAMES {
                let _ = write!(h, ",{group}_{n}");
            }
        }
        h.push_str(",rules\n");
        h
    }

    /// The trace as CSV: shortest round-trip `t`, nine-digit scientific values.
    pub fn to_csv(&self) -> String {
        let mut out = Self::csv_header();
        out.reserve(self.len() * 600);
        let groups = self.groups();
        for (i, t) in self.t.iter().enumerate() {
            let _ = write!(out, "{t}");
            for g in &groups {
                for x in g[i].iter() {
                    let _ = write!(out, ",{x:.9e}");
                }
            }
            let _ = writeln!(out, ",{}", self.rules[i]);
        }
        out
    }
}

/// One estimator's run of the scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimatorRun {
    /// The estimator.
    pub kind: EstimatorKind,
    /// Every [`DECIMATE`]-th control update, the first included.
    pub trace: Trace,
    /// The §7 figures.
    pub metrics: Metrics,
    /// The final rule base (antecedents and consequents); `None` for `none` and `oracle`.
    pub rule_base: Option<serde_json::Value>,
}

/// Trace rows a run of `sc` keeps at most.
fn trace_rows(sc: &Scenario) -> u64 {
    let updates = sc.sim.n_steps().div_ceil(u64::from(sc.sim.control_divisor));
    updates.div_ceil(DECIMATE as u64)
}

/// Runs `sc` once with estimator `kind` and the nominal controller.
pub fn run_estimator(sc: &Scenario, kind: EstimatorKind) -> Result<EstimatorRun, ReproduceError> {
    let sc = sc.clone().with_estimator(kind);
    let rows = trace_rows(&sc);
    if rows > MAX_TRACE_ROWS {
        return Err(ConfigError::out_of_range(
            "sim.duration",
            sc.sim.duration,
            format!(
                "at most {MAX_TRACE_ROWS} trace rows of one per {DECIMATE} control updates \
                 (this run would keep {rows})"
            ),
        )
        .into());
    }
    let mut sim = Sim::new(&sc)?;
    let mut trace = Trace::with_capacity(usize::try_from(rows).unwrap_or(0));
    let mut k = 0usize;
    let metrics = sim.run(&Overrides::nominal(&sc.controller), |r| {
        if k.is_multiple_of(DECIMATE) {
            trace.push(r);
        }
        k += 1;
    })?;
    let rule_base = Some(sim.estimator().rule_base_json()).filter(|v| !v.is_null());
    Ok(EstimatorRun {
        kind,
        trace,
        metrics,
        rule_base,
    })
}

/// The reproduction: the scenario as run and one [`EstimatorRun`] per estimator.
#[derive(Debug, Clone, PartialEq)]
pub struct Reproduction {
    /// The scenario every run used (its estimator kind aside).
    pub scenario: Scenario,
    /// The runs, in the order the estimators were given.
    pub runs: Vec<EstimatorRun>,
}

/// Runs `base` with `opts`: each estimator once, in parallel.
pub fn run(base: Scenario, opts: &Options) -> Result<Reproduction, ReproduceError> {
    let scenario = opts.apply(base)?;
    if opts.estimators.is_empty() {
        return Err(ConfigError::invalid(
            "estimators",
            format!("empty: allowed one or more of {}", estimator_names()),
        )
        .into());
    }
    for (i, k) in opts.estimators.iter().enumerate() {
        if opts.estimators[..i].contains(k) {
            return Err(ConfigError::invalid(
                "estimators",
                format!("{} is listed twice: allowed each at most once", k.as_str()),
            )
            .into());
        }
    }
    let runs = opts
        .estimators
        .par_iter()
        .map(|&kind| run_estimator(&scenario, kind))
        .collect::<Result<_, _>>()?;
    Ok(Reproduction { scenario, runs })
}

/// `v` to four decimals, or a dash when it is undefined (a run that ended before `t_a`).
fn four(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.4}")
    } else {
        "–".into()
    }
}

/// How a run ended, in words: `ran to the end` or `terminated at 3.665 s (attitude_singularity)`.
fn ending(m: &Metrics) -> String {
    match m.terminated {
        None => "ran to the end".into(),
        Some(why) => format!("terminated at {:.3} s ({})", m.t_end, why.as_str()),
    }
}

impl Reproduction {
    /// The run of estimator `kind`, if it was run.
    pub fn run_of(&self, kind: EstimatorKind) -> Option<&EstimatorRun> {
        self.runs.iter().find(|r| r.kind == kind)
    }

    /// What `summary.json` holds: the metrics per estimator name, and `meta` (the scenario
    /// as run, units, the disturbance completion). Undefined metrics (NaN) become `null`.
    pub fn summary(&self) -> Result<serde_json::Value, ReproduceError> {
        let mut summary = serde_json::Map::new();
        for r in &self.runs {
            let name = r.kind.as_str();
            let v = serde_json::to_value(&r.metrics)
                .map_err(ser_err(format!("the metrics of {name}")))?;
            summary.insert(name.to_string(), v);
        }
        let scenario =
            serde_json::to_value(&self.scenario).map_err(ser_err("the scenario".into()))?;
        let mut meta = serde_json::Map::new();
        meta.insert("scenario".into(), scenario);
        meta.insert("units".into(), UNITS.into());
        meta.insert(
            "disturbance_completion".into(),
            DISTURBANCE_COMPLETION.into(),
        );
        summary.insert("meta".into(), serde_json::Value::Object(meta));
        Ok(serde_json::Value::Object(summary))
    }

    /// [`Reproduction::summary`] as the pretty-printed text of `summary.json`.
    pub fn summary_json(&self) -> Result<String, ReproduceError> {
        serde_json::to_string_pretty(&self.summary()?).map_err(ser_err("the summary".into()))
    }

    /// Table I in markdown, ours beside the paper's; `None` unless both K-FRI and TSK ran.
    pub fn table_i(&self) -> Option<String> {
        let kfri = &self.run_of(EstimatorKind::Kfri)?.metrics;
        let tsk = &self.run_of(EstimatorKind::Tsk)?.metrics;
        let mut t = String::from(
            "| state | K-FRI RMSE (ours) | K-FRI RMSE (paper) | TSK RMSE (ours) | TSK RMSE (paper) \
             | K-FRI STD (ours) | K-FRI STD (paper) | TSK STD (ours) | TSK STD (paper) | lower RMSE (ours) |\n\
             |---|---|---|---|---|---|---|---|---|---|\n",
        );
        for (name, p) in PAPER_TABLE_I {
            let ours = |m: &BTreeMap<String, f64>| m.get(name).copied().unwrap_or(f64::NAN);
            let (kr, tr) = (ours(&kfri.steady_state_rmse), ours(&tsk.steady_state_rmse));
            let better = match (kr.is_finite(), tr.is_finite()) {
                (true, true) if kr < tr => format!("K-FRI by {:.0} %", 100.0 * (tr - kr) / tr),
                (true, true) => format!("TSK by {:.0} %", 100.0 * (kr - tr) / kr),
                (true, false) => "K-FRI (TSK terminated)".into(),
                (false, true) => "TSK (K-FRI terminated)".into(),
                _ => "–".into(),
            };
            let unit = if ["x", "y", "z"].contains(&name) {
                "cm"
            } else {
                "rad"
            };
            let _ = writeln!(
                t,
                "| {name} ({unit}) | {} | {} | {} | {} | {} | {} | {} | {} | {better} |",
                four(kr),
                p[0],
                four(tr),
                p[2],
                four(ours(&kfri.steady_state_std)),
                p[1],
                four(ours(&tsk.steady_state_std)),
                p[3],
            );
        }
        let ended = if kfri.terminated.is_none() && tsk.terminated.is_none() {
            "Neither run terminated.".to_string()
        } else {
            format!("K-FRI {}; TSK {}.", ending(kfri), ending(tsk))
        };
        let _ = writeln!(
            t,
            "\nRules added by K-FRI: {} (paper: {PAPER_RULES_ADDED}). {ended}",
            kfri.rules_added
        );
        Some(t)
    }

    /// One line per run for a terminal: how it ended, rules added, steady-state RMSE of x
    /// and q1.
    pub fn report_lines(&self) -> Vec<String> {
        self.runs
            .iter()
            .map(|r| {
                let m = &r.metrics;
                let ss = |k: &str| m.steady_state_rmse.get(k).copied().unwrap_or(f64::NAN);
                format!(
                    "{:>6}: t_end {:.3} s, {}, rules added {}, ss RMSE x {} cm, q1 {} rad",
                    r.kind.as_str(),
                    m.t_end,
                    match m.terminated {
                        None => "not terminated".to_string(),
                        Some(why) => format!("terminated ({})", why.as_str()),
                    },
                    m.rules_added,
                    four(ss("x")),
                    four(ss("q1")),
                )
            })
            .collect()
    }
}

/// Writes the reproduction into `dir` (created if missing): `table_i.md` (when K-FRI and TSK
/// both ran), `<estimator>.csv`, `<estimator>_rules.json` (TSK-based estimators) and
/// `summary.json`, in that order. Returns the paths written.
pub fn write_outputs(dir: &Path, rep: &Reproduction) -> Result<Vec<PathBuf>, ReproduceError> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let mut written = Vec::new();
    let mut write = |name: String, text: String| -> Result<(), ReproduceError> {
        let path = dir.join(name);
        std::fs::write(&path, text).map_err(io_err(&path))?;
        written.push(path);
        Ok(())
    };
    if let Some(t) = rep.table_i() {
        write("table_i.md".into(), t)?;
    }
    for r in &rep.runs {
        let name = r.kind.as_str();
        write(format!("{name}.csv"), r.trace.to_csv())?;
        if let Some(rules) = &r.rule_base {
            let text = serde_json::to_string(rules)
                .map_err(ser_err(format!("the rule base of {name}")))?;
            write(format!("{name}_rules.json"), text)?;
        }
    }
    write("summary.json".into(), rep.summary_json()?)?;
    Ok(written)
}
