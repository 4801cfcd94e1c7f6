//! Step gusts: pulses of random channels, magnitudes and durations arriving as a Poisson
//! process.

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use super::rng::{family_rng, stream, uniform, uniform01};
use crate::error::{check, ConfigError};
use crate::types::{Vec8, NDOF};

/// Largest allowed [`GustConfig::rate_hz`], 1/s.
pub const MAX_GUST_RATE_HZ: f64 = 100.0;

/// At most this many gusts are drawn per episode (a memory bound for very long or infinite
/// durations); later arrivals are dropped.
pub const MAX_GUSTS: usize = 100_000;

/// Gust disturbance. Gust start times form a Poisson process of rate `rate_hz` on
/// `[0, duration)` of the episode. Each gust, independently:
///
/// - includes each channel independently with probability `channel_prob`;
/// - gives each included channel a magnitude `U[magnitude[i][0], magnitude[i][1]]`, with a
///   random sign (probability 1/2 each) when `random_sign`, else positive;
/// - lasts `D ~ U[duration_s[0], duration_s[1]]`, with raised-cosine edges of length
///   `rise_time_s` (hard steps when 0). See [`Gust::envelope`]: `D` is the width at half
///   magnitude, the plateau is `[start + rise, start + D)` when `rise <= D`, and the gust's
///   impulse is `magnitude * D` whatever the rise time.
///
/// Gusts may overlap; they add. The `Default` (used by
/// [`DisturbanceConfig::randomized`](super::DisturbanceConfig::randomized)) is 0.1 gust/s
/// (about 4 per 40-s episode), each channel with probability 0.5, magnitudes `U[0.2, 1.0]` N
/// on x, y, z and `U[0.04, 0.2]` on the other channels with random sign, durations
/// `U[0.5, 2]` s, rise time 0.1 s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GustConfig {
    /// Mean gust arrival rate, 1/s, in `[0, 100]`. 0 gives no gust.
    pub rate_hz: f64,
    /// Per-channel magnitude range `[lo, hi]`, `0 <= lo <= hi`: N for x, y, z; N m for the
    /// other channels.
    pub magnitude: [[f64; 2]; NDOF],
    /// Probability that a gust acts on a given channel, in `[0, 1]`.
    pub channel_prob: f64,
    /// Whether each channel's magnitude gets a random sign (else always positive).
    #[serde(deserialize_with = "crate::error::strict_bool")]
    pub random_sign: bool,
    /// Duration range `[lo, hi]`, s, with `0 < lo <= hi`: the width at half magnitude.
    pub duration_s: [f64; 2],
    /// Length of the raised-cosine rising and falling edges, s, `>= 0` (0: hard steps).
    pub rise_time_s: f64,
}

impl Default for GustConfig {
    fn default() -> Self {
        GustConfig {
            rate_hz: 0.1,
            magnitude: [
                [0.2, 1.0],
                [0.2, 1.0],
                [0.2, 1.0],
                [0.04, 0.2],
                [0.04, 0.2],
                [0.04, 0.2],
                [0.04, 0.2],
                [0.04, 0.2],
            ],
            channel_prob: 0.5,
            random_sign: true,
            duration_s: [0.5, 2.0],
            rise_time_s: 0.1,
        }
    }
}

/// One drawn gust.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gust {
    /// Start of the rising edge, s.
    pub start_s: f64,
    /// Width at half magnitude, s.
    pub duration_s: f64,
    /// Length of each edge, s (0: hard steps).
    pub rise_time_s: f64,
    /// Plateau value per channel (signed; 0 for channels the gust does not act on): N for
    /// x, y, z; N m for the other channels.
    pub magnitude: [f64; NDOF],
}

/// Smooth unit step: 0 for `x < 0`, `(1 - cos(pi x / rise)) / 2` on `[0, rise)`, 1 after.
#[inline]
fn smooth_step(x: f64, rise: f64) -> f64 {
    if x < 0.0 {
        0.0
    } else if x >= rise {
        1.0
    } else {
        0.5 * (1.0 - (PI * x / rise).cos())
    }
}

