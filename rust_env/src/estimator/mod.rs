//! Lumped-disturbance estimators (docs/model.md §6, paper section III-A, E4–E12, E18).
//!
//! The main one is the TSK fuzzy estimator with K-closest fuzzy rule interpolation (kind
//! `kfri`): two inputs `sigma_1 = max_i |eps1_i|` and `sigma_2 = max_i |eps2_i|`, a sparse
//! initial grid of rules with linear consequents `f_li = a_li1 sigma_1 + a_li2 sigma_2 + a_li0`
//! per channel, adapted online by E18, and a new rule interpolated from the K closest ones
//! whenever an observation is not matched. Kind `tsk` is the paper's reference "without K-FRI";
//! `none` estimates 0 and `oracle` returns the true disturbance (a baseline); `observer` is
//! a classical disturbance observer on the measured acceleration (`observer.rs`).
//!
//! Units: `d_hat` is a generalised force in the plant's coordinates (N for x, y, z; N m for the
//! three Euler-angle channels and the two joints).
//!
//! [`AnyEstimator`] is what the simulation holds: an enum over the kinds that implements
//! [`Estimator`] by a `match`, so there is no dynamic dispatch on the hot path.

mod kfri;
mod observer;
mod rule_base;
mod triangle;
mod tsk;

use serde::{Deserialize, Serialize};

pub use observer::Observer;
pub use triangle::Triangle;
pub use tsk::{Rule, TskEstimator};

use crate::error::{check, ConfigError};
use crate::plant::Dynamics;
use crate::types::{Vec8, NDOF};

/// The paper's adaptive gains `Gamma` (section IV-A), kept as a named set. With this model's
/// link inertias the joints' sampled adaptive loops diverge with them (docs/model.md §4).
pub const PAPER_GAMMA: [f64; NDOF] = [200.0, 160.0, 160.0, 0.5, 0.8, 1.2, 470.0, 470.0];

/// The default adaptive gains `Gamma` (docs/model.md §4): the paper's, except the two joints.
pub const DEFAULT_GAMMA: [f64; NDOF] = [200.0, 160.0, 160.0, 0.5, 0.8, 1.2, 0.04, 0.002];

/// The paper's five fuzzy sets of `sigma_1` (m or rad), section IV-A.
pub const PAPER_SIGMA1_SETS: [Triangle; 5] = [
    Triangle::new(-1.15, -1.0, -0.8),
    Triangle::new(-0.65, -0.5, -0.3),
    Triangle::new(-0.15, 0.0, 0.2),
    Triangle::new(0.35, 0.5, 0.7),
    Triangle::new(0.85, 1.0, 1.2),
];

/// The paper's five fuzzy sets of `sigma_2` (m/s or rad/s), section IV-A.
pub const PAPER_SIGMA2_SETS: [Triangle; 5] = [
    Triangle::new(-5.5, -5.0, -4.0),
    Triangle::new(-3.0, -2.5, -1.5),
    Triangle::new(-0.5, 0.0, 1.0),
    Triangle::new(2.0, 2.5, 3.5),
    Triangle::new(4.5, 5.0, 6.0),
];

/// The largest allowed `max_rules` (and initial rule count): 2^24 rules, about 4 GB.
pub const MAX_RULES_LIMIT: usize = 1 << 24;

/// The largest allowed `observer_tau_s`, s.
pub const MAX_OBSERVER_TAU_S: f64 = 10.0;

/// Which disturbance estimator the controller uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EstimatorKind {
    /// TSK estimator with K-closest fuzzy rule interpolation (the paper's method).
    #[default]
    Kfri,
    /// The same TSK estimator without interpolation (the paper's reference).
    Tsk,
    /// No estimator: `d_hat = 0`.
    None,
    /// The true disturbance, `d_hat = d` (an upper-bound baseline, not realisable).
    Oracle,
    /// A disturbance observer on the measured acceleration, low-passed by `observer_tau_s`.
    Observer,
}

