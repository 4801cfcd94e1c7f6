//! Sensor noise on the measured state.

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::rng::{family_rng, gaussian_pair, stream};
use crate::error::{check, ConfigError};
use crate::types::{Vec8, NDOF};

/// White Gaussian noise added to the measured `xi` and `xi_dot`, drawn once per control step.
///
/// The `Default` (used by [`DisturbanceConfig::randomized`](super::DisturbanceConfig::randomized))
/// is std 1e-3 (m or rad) on every `xi` channel and 5e-3 (m/s or rad/s) on every `xi_dot`
/// channel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorNoiseConfig {
    /// Per-channel std of the noise on `xi`, `>= 0`: m for x, y, z; rad for the others.
    pub xi_std: [f64; NDOF],
    /// Per-channel std of the noise on `xi_dot`, `>= 0`: m/s for x, y, z; rad/s for the others.
    pub xi_dot_std: [f64; NDOF],
}

impl Default for SensorNoiseConfig {
    fn default() -> Self {
        SensorNoiseConfig {
            xi_std: [1e-3; NDOF],
            xi_dot_std: [5e-3; NDOF],
        }
    }
}

impl SensorNoiseConfig {
    /// Checks every field; `prefix` is the dotted path of this struct (e.g.
    /// `disturbance.sensor_noise`).
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        for (i, s) in self.xi_std.iter().enumerate() {
            check::non_negative(&format!("{prefix}.xi_std[{i}]"), *s)?;
        }
        for (i, s) in self.xi_dot_std.iter().enumerate() {
            check::non_negative(&format!("{prefix}.xi_dot_std[{i}]"), *s)?;
        }
        Ok(())
    }
}

/// The sensor-noise generator of one episode: owns its ChaCha8 stream (seeded from the
/// episode seed, its own stream id), so the sequence of samples is a pure function of the
/// seed. Cloning forks the generator at its current position.
#[derive(Debug, Clone)]
pub struct SensorNoise {
    rng: ChaCha8Rng,
    xi_std: [f64; NDOF],
    xi_dot_std: [f64; NDOF],
}

impl SensorNoise {
    /// A generator for the episode `seed`.
    pub fn new(config: &SensorNoiseConfig, seed: u64) -> Self {
        SensorNoise {
            rng: family_rng(seed, stream::SENSOR),
            xi_std: config.xi_std,
            xi_dot_std: config.xi_dot_std,
        }
    }

    /// The next noise sample `(n_xi, n_xi_dot)` to add to the measured `xi` (m, rad) and
    /// `xi_dot` (m/s, rad/s). Always draws 16 deviates, whatever the stds.
    pub fn sample(&mut self) -> (Vec8, Vec8) {
        let mut n_xi = Vec8::zeros();
        let mut n_xi_dot = Vec8::zeros();
        for ch in 0..NDOF {
            let (a, b) = gaussian_pair(&mut self.rng);
            n_xi[ch] = a * self.xi_std[ch];
            n_xi_dot[ch] = b * self.xi_dot_std[ch];
        }
        (n_xi, n_xi_dot)
    }
}
