//! Multi-sine family: per channel, a few sines of random amplitude, frequency and phase.

use std::f64::consts::TAU;

use serde::{Deserialize, Serialize};

use super::rng::{family_rng, stream, uniform, uniform01};
use crate::error::{check, ConfigError};
use crate::types::NDOF;

/// Largest allowed [`MultiSineConfig::n_components`].
pub const MAX_SINE_COMPONENTS: usize = 16;

/// Multi-sine disturbance: on every channel `i`,
/// `d_i(t) = sum_k a_ik sin(2 pi f_ik t + p_ik)`, `k = 1..n_components`, with
/// `a_ik ~ U[amplitude[i][0], amplitude[i][1]]`, `f_ik ~ U[freq_hz[0], freq_hz[1]]` and
/// `p_ik ~ U[0, 2 pi)`, drawn once per episode from the episode seed.
///
/// The draw is prefix-stable: [`MAX_SINE_COMPONENTS`] components are always drawn per channel
/// and the first `n_components` kept, so raising `n_components` adds sines without changing
/// the existing ones, and a channel's range never changes another channel's draw.
///
/// The `Default` (used by [`DisturbanceConfig::randomized`](super::DisturbanceConfig::randomized))
/// is 2 components per channel, amplitudes `U[0, 0.5]` N on x, y, z and `U[0, 0.1]` on the
/// five angular/joint channels, frequencies `U[0.05, 0.5]` Hz. At most 1 N and 0.2 in total
/// per channel: the order of the paper's disturbance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MultiSineConfig {
    /// Sines per channel, in `[1, 16]`.
    pub n_components: usize,
    /// Per-channel amplitude range `[lo, hi]` with `0 <= lo <= hi`: N for x, y, z; the
    /// generalised-force unit of the channel (N m) for phi, theta, psi, q1, q2.
    pub amplitude: [[f64; 2]; NDOF],
    /// Frequency range `[lo, hi]`, Hz, with `0 < lo <= hi`, shared by all channels.
    pub freq_hz: [f64; 2],
}

impl Default for MultiSineConfig {
    fn default() -> Self {
        MultiSineConfig {
            n_components: 2,
            amplitude: [
                [0.0, 0.5],
                [0.0, 0.5],
                [0.0, 0.5],
                [0.0, 0.1],
                [0.0, 0.1],
                [0.0, 0.1],
                [0.0, 0.1],
                [0.0, 0.1],
            ],
            freq_hz: [0.05, 0.5],
        }
    }
}

/// One drawn sine `amplitude sin(2 pi freq_hz t + phase)` on one channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SineComponent {
    /// Channel index, `0..8`, in the order `[x, y, z, phi, theta, psi, q1, q2]`.
    pub channel: usize,
    /// Amplitude, N (x, y, z) or N m (other channels).
    pub amplitude: f64,
    /// Frequency, Hz.
    pub freq_hz: f64,
    /// Phase, rad, in `[0, 2 pi)`.
    pub phase: f64,
    /// `2 pi freq_hz`, rad/s (cached for the hot path).
    pub(crate) omega: f64,
}

impl SineComponent {
    /// The component's value at time `t` (s).
    #[inline]
    pub fn eval(&self, t: f64) -> f64 {
        self.amplitude * (self.omega * t + self.phase).sin()
    }
}

impl MultiSineConfig {
    /// Checks every field; `prefix` is the dotted path of this struct (e.g.
    /// `disturbance.multisine`).
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        if !(1..=MAX_SINE_COMPONENTS).contains(&self.n_components) {
            return Err(ConfigError::out_of_range(
                format!("{prefix}.n_components"),
                self.n_components as f64,
                format!("[1, {MAX_SINE_COMPONENTS}]"),
            ));
        }
        for (i, pair) in self.amplitude.iter().enumerate() {
            check::range_pair(
                &format!("{prefix}.amplitude[{i}]"),
                *pair,
                0.0,
                f64::INFINITY,
            )?;
        }
        let field = format!("{prefix}.freq_hz");
        check::positive(&format!("{field}[0]"), self.freq_hz[0])?;
        check::range_pair(&field, self.freq_hz, 0.0, f64::INFINITY)
    }

    /// Draws the episode's components. Components of zero amplitude are dropped.
    pub(crate) fn draw(&self, seed: u64) -> Vec<SineComponent> {
        let mut rng = family_rng(seed, stream::MULTISINE);
        let n = self.n_components.min(MAX_SINE_COMPONENTS);
        let mut out = Vec::with_capacity(n * NDOF);
        for (channel, range) in self.amplitude.iter().enumerate() {
            for k in 0..MAX_SINE_COMPONENTS {
                let amplitude = uniform(&mut rng, range[0], range[1]);
                let freq_hz = uniform(&mut rng, self.freq_hz[0], self.freq_hz[1]);
                let phase = TAU * uniform01(&mut rng);
                if k < n && amplitude != 0.0 {
                    out.push(SineComponent {
                        channel,
                        amplitude,
                        freq_hz,
                        phase,
                        omega: TAU * freq_hz,
                    });
                }
            }
        }
        out
    }
}