impl EstimatorKind {
    /// Every kind, the default first.
    pub const ALL: [EstimatorKind; 5] = [
        EstimatorKind::Kfri,
        EstimatorKind::Tsk,
        EstimatorKind::None,
        EstimatorKind::Oracle,
        EstimatorKind::Observer,
    ];

    /// The lowercase name used in configs and reports: `kfri`, `tsk`, `none`, `oracle`,
    /// `observer`.
    pub fn as_str(&self) -> &'static str {
        match self {
            EstimatorKind::Kfri => "kfri",
            EstimatorKind::Tsk => "tsk",
            EstimatorKind::None => "none",
            EstimatorKind::Oracle => "oracle",
            EstimatorKind::Observer => "observer",
        }
    }
}

/// Estimator configuration (docs/model.md §6). The `Default` is the paper's scenario with the
/// default gains.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorConfig {
    /// Which estimator. Default `kfri`.
    pub kind: EstimatorKind,
    /// Fuzzy sets of `sigma_1` (m or rad). Default [`PAPER_SIGMA1_SETS`].
    pub sigma1_sets: Vec<Triangle>,
    /// Fuzzy sets of `sigma_2` (m/s or rad/s). Default [`PAPER_SIGMA2_SETS`].
    pub sigma2_sets: Vec<Triangle>,
    /// K, the number of closest rules an interpolated rule is built from. Default 3; at least
    /// 1 and at most the initial rule count.
    pub k: usize,
    /// Matching threshold `mu_max` in `[0, 1]` (dimensionless): an observation is matched when
    /// some rule has both antecedent memberships `> mu_max`. Default 0.5.
    pub mu_max: f64,
    /// Upper bound on the rule base size (initial rules included). Default 4096; at least the
    /// initial rule count and at most [`MAX_RULES_LIMIT`].
    pub max_rules: usize,
    /// Adaptive gains `Gamma_i > 0` per channel (E18). Default [`DEFAULT_GAMMA`].
    pub gamma: [f64; NDOF],
    /// Time constant (s) of a first-order low-pass on the estimate the law receives
    /// ([`OutputFilter`]); 0 (the default, the paper's) passes `d_hat` through. The
    /// adaptation (E18) runs on the unfiltered estimator either way.
    pub output_tau_s: f64,
    /// Time constant (s) of the disturbance observer's low-pass (kind `observer`), in
    /// `(0, 10]`. Default 0.05.
    pub observer_tau_s: f64,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        EstimatorConfig {
            kind: EstimatorKind::Kfri,
            sigma1_sets: PAPER_SIGMA1_SETS.to_vec(),
            sigma2_sets: PAPER_SIGMA2_SETS.to_vec(),
            k: 3,
            mu_max: 0.5,
            max_rules: 4096,
            gamma: DEFAULT_GAMMA,
            output_tau_s: 0.0,
            observer_tau_s: 0.05,
        }
    }
}

/// `prefix.name`, or `name` for an empty prefix.
pub(crate) fn join(prefix: &str, name: &str) -> String {
    if prefix.is_empty() {
        name.to_string()
    } else {
        format!("{prefix}.{name}")
    }
}

