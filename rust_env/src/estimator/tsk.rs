//! The TSK estimator (E10–E12) with its adaptive law (E18) and, for kind `kfri`, K-closest
//! fuzzy rule interpolation (E5–E9).

use serde::{Deserialize, Serialize};

use super::kfri::{self, Closest};
use super::rule_base::{to_public, to_stored, RuleBase};
use super::{
    join, validate_common, Estimator, EstimatorConfig, EstimatorInput, EstimatorKind, Triangle,
};
use crate::error::ConfigError;
use crate::types::{Vec8, NDOF};

/// One TSK rule: "if `sigma_1` is `sigma1` and `sigma_2` is `sigma2` then
/// `f_i = a_i1 sigma_1 + a_i2 sigma_2 + a_i0`" for each channel `i` (E4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rule {
    /// Antecedent fuzzy set of `sigma_1` (m or rad).
    pub sigma1: Triangle,
    /// Antecedent fuzzy set of `sigma_2` (m/s or rad/s).
    pub sigma2: Triangle,
    /// Consequent parameters: `params[i] = [a_i1, a_i2, a_i0]` for channel `i = 0..8`, in the
    /// order of `X = [sigma_1, sigma_2, 1]`. `f_i` is a generalised force (N for channels 0–2,
    /// N m for 3–7), so `a_i0` has those units and `a_i1`, `a_i2` those units per unit of input.
    pub params: [[f64; 3]; NDOF],
}

/// The TSK fuzzy disturbance estimator, with (kind `kfri`) or without (kind `tsk`, the paper's
/// reference) K-closest fuzzy rule interpolation. docs/model.md §6.
///
/// A step costs what the rules that fire cost (a grid index finds them); the scan over the
/// whole base for the K closest rules runs only on unmatched observations. Matched steps do
/// not allocate once the scratch buffers have grown.
#[derive(Debug, Clone)]
pub struct TskEstimator {
    interpolate: bool,
    k: usize,
    mu_max: f64,
    max_rules: usize,
    gamma: [f64; NDOF],
    base: RuleBase,
    initial: RuleBase,
    /// Scratch: the firing rules of this step, `(index, W_l)`, ascending index.
    active: Vec<(usize, f64)>,
    /// Scratch for the K-closest selection.
    closest: Closest,
}

impl TskEstimator {
    /// The estimator of `cfg` on the grid rule base `sigma1_sets x sigma2_sets` (rule index
    /// `i1 * sigma2_sets.len() + i2`), all consequent parameters 0.
    ///
    /// Errors: any [`EstimatorConfig::validate`] error (prefix `estimator`), or a kind other
    /// than `kfri`/`tsk` (field `estimator.kind`).
    pub fn new(cfg: &EstimatorConfig) -> Result<Self, ConfigError> {
        cfg.validate("estimator")?;
        let interpolate = Self::interpolates(cfg)?;
        Ok(Self::grid(cfg, interpolate))
    }

    /// The grid estimator of an already validated `cfg` (no checks).
    pub(crate) fn grid(cfg: &EstimatorConfig, interpolate: bool) -> Self {
        let rules = cfg.sigma1_sets.iter().flat_map(|&t1| {
            cfg.sigma2_sets.iter().map(move |&t2| Rule {
                sigma1: t1,
                sigma2: t2,
                params: [[0.0; 3]; NDOF],
            })
        });
        Self::assemble(cfg, rules.collect(), interpolate)
    }

    /// The estimator of `cfg` on an explicit initial rule base (for tests and for restarting
    /// from a saved base). `cfg.sigma1_sets` and `cfg.sigma2_sets` are ignored; `k` and
    /// `max_rules` are checked against `rules.len()` instead of the grid size. [`reset`]
    /// restores exactly these rules.
    ///
    /// Errors (prefix `estimator`): an empty `rules` (`estimator.rules`), an invalid triangle
    /// (`estimator.rules[l].sigma1`/`.sigma2`), a non-finite parameter
    /// (`estimator.rules[l].params`), a kind other than `kfri`/`tsk` (`estimator.kind`), and
    /// the checks of `k`, `mu_max`, `max_rules` and `gamma` of [`EstimatorConfig::validate`].
    ///
    /// [`reset`]: Estimator::reset
    pub fn from_rules(cfg: &EstimatorConfig, rules: Vec<Rule>) -> Result<Self, ConfigError> {
        let prefix = "estimator";
        let field = join(prefix, "rules");
        if rules.is_empty() {
            return Err(ConfigError::invalid(field, "needs at least one rule"));
        }
        for (l, r) in rules.iter().enumerate() {
            for (name, t) in [("sigma1", &r.sigma1), ("sigma2", &r.sigma2)] {
                if !t.is_valid() {
                    return Err(ConfigError::invalid(
                        format!("{field}[{l}].{name}"),
                        format!(
                            "triangle (a, b, c) = ({}, {}, {}) must be finite with a <= b <= c and a < c",
                            t.a, t.b, t.c
                        ),
                    ));
                }
            }
            if !r.params.iter().flatten().all(|v| v.is_finite()) {
                return Err(ConfigError::invalid(
                    format!("{field}[{l}].params"),
                    "every consequent parameter must be finite",
                ));
            }
        }
        validate_common(cfg, prefix, rules.len())?;
        Self::build(cfg, rules)
    }

