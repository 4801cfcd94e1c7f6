//! The paper's arbitrary-time backstepping law (E13–E17, docs/model.md §5): its gains and
//! timing are the top-level fields of [`ControllerConfig`].

use serde::{Deserialize, Serialize};

use super::{ControllerConfig, LawTerms};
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

/// The default frozen time to go, s: chosen by the sweep recorded in the README.
pub const DEFAULT_S_HOLD: f64 = 0.5;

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
            accel: reference.xi_ddot + eps1 + Vec8::zeros(),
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
                accel: reference.xi_ddot + eps1 + xi_term,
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