/// The checks of `k`, `mu_max`, `max_rules` and `gamma` against an initial base of
/// `initial` rules.
pub(crate) fn validate_common(
    cfg: &EstimatorConfig,
    prefix: &str,
    initial: usize,
) -> Result<(), ConfigError> {
    if cfg.k == 0 || cfg.k > initial {
        return Err(ConfigError::out_of_range(
            join(prefix, "k"),
            cfg.k as f64,
            format!("[1, {initial}] (1 to the initial rule count)"),
        ));
    }
    check::in_closed(&join(prefix, "mu_max"), cfg.mu_max, 0.0, 1.0)?;
    if cfg.max_rules < initial || cfg.max_rules > MAX_RULES_LIMIT {
        return Err(ConfigError::out_of_range(
            join(prefix, "max_rules"),
            cfg.max_rules as f64,
            format!("[{initial}, {MAX_RULES_LIMIT}] (the initial rule count to the limit)"),
        ));
    }
    for (i, &g) in cfg.gamma.iter().enumerate() {
        check::positive(&format!("{}[{i}]", join(prefix, "gamma")), g)?;
    }
    check::in_closed(&join(prefix, "output_tau_s"), cfg.output_tau_s, 0.0, 1e3)?;
    // One range check, so a NaN is reported with the allowed range too.
    let field = join(prefix, "observer_tau_s");
    if !(cfg.observer_tau_s > 0.0 && cfg.observer_tau_s <= MAX_OBSERVER_TAU_S) {
        return Err(ConfigError::out_of_range(
            field,
            cfg.observer_tau_s,
            format!("(0, {MAX_OBSERVER_TAU_S}]"),
        ));
    }
    Ok(())
}

/// The first-order low-pass `y_k = y_{k-1} + a (x_k - y_{k-1})`, `a = 1 - exp(-dt / tau)`
/// (the exact discretisation of `tau y' = x - y` for `x` held over the step), started at
/// its first input; `tau = 0` passes the input through. What a practitioner puts between
/// an estimator and a law on hardware: the adaptive estimate then cannot move faster
/// than the actuators and the latency can follow.
#[derive(Debug, Clone)]
pub struct OutputFilter {
    a: f64,
    y: Option<Vec8>,
}

impl OutputFilter {
    /// A filter of time constant `tau_s` (s, `>= 0`) stepped every `dt` (s, `> 0`).
    pub fn new(tau_s: f64, dt: f64) -> Self {
        let a = if tau_s > 0.0 {
            -(-dt / tau_s).exp_m1()
        } else {
            1.0
        };
        OutputFilter { a, y: None }
    }

    /// The filtered value after input `x`.
    pub fn apply(&mut self, x: &Vec8) -> Vec8 {
        let y = match self.y {
            Some(y) if self.a < 1.0 => y + (x - y) * self.a,
            _ => *x,
        };
        self.y = Some(y);
        y
    }

    /// Forgets the state: the next input passes through.
    pub fn reset(&mut self) {
        self.y = None;
    }
}

impl EstimatorConfig {
    /// Checks the configuration; `prefix` is the dotted path of this section (e.g.
    /// `estimator`), used in the error's field. Checked for every kind:
    /// - each triangle finite with `a <= b <= c` and `a < c` (field `prefix.sigma1_sets[i]`);
    /// - at least one set per input (`prefix.sigma1_sets`, `prefix.sigma2_sets`), and an initial
    ///   grid of at most [`MAX_RULES_LIMIT`] rules (`prefix.sigma2_sets`);
    /// - `1 <= k <= ` the initial rule count `sigma1_sets.len() * sigma2_sets.len()` (`prefix.k`);
    /// - `mu_max` in `[0, 1]` (`prefix.mu_max`);
    /// - the initial rule count `<= max_rules <=` [`MAX_RULES_LIMIT`] (`prefix.max_rules`);
    /// - each `gamma[i]` finite and `> 0` (`prefix.gamma[i]`);
    /// - `output_tau_s` in `[0, 1000]` s (`prefix.output_tau_s`);
    /// - `observer_tau_s` finite in `(0, 10]` s (`prefix.observer_tau_s`).
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        for (name, sets) in [
            ("sigma1_sets", &self.sigma1_sets),
            ("sigma2_sets", &self.sigma2_sets),
        ] {
            let field = join(prefix, name);
            if sets.is_empty() {
                return Err(ConfigError::invalid(
                    field,
                    "needs at least one triangle (a, b, c)",
                ));
            }
            for (i, t) in sets.iter().enumerate() {
                if !t.is_valid() {
                    return Err(ConfigError::invalid(
                        format!("{field}[{i}]"),
                        format!(
                            "triangle (a, b, c) = ({}, {}, {}) must be finite with a <= b <= c and a < c",
                            t.a, t.b, t.c
                        ),
                    ));
                }
            }
        }
        let initial = self
            .sigma1_sets
            .len()
            .checked_mul(self.sigma2_sets.len())
            .filter(|&n| n <= MAX_RULES_LIMIT)
            .ok_or_else(|| {
                ConfigError::invalid(
                    join(prefix, "sigma2_sets"),
                    format!(
                        "{} x {} sets make more than {MAX_RULES_LIMIT} initial rules",
                        self.sigma1_sets.len(),
                        self.sigma2_sets.len()
                    ),
                )
            })?;
        validate_common(self, prefix, initial)
    }

    /// The initial rule count `sigma1_sets.len() * sigma2_sets.len()` (saturating).
    pub fn initial_rule_count(&self) -> usize {
        self.sigma1_sets
            .len()
            .saturating_mul(self.sigma2_sets.len())
    }
}

