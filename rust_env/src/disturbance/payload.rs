//! A payload mass step at the end effector: at a time drawn per episode a point mass attaches
//! at the tip of link 2 (the arm grasps an object). It acts on the plant only: the plant's
//! bodies change ([`BodyParams::m_tip`], composed exactly into link 2 by
//! [`Plant::new`](crate::plant::Plant::new)), the controller keeps its nominal model and the
//! estimator has to absorb the step.

use serde::{Deserialize, Serialize};

use super::rng::{family_rng, stream, uniform};
use crate::error::{check, ConfigError};
use crate::plant::BodyParams;

/// Upper bound of [`PayloadConfig::mass_kg`], kg.
pub const MAX_PAYLOAD_KG: f64 = 5.0;

/// `disturbance.payload`: the payload's mass `U[mass_kg]` and attach time `U[time_s]`, drawn
/// once per episode.
///
/// The `Default` (used by the `hard` level) is `mass_kg = [0.1, 0.3]`, `time_s = [5, 35]`. The
/// mass range is a fraction of what the arm can hold: the default servos stall at 4.1 N m
/// ([`crate::actuation::ActuationConfig::hexarotor`]), and holding the paper's links (0.35 kg
/// each, 0.2 m) straight out sideways takes `0.35 g (0.1 + 0.3) = 1.4` N m at joint 1, leaving
/// `2.7 N m / (g 0.4 m) = 0.7` kg at the tip at stall; 0.1–0.3 kg is 15–45 % of that, the
/// usual margin between a servo's stall and its continuous rating, and 5–14 % of the vehicle's
/// 2.2 kg. The time range lies after the prescribed time `t_a = 3` s and before the end of the
/// 40-s episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PayloadConfig {
    /// Mass range `[lo, hi]`, kg, `0 <= lo <= hi <= 5`.
    pub mass_kg: [f64; 2],
    /// Attach-time range `[lo, hi]`, s, `0 <= lo <= hi` (finite; a time after the episode's
    /// end never attaches).
    pub time_s: [f64; 2],
}

impl Default for PayloadConfig {
    fn default() -> Self {
        PayloadConfig {
            mass_kg: [0.1, 0.3],
            time_s: [5.0, 35.0],
        }
    }
}

/// The drawn payload of one episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PayloadStep {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Time at which it attaches, s.
    pub time_s: f64,
}

impl PayloadStep {
    /// The bodies once the payload is attached (`m_tip` increased by the mass).
    pub fn attached(&self, before: &BodyParams) -> BodyParams {
        BodyParams {
            m_tip: before.m_tip + self.mass_kg,
            ..*before
        }
    }
}

/// Checks a `[lo, hi]` range within `[min, max]` (`max` may be infinite); the error names
/// the offending end, e.g. `disturbance.payload.mass_kg[1]`.
pub(crate) fn check_range(field: &str, r: [f64; 2], min: f64, max: f64) -> Result<(), ConfigError> {
    let top = if max.is_finite() {
        format!("{max}]")
    } else {
        "inf)".to_string()
    };
    let (lo, hi) = (format!("{field}[0]"), format!("{field}[1]"));
    check::finite(&lo, r[0])?;
    check::finite(&hi, r[1])?;
    if r[0] < min || r[0] > max {
        return Err(ConfigError::out_of_range(
            lo,
            r[0],
            format!("[{min}, {top}"),
        ));
    }
    if r[1] < r[0] || r[1] > max {
        return Err(ConfigError::out_of_range(
            hi,
            r[1],
            format!("[{field}[0] = {}, {top}", r[0]),
        ));
    }
    Ok(())
}

impl PayloadConfig {
    /// Checks ranges; `prefix` is the dotted path (`disturbance.payload`).
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        check_range(
            &format!("{prefix}.mass_kg"),
            self.mass_kg,
            0.0,
            MAX_PAYLOAD_KG,
        )?;
        check_range(&format!("{prefix}.time_s"), self.time_s, 0.0, f64::INFINITY)
    }

    /// The payload of the episode `seed` (its own stream: mass, then time, one word each).
    pub fn draw(&self, seed: u64) -> PayloadStep {
        let mut rng = family_rng(seed, stream::PAYLOAD);
        let mass_kg = uniform(&mut rng, self.mass_kg[0], self.mass_kg[1]);
        let time_s = uniform(&mut rng, self.time_s[0], self.time_s[1]);
        PayloadStep { mass_kg, time_s }
    }
}
