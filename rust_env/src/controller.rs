//! Arbitrary-time backstepping controller (E13–E17, docs/model.md §5).

use serde::{Deserialize, Serialize};

use crate::error::{check, ConfigError};
use crate::plant::Dynamics;
use crate::reference::RefSample;
use crate::types::Vec8;

/// What the controller does once `t >= t_a`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PostTa {
    /// As printed: `eps2d = 0`, `delta = eps2`, `Xi = 0`. The error then obeys an undamped
    /// oscillator driven by the estimation error (docs/model.md §5).
    Literal,
    /// Keep E14/E17 with the time to go frozen at `s = s_hold`.
    Hold,
}

impl PostTa {
    /// Every mode, the default first.
    pub const ALL: [PostTa; 2] = [PostTa::Hold, PostTa::Literal];

    /// The lowercase name used in configs: `hold`, `literal`.
    pub fn as_str(&self) -> &'static str {
        match self {
            PostTa::Hold => "hold",
            PostTa::Literal => "literal",
        }
    }
}

/// Gains and timing of the arbitrary-time law. `Default` is the paper's scenario with the
/// departures of docs/model.md §5 (`t_floor`, `post_ta = hold`, `s_hold` chosen by the sweep in
/// the README).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// `rho_1` of E14/E17 (virtual-control gain), `> 0`. The paper's analysis takes
    /// `rho_1 >= 1`; smaller values run (the gains action reaches `0.3 rho_1` on the suite).
    pub rho_1: f64,
    /// `rho_2` of E17 (`delta` gain), `> 0`; as `rho_1`, the paper's analysis takes `>= 1`.
    pub rho_2: f64,
    /// Initial time `t_0`, s.
    pub t_0: f64,
    /// The arbitrary convergence time `t_a > t_0`, s.
    pub t_a: f64,
    /// Floor on the time to go `s = max(t_a - t, t_floor)`, s. Without it the gains `rho/s`
    /// exceed what a 1-ms sampled loop can hold in the last milliseconds.
    pub t_floor: f64,
    /// Behaviour after `t_a`.
    pub post_ta: PostTa,
    /// Frozen time to go after `t_a` in `hold` mode, s (must be `>= t_floor`).
    pub s_hold: f64,
}

/// The default frozen time to go, s: chosen by the sweep recorded in the README.
pub const DEFAULT_S_HOLD: f64 = 0.5;

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            rho_1: 3.5,
            rho_2: 3.0,
            t_0: 0.0,
            t_a: 3.0,
            t_floor: 0.01,
            post_ta: PostTa::Hold,
            s_hold: DEFAULT_S_HOLD,
        }
    }
}

impl ControllerConfig {
    /// Checks ranges; `prefix` is the dotted path in the scenario.
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        check::positive(&format!("{prefix}.rho_1"), self.rho_1)?;
        check::positive(&format!("{prefix}.rho_2"), self.rho_2)?;
        check::finite(&format!("{prefix}.t_0"), self.t_0)?;
        check::finite(&format!("{prefix}.t_a"), self.t_a)?;
        if self.t_a <= self.t_0 {
            return Err(ConfigError::out_of_range(
                format!("{prefix}.t_a"),
                self.t_a,
                format!("(t_0 = {}, inf)", self.t_0),
            ));
        }
        check::positive(&format!("{prefix}.t_floor"), self.t_floor)?;
        check::finite(&format!("{prefix}.s_hold"), self.s_hold)?;
        if self.s_hold < self.t_floor {
            return Err(ConfigError::out_of_range(
                format!("{prefix}.s_hold"),
                self.s_hold,
                format!("[t_floor = {}, inf)", self.t_floor),
            ));
        }
        Ok(())
    }

    /// The time to go `s` used at time `t`, or `None` for the literal law after `t_a`.
    pub fn time_to_go(&self, t: f64) -> Option<f64> {
        if t < self.t_a {
            Some((self.t_a - t).max(self.t_floor))
        } else {
            match self.post_ta {
                PostTa::Literal => None,
                PostTa::Hold => Some(self.s_hold),
            }
        }
    }
}

/// Errors and the virtual-control terms of one control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawTerms {
    /// `eps1 = xi_d - xi`.
    pub eps1: Vec8,
    /// `eps2 = xi_d_dot - xi_dot`.
    pub eps2: Vec8,
    /// `delta = eps2 - eps2d`.
    pub delta: Vec8,
    /// `Xi` of E17.
    pub xi_term: Vec8,
}

/// E14 and E17 for gains `rho_1`, `rho_2` at time `t`, from the measured state.
pub fn law_terms(
    cfg: &ControllerConfig,
    t: f64,
    rho_1: f64,
    rho_2: f64,
    reference: &RefSample,
    xi: &Vec8,
    xi_dot: &Vec8,
) -> LawTerms {
    let eps1 = reference.xi - xi;
    let eps2 = reference.xi_dot - xi_dot;
    match cfg.time_to_go(t) {
        None => LawTerms {
            eps1,
            eps2,
            delta: eps2,
            xi_term: Vec8::zeros(),
        },
        Some(s) => {
            let inv_s = 1.0 / s;
            let exp_m1 = eps1.map(|e| (-e).exp());
            // 1 - exp(-eps1), elementwise; exp_m1() keeps precision for small errors.
            let one_minus = eps1.map(|e| -(-e).exp_m1());
            let eps2d = one_minus * (-rho_1 * inv_s);
            let delta = eps2 - eps2d;
            let xi_term = exp_m1.component_mul(&eps2) * (rho_1 * inv_s)
                + one_minus * (rho_1 * inv_s * inv_s)
                + delta.map(|d| -(-d).exp_m1()) * (rho_2 * inv_s);
            LawTerms {
                eps1,
                eps2,
                delta,
                xi_term,
            }
        }
    }
}

/// E16: `tau = h + G + M (xi_d_ddot + eps1) - d_hat + M Xi` (plus an additive residual).
pub fn control(
    dynamics: &Dynamics,
    reference: &RefSample,
    terms: &LawTerms,
    d_hat: &Vec8,
    residual: &Vec8,
) -> Vec8 {
    dynamics.h + dynamics.g + dynamics.m * (reference.xi_ddot + terms.eps1 + terms.xi_term) - d_hat
        + residual
}

/// Per-step overrides: the hooks the Gymnasium environments drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Overrides {
    /// `rho_1` used this step.
    pub rho_1: f64,
    /// `rho_2` used this step.
    pub rho_2: f64,
    /// Multiplies every adaptive gain `Gamma_i` this step.
    pub gamma_scale: f64,
    /// Additive generalised force on top of E16 (N, and N m for the angular channels).
    pub residual: Vec8,
}

impl Overrides {
    /// The scenario's nominal gains and no residual: the paper's controller.
    pub fn nominal(cfg: &ControllerConfig) -> Self {
        Overrides {
            rho_1: cfg.rho_1,
            rho_2: cfg.rho_2,
            gamma_scale: 1.0,
            residual: Vec8::zeros(),
        }
    }

    /// Checks the overrides (they come from an agent): positive finite gains, finite residual.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check::positive("overrides.rho_1", self.rho_1)?;
        check::positive("overrides.rho_2", self.rho_2)?;
        check::positive("overrides.gamma_scale", self.gamma_scale)?;
        for (k, v) in self.residual.iter().enumerate() {
            check::finite(&format!("overrides.residual[{k}]"), *v)?;
        }
        Ok(())
    }
}