/// The estimator's inputs at one control step.
#[derive(Debug, Clone, Copy)]
pub struct EstimatorInput<'a> {
    /// Tracking error `eps1 = xi_d - xi` (m, rad).
    pub eps1: &'a Vec8,
    /// Rate error `eps2 = xi_d_dot - xi_dot` (m/s, rad/s).
    pub eps2: &'a Vec8,
    /// `z = M^-1 delta` (E18), with `delta = eps2 - eps2d` (m/s, rad/s) and `M` the mass matrix.
    pub minv_delta: &'a Vec8,
    /// Multiplies every `Gamma_i` this step (a gain-schedule hook), dimensionless, `> 0`.
    pub gamma_scale: f64,
    /// Control period, s.
    pub dt: f64,
    /// The true lumped disturbance (N, N m), used only by the oracle.
    pub d_true: &'a Vec8,
    /// The measured `xi_dot` (m/s, rad/s) the law saw; used only by the observer.
    pub xi_dot: &'a Vec8,
    /// The nominal model at the measured state (`M_n`, `h_n`, `G_n`); used only by the
    /// observer.
    pub dynamics: &'a Dynamics,
    /// The generalised force commanded at the previous control update (N, N m), `None` at
    /// the first; used only by the observer.
    pub tau_prev: Option<&'a Vec8>,
    /// The measurement's age in control periods (`sensing.latency_s / dt`); used only by
    /// the observer.
    pub delay: usize,
}

/// A disturbance estimator, stepped once per control step.
pub trait Estimator {
    /// Advances the estimator by one control step and returns `d_hat` (N for x, y, z; N m for
    /// the rest). Never panics; a non-finite input never makes it panic either.
    fn step(&mut self, input: &EstimatorInput) -> Vec8;
    /// Number of rules in the base (0 for estimators without one).
    fn rule_count(&self) -> usize;
    /// Number of rules added by interpolation since construction or the last reset.
    fn rules_added(&self) -> usize;
    /// Restores the initial state (the initial rule base with its initial parameters).
    fn reset(&mut self);
}

/// The observation `[sigma_1, sigma_2] = [max_i |eps1_i|, max_i |eps2_i|]` (paper step 1).
/// NaN entries are ignored by the maximum; the estimators check finiteness separately.
pub fn observation(eps1: &Vec8, eps2: &Vec8) -> [f64; 2] {
    let max_abs = |v: &Vec8| v.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    [max_abs(eps1), max_abs(eps2)]
}

/// Any of the estimators, dispatched by `match`.
#[derive(Debug, Clone)]
pub enum AnyEstimator {
    /// TSK with K-FRI (kind `kfri`).
    Kfri(TskEstimator),
    /// TSK without interpolation (kind `tsk`).
    Tsk(TskEstimator),
    /// `d_hat = 0` (kind `none`).
    None,
    /// `d_hat = d_true` (kind `oracle`).
    Oracle,
    /// The disturbance observer (kind `observer`).
    Observer(Observer),
}