impl Gust {
    /// The gust's shape in `[0, 1]` at time `t` (s):
    /// `R(t - start) - R(t - start - duration)` with `R` the raised-cosine step of length
    /// `rise_time_s`. Exactly 1 on `[start + rise, start + duration)`, exactly 0 before
    /// `start` and from `start + duration + rise` on. (If `rise > duration` the two edges
    /// overlap into a bump lower than 1 with the same impulse.)
    #[inline]
    pub fn envelope(&self, t: f64) -> f64 {
        let x = t - self.start_s;
        smooth_step(x, self.rise_time_s) - smooth_step(x - self.duration_s, self.rise_time_s)
    }

    /// Time after which the gust is exactly zero, relative to its start, s.
    #[inline]
    pub fn support_s(&self) -> f64 {
        self.duration_s + self.rise_time_s
    }
}

/// The gusts of one episode, sorted by start time.
#[derive(Debug, Clone, Default)]
pub(crate) struct GustTrain {
    gusts: Vec<Gust>,
    /// Longest support among the gusts, s: a gust that started earlier than `t - max_support`
    /// is over.
    max_support: f64,
}

impl GustTrain {
    pub(crate) fn gusts(&self) -> &[Gust] {
        &self.gusts
    }

    pub(crate) fn is_empty(&self) -> bool {
        self.gusts.is_empty()
    }

    /// Adds the gusts active at `t`: a binary search, then only the gusts started within the
    /// last `max_support` seconds (O(log n + active)).
    #[inline]
    pub(crate) fn add_to(&self, t: f64, out: &mut Vec8) {
        let end = self.gusts.partition_point(|g| g.start_s <= t);
        for g in self.gusts[..end].iter().rev() {
            if t - g.start_s >= self.max_support {
                break;
            }
            let e = g.envelope(t);
            if e != 0.0 {
                for (o, m) in out.iter_mut().zip(g.magnitude.iter()) {
                    *o += e * m;
                }
            }
        }
    }
}

impl GustConfig {
    /// Checks every field; `prefix` is the dotted path of this struct (e.g.
    /// `disturbance.gusts`).
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        check::in_closed(
            &format!("{prefix}.rate_hz"),
            self.rate_hz,
            0.0,
            MAX_GUST_RATE_HZ,
        )?;
        for (i, pair) in self.magnitude.iter().enumerate() {
            check::range_pair(
                &format!("{prefix}.magnitude[{i}]"),
                *pair,
                0.0,
                f64::INFINITY,
            )?;
        }
        check::in_closed(
            &format!("{prefix}.channel_prob"),
            self.channel_prob,
            0.0,
            1.0,
        )?;
        let field = format!("{prefix}.duration_s");
        check::positive(&format!("{field}[0]"), self.duration_s[0])?;
        check::range_pair(&field, self.duration_s, 0.0, f64::INFINITY)?;
        check::non_negative(&format!("{prefix}.rise_time_s"), self.rise_time_s)
    }

    /// Draws the gusts starting in `[0, duration)` (s). Every arrival consumes the same number
    /// of random words, whatever its channels; gusts acting on no channel are dropped.
    pub(crate) fn draw(&self, seed: u64, duration: f64) -> GustTrain {
        let mut train = GustTrain::default();
        if !(self.rate_hz > 0.0 && self.rate_hz.is_finite() && duration > 0.0) {
            return train;
        }
        let mut rng = family_rng(seed, stream::GUSTS);
        let mut t = 0.0;
        for _ in 0..MAX_GUSTS {
            // 1 - u is in (0, 1], so the gap is finite and >= 0.
            t += -(1.0 - uniform01(&mut rng)).ln() / self.rate_hz;
            if t >= duration {
                break;
            }
            let duration_s = uniform(&mut rng, self.duration_s[0], self.duration_s[1]);
            let mut magnitude = [0.0; NDOF];
            for (m, range) in magnitude.iter_mut().zip(self.magnitude.iter()) {
                let on = uniform01(&mut rng) < self.channel_prob;
                let size = uniform(&mut rng, range[0], range[1]);
                // Drawn even without random_sign, to keep the word count per gust fixed.
                let negative = uniform01(&mut rng) < 0.5 && self.random_sign;
                if on {
                    *m = if negative { -size } else { size };
                }
            }
            if magnitude.iter().all(|m| *m == 0.0) {
                continue;
            }
            let gust = Gust {
                start_s: t,
                duration_s,
                rise_time_s: self.rise_time_s,
                magnitude,
            };
            train.max_support = train.max_support.max(gust.support_s());
            train.gusts.push(gust);
        }
        train
    }
}
