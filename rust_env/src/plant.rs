//! The aerial manipulator: bodies, `M(xi)`, `C(xi, xi_dot) xi_dot`, `G(xi)`, energy and RK4
//! (MODEL.md §1–3).

use serde::{Deserialize, Serialize};

use crate::error::{check, ConfigError};

/// Rigid-body parameters of the base and the two-link arm. The `Default` is the paper's
/// scenario (MODEL.md §2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BodyParams {
    /// Base (quadrotor) mass, kg.
    pub m_u: f64,
    /// Base principal inertia about its CoM in body axes `[Ixx, Iyy, Izz]`, kg m^2.
    pub i_b: [f64; 3],
    /// Link 1 mass, kg.
    pub m_1: f64,
    /// Link 2 mass, kg.
    pub m_2: f64,
    /// Link 1 length, m (uniform thin rod).
    pub l_1: f64,
    /// Link 2 length, m (uniform thin rod).
    pub l_2: f64,
    /// Arm attachment point in body axes, m.
    pub r_0: [f64; 3],
    /// Gravitational acceleration, m/s^2 (acts along `-z`).
    pub g: f64,
}

impl Default for BodyParams {
    fn default() -> Self {
        BodyParams {
            m_u: 1.5,
            i_b: [0.01, 0.02, 0.03],
            m_1: 0.35,
            m_2: 0.35,
            l_1: 0.2,
            l_2: 0.2,
            r_0: [0.0, 0.0, -0.05],
            g: 9.8,
        }
    }
}

impl BodyParams {
    /// Checks every field; `prefix` is the dotted path of this struct in the scenario.
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        check::positive(&format!("{prefix}.m_u"), self.m_u)?;
        for (k, v) in self.i_b.iter().enumerate() {
            check::positive(&format!("{prefix}.i_b[{k}]"), *v)?;
        }
        check::positive(&format!("{prefix}.m_1"), self.m_1)?;
        check::positive(&format!("{prefix}.m_2"), self.m_2)?;
        check::positive(&format!("{prefix}.l_1"), self.l_1)?;
        check::positive(&format!("{prefix}.l_2"), self.l_2)?;
        for (k, v) in self.r_0.iter().enumerate() {
            check::finite(&format!("{prefix}.r_0[{k}]"), *v)?;
        }
        check::non_negative(&format!("{prefix}.g"), self.g)
    }
}