impl AnyEstimator {
    /// The estimator `cfg` describes. The whole config is validated (prefix `estimator`)
    /// whatever the kind.
    pub fn new(cfg: &EstimatorConfig) -> Result<Self, ConfigError> {
        cfg.validate("estimator")?;
        Ok(match cfg.kind {
            EstimatorKind::Kfri => AnyEstimator::Kfri(TskEstimator::new(cfg)?),
            EstimatorKind::Tsk => AnyEstimator::Tsk(TskEstimator::new(cfg)?),
            EstimatorKind::None => AnyEstimator::None,
            EstimatorKind::Oracle => AnyEstimator::Oracle,
            EstimatorKind::Observer => AnyEstimator::Observer(Observer::new(cfg.observer_tau_s)),
        })
    }

    /// The estimator of a configuration that already passed [`EstimatorConfig::validate`]
    /// (part of a [`ValidScenario`](crate::scenario::ValidScenario)): nothing is checked again.
    pub(crate) fn from_valid(cfg: &EstimatorConfig) -> Self {
        match cfg.kind {
            EstimatorKind::Kfri => AnyEstimator::Kfri(TskEstimator::grid(cfg, true)),
            EstimatorKind::Tsk => AnyEstimator::Tsk(TskEstimator::grid(cfg, false)),
            EstimatorKind::None => AnyEstimator::None,
            EstimatorKind::Oracle => AnyEstimator::Oracle,
            EstimatorKind::Observer => AnyEstimator::Observer(Observer::new(cfg.observer_tau_s)),
        }
    }

    /// Wraps a TSK estimator (e.g. one built by [`TskEstimator::from_rules`]).
    pub fn from_tsk(est: TskEstimator) -> Self {
        match est.kind() {
            EstimatorKind::Kfri => AnyEstimator::Kfri(est),
            _ => AnyEstimator::Tsk(est),
        }
    }

    /// The kind.
    pub fn kind(&self) -> EstimatorKind {
        match self {
            AnyEstimator::Kfri(_) => EstimatorKind::Kfri,
            AnyEstimator::Tsk(_) => EstimatorKind::Tsk,
            AnyEstimator::None => EstimatorKind::None,
            AnyEstimator::Oracle => EstimatorKind::Oracle,
            AnyEstimator::Observer(_) => EstimatorKind::Observer,
        }
    }

    /// The TSK estimator inside, if the kind is `kfri` or `tsk`.
    pub fn as_tsk(&self) -> Option<&TskEstimator> {
        match self {
            AnyEstimator::Kfri(e) | AnyEstimator::Tsk(e) => Some(e),
            AnyEstimator::None | AnyEstimator::Oracle | AnyEstimator::Observer(_) => None,
        }
    }

    /// The whole rule base as JSON (see [`TskEstimator::rule_base_json`]); `Null` for kinds
    /// `none`, `oracle` and `observer`.
    pub fn rule_base_json(&self) -> serde_json::Value {
        self.as_tsk()
            .map_or(serde_json::Value::Null, TskEstimator::rule_base_json)
    }
}

impl Estimator for AnyEstimator {
    #[inline]
    fn step(&mut self, input: &EstimatorInput) -> Vec8 {
        match self {
            AnyEstimator::Kfri(e) | AnyEstimator::Tsk(e) => e.step(input),
            AnyEstimator::None => Vec8::zeros(),
            AnyEstimator::Oracle => *input.d_true,
            AnyEstimator::Observer(e) => e.step(input),
        }
    }

    fn rule_count(&self) -> usize {
        self.as_tsk().map_or(0, Estimator::rule_count)
    }

    fn rules_added(&self) -> usize {
        self.as_tsk().map_or(0, Estimator::rules_added)
    }

    fn reset(&mut self) {
        match self {
            AnyEstimator::Kfri(e) | AnyEstimator::Tsk(e) => e.reset(),
            AnyEstimator::Observer(e) => e.reset(),
            AnyEstimator::None | AnyEstimator::Oracle => {}
        }
    }
}
