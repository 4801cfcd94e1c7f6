//! Plant-parameter mismatch: the plant's bodies differ from the controller's nominal model.

use serde::{Deserialize, Serialize};

use super::rng::{family_rng, stream, uniform01};
use crate::error::{check, ConfigError};
use crate::plant::BodyParams;

/// Largest allowed relative perturbation (keeps every perturbed parameter positive).
pub const MAX_MISMATCH_REL: f64 = 0.9;

/// Relative perturbation of the plant's body parameters, applied to the *plant* only; the
/// controller keeps the nominal model (docs/model.md §4), so the mismatch becomes part of the
/// lumped disturbance. Each perturbed parameter is `nominal * (1 + r u)` with an independent
/// `u ~ U[-1, 1)` and the `r` of its group. The arm's inertias follow from the perturbed
/// masses and lengths (thin rods); `r_0` and `g` are not perturbed.
///
/// The `Default` (used by [`DisturbanceConfig::randomized`](super::DisturbanceConfig::randomized))
/// is 10% on every group.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MismatchConfig {
    /// Relative range `r` of the masses `m_u`, `m_1`, `m_2` (dimensionless, in `[0, 0.9]`).
    pub mass_rel: f64,
    /// Relative range `r` of each base inertia `i_b[0..3]` (dimensionless, in `[0, 0.9]`).
    pub inertia_rel: f64,
    /// Relative range `r` of the link lengths `l_1`, `l_2` (dimensionless, in `[0, 0.9]`).
    pub length_rel: f64,
}

impl Default for MismatchConfig {
    fn default() -> Self {
        MismatchConfig {
            mass_rel: 0.1,
            inertia_rel: 0.1,
            length_rel: 0.1,
        }
    }
}

/// `r` as used by `perturb`: clamped into `[0, MAX_MISMATCH_REL]`, NaN as 0.
fn sane_rel(r: f64) -> f64 {
    if r.is_nan() {
        0.0
    } else {
        r.clamp(0.0, MAX_MISMATCH_REL)
    }
}

impl MismatchConfig {
    /// Checks every field; `prefix` is the dotted path of this struct (e.g.
    /// `disturbance.mismatch`).
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        for (name, r) in [
            ("mass_rel", self.mass_rel),
            ("inertia_rel", self.inertia_rel),
            ("length_rel", self.length_rel),
        ] {
            check::in_closed(&format!("{prefix}.{name}"), r, 0.0, MAX_MISMATCH_REL)?;
        }
        Ok(())
    }

    /// The plant's perturbed parameters for the episode `seed`. Always draws eight factors in
    /// the order `m_u, m_1, m_2, i_b[0], i_b[1], i_b[2], l_1, l_2`, so one group's `r` never
    /// changes another group's draw; `r = 0` returns the nominal value exactly. An `r` outside
    /// `[0, 0.9]` (which `validate` rejects) is clamped into it.
    pub fn perturb(&self, nominal: &BodyParams, seed: u64) -> BodyParams {
        let mut rng = family_rng(seed, stream::MISMATCH);
        let mut factor = |r: f64| 1.0 + sane_rel(r) * (2.0 * uniform01(&mut rng) - 1.0);
        let mut p = *nominal;
        p.m_u *= factor(self.mass_rel);
        p.m_1 *= factor(self.mass_rel);
        p.m_2 *= factor(self.mass_rel);
        for i in p.i_b.iter_mut() {
            *i *= factor(self.inertia_rel);
        }
        p.l_1 *= factor(self.length_rel);
        p.l_2 *= factor(self.length_rel);
        p
    }
}