    fn build(cfg: &EstimatorConfig, rules: Vec<Rule>) -> Result<Self, ConfigError> {
        let interpolate = Self::interpolates(cfg)?;
        Ok(Self::assemble(cfg, rules, interpolate))
    }

    fn interpolates(cfg: &EstimatorConfig) -> Result<bool, ConfigError> {
        match cfg.kind {
            EstimatorKind::Kfri => Ok(true),
            EstimatorKind::Tsk => Ok(false),
            EstimatorKind::None | EstimatorKind::Oracle | EstimatorKind::Observer => {
                Err(ConfigError::invalid(
                    "estimator.kind",
                    format!(
                        "a TSK estimator needs kind \"kfri\" or \"tsk\", not \"{}\"",
                        cfg.kind.as_str()
                    ),
                ))
            }
        }
    }

    fn assemble(cfg: &EstimatorConfig, rules: Vec<Rule>, interpolate: bool) -> Self {
        let base = RuleBase::new(
            rules
                .into_iter()
                .map(|r| ([r.sigma1, r.sigma2], to_stored(&r.params))),
        );
        TskEstimator {
            interpolate,
            k: cfg.k,
            mu_max: cfg.mu_max,
            max_rules: cfg.max_rules,
            gamma: cfg.gamma,
            initial: base.clone(),
            base,
            active: Vec::with_capacity(64),
            closest: Closest::default(),
        }
    }

    /// `kfri` if this estimator interpolates rules, else `tsk`.
    pub fn kind(&self) -> EstimatorKind {
        if self.interpolate {
            EstimatorKind::Kfri
        } else {
            EstimatorKind::Tsk
        }
    }

    /// Number of rules in the initial base (what [`Estimator::reset`] restores).
    pub fn initial_rule_count(&self) -> usize {
        self.initial.len()
    }

    /// The rule with index `l`, or `None` if there is no such rule.
    pub fn rule(&self, l: usize) -> Option<Rule> {
        let t = self.base.antecedents.get(l)?;
        let p = self.base.params.get(l)?;
        Some(Rule {
            sigma1: t[0],
            sigma2: t[1],
            params: to_public(p),
        })
    }

    /// All rules, in index order.
    pub fn rules(&self) -> impl Iterator<Item = Rule> + '_ {
        self.base
            .antecedents
            .iter()
            .zip(&self.base.params)
            .map(|(t, p)| Rule {
                sigma1: t[0],
                sigma2: t[1],
                params: to_public(p),
            })
    }

    /// Whether the observation `(sigma1, sigma2)` is matched: some rule has both antecedent
    /// memberships `> mu_max`. Does not change the estimator.
    pub fn is_matched(&self, sigma1: f64, sigma2: f64) -> bool {
        let mut matched = false;
        let mu_max = self.mu_max;
        self.base.for_each_firing(sigma1, sigma2, |_, m1, m2| {
            matched |= m1 > mu_max && m2 > mu_max;
        });
        matched
    }

    /// The K closest rules to the observation `(sigma1, sigma2)` as `(index, beta)` pairs,
    /// best first: largest rule similarity `beta_l = min_j S_lj` (E5–E7), ties broken by the
    /// lower index. Does not change the estimator (allocates; not for the hot path).
    pub fn k_closest(&self, sigma1: f64, sigma2: f64) -> Vec<(usize, f64)> {
        let mut c = Closest::default();
        c.select(&self.base, [sigma1, sigma2], self.k);
        c.best().to_vec()
    }

    /// The whole rule base as JSON: kind, counts, the coefficient order and, per rule, its
    /// index, antecedents and parameters. Non-finite parameters appear as `null`.
    pub fn rule_base_json(&self) -> serde_json::Value {
        let rules: Vec<serde_json::Value> = self
            .rules()
            .enumerate()
            .map(|(l, r)| {
                serde_json::json!({
                    "index": l,
                    "sigma1": r.sigma1,
                    "sigma2": r.sigma2,
                    "params": r.params,
                })
            })
            .collect();
        serde_json::json!({
            "kind": self.kind().as_str(),
            "rule_count": self.base.len(),
            "initial_rule_count": self.initial.len(),
            "rules_added": self.rules_added(),
            "max_rules": self.max_rules,
            "k": self.k,
            "mu_max": self.mu_max,
            "coefficients": ["sigma1", "sigma2", "1"],
            "rules": rules,
        })
    }

    /// Fills `self.active` with the firing rules at `x` and says whether `x` is matched.
    #[inline]
    fn collect_active(&mut self, s1: f64, s2: f64) -> bool {
        let mu_max = self.mu_max;
        let mut matched = false;
        let active = &mut self.active;
        active.clear();
        self.base.for_each_firing(s1, s2, |l, m1, m2| {
            let w = m1 * m2;
            if w > 0.0 {
                active.push((l, w));
            }
            matched |= m1 > mu_max && m2 > mu_max;
        });
        matched
    }

    /// Interpolates a rule at `b` from the K closest rules already selected in
    /// `self.closest` and appends it; returns false (adding nothing) if its triangles are not
    /// finite (an observation near the end of the f64 range).
    fn add_interpolated_rule(&mut self, b: [f64; 2]) -> bool {
        let (tri, params) = kfri::interpolate(&self.base, self.closest.best(), b);
        if !tri.iter().all(|t| t.a.is_finite() && t.c.is_finite()) {
            return false;
        }
        let l = self.base.len();
        self.base.push(tri, params);
        let w = tri[0].membership(b[0]) * tri[1].membership(b[1]);
        if w > 0.0 {
            self.active.push((l, w));
        }
        true
    }
}

#[inline]
fn all_finite(v: &Vec8) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl Estimator for TskEstimator {
    /// One control step (docs/model.md §3, §6): fuzzify; if unmatched (kind `kfri`) interpolate a
    /// rule, or, with a full base, fall back to the K-closest consequent; advance the
    /// parameters of the firing rules by one forward-Euler step of E18; form `d_hat` (E12)
    /// from the updated parameters.
    ///
    /// If any of `eps1`, `eps2`, `minv_delta`, `gamma_scale`, `dt` is not finite the base is
    /// left untouched and the estimate is 0 (a non-finite state ends the episode anyway; this
    /// keeps the base from being poisoned).
    fn step(&mut self, input: &EstimatorInput) -> Vec8 {
        if !(all_finite(input.eps1)
            && all_finite(input.eps2)
            && all_finite(input.minv_delta)
            && input.gamma_scale.is_finite()
            && input.dt.is_finite())
        {
            return Vec8::zeros();
        }
        // Finite here, so a plain comparison is the maximum (cheaper than f64::max).
        let max_abs = |v: &Vec8| {
            v.iter()
                .fold(0.0_f64, |m, x| if x.abs() > m { x.abs() } else { m })
        };
        let (s1, s2) = (max_abs(input.eps1), max_abs(input.eps2));
        let x = [s1, s2, 1.0];

        let matched = self.collect_active(s1, s2);
        let mut fallback = false;
        if self.interpolate && !matched {
            self.closest.select(&self.base, [s1, s2], self.k);
            let added = self.base.len() < self.max_rules && self.add_interpolated_rule([s1, s2]);
            fallback = !added;
        }

        // Adaptive law (E18), forward Euler, then E12 from the updated parameters.
        let mut d = [0.0; NDOF];
        let sum_w: f64 = self.active.iter().map(|&(_, w)| w).sum();
        if sum_w > 0.0 {
            let mut g = [0.0; NDOF];
            for (i, gi) in g.iter_mut().enumerate() {
                *gi = -self.gamma[i] * input.gamma_scale * input.minv_delta[i] * input.dt;
            }
            for &(l, w) in &self.active {
                let zeta = w / sum_w;
                let [p1, p2, p0] = &mut self.base.params[l];
                // a_lik += dt * (-Gamma_i gamma_scale z_i X_k zeta_l), then
                // d_hat_i += zeta_l (a_li1 sigma_1 + a_li2 sigma_2 + a_li0).
                for i in 0..NDOF {
                    let c = g[i] * zeta;
                    p1[i] += c * x[0];
                    p2[i] += c * x[1];
                    p0[i] += c * x[2];
                    d[i] += zeta * (p1[i] * x[0] + p2[i] * x[1] + p0[i] * x[2]);
                }
            }
        }
        if fallback {
            return kfri::weighted_consequent(&self.base, self.closest.best(), x);
        }
        Vec8::from(d)
    }

    fn rule_count(&self) -> usize {
        self.base.len()
    }

    fn rules_added(&self) -> usize {
        self.base.len().saturating_sub(self.initial.len())
    }

    fn reset(&mut self) {
        self.base.clone_from(&self.initial);
        self.active.clear();
    }
}
