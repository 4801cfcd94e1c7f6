//! Multi-sine family: per channel, a few sines of random amplitude, frequency and phase.

use std::f64::consts::TAU;

use serde::{Deserialize, Serialize};

use super::rng::{family_rng, stream, uniform, uniform01};
use crate::error::{check, ConfigError};
use crate::types::{Vec8, NDOF};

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

/// Physics steps between exact evaluations of a [`SineGrid`]'s phasors.
pub const SINE_ANCHOR_STEPS: u64 = 256;

/// Bound on `|SineGrid - exact|` per unit amplitude (the exact value being
/// [`SineComponent::eval`] at the same time), tested over whole episodes.
pub const SINE_GRID_TOLERANCE: f64 = 1e-12;

/// One component on the grid: its sine and the phasor rotation by half a step.
#[derive(Debug, Clone, Copy)]
struct GridSine {
    sine: SineComponent,
    /// `(sin, cos)` of `omega dt / 2`.
    half: (f64, f64),
    /// `(sin, cos)` of the phase at `t_n` and at `t_n + dt`.
    now: (f64, f64),
    end: (f64, f64),
}

/// The multi-sine sum along a simulation's physics-step grid `t_n = n dt`, at the times one
/// RK4 step needs: `t_n`, `t_n + dt/2` and `t_n + dt`.
///
/// Why: evaluating `sin` for every component at every distinct stage time was the largest
/// extra cost of a randomised physics step (about 35 `sin` calls, 3.7 k of its 28.3 k
/// instructions). Here each component's phasor `(sin, cos)` is rotated by the exact
/// constant `(sin, cos)(omega dt / 2)` twice per step, and re-evaluated exactly with
/// `sin_cos` every [`SINE_ANCHOR_STEPS`] steps so that the rounding of the rotations cannot
/// accumulate: the values differ from [`SineComponent::eval`] by at most
/// [`SINE_GRID_TOLERANCE`] per unit amplitude (about 1e-14 in practice). The cost is that
/// the simulated `d_ext` is no longer bit-identical to
/// [`ExternalDisturbance::eval`](super::ExternalDisturbance::eval) at the same time; it is
/// still a pure function of the step index (the grid only ever moves `n -> n + 1` from an
/// exact anchor), so a seed replays bit for bit, in any chunking of the steps, and it needs
/// no `libm` between anchors.
#[derive(Debug, Clone, Default)]
pub struct SineGrid {
    sines: Vec<GridSine>,
    dt: f64,
    step: u64,
    /// The sums per channel at `t_n`, `t_n + dt/2`, `t_n + dt`.
    sums: [Vec8; 3],
}

impl SineGrid {
    /// The grid of `components` with step `dt`, at step 0.
    pub fn new(components: &[SineComponent], dt: f64) -> Self {
        let sines = components
            .iter()
            .map(|&sine| GridSine {
                sine,
                half: (0.5 * dt * sine.omega).sin_cos(),
                now: (0.0, 1.0),
                end: (0.0, 1.0),
            })
            .collect();
        let mut grid = SineGrid {
            sines,
            dt,
            step: 0,
            sums: [Vec8::zeros(); 3],
        };
        grid.fill(true);
        grid
    }

    /// Whether there is no component (the sums are zero).
    pub fn is_empty(&self) -> bool {
        self.sines.is_empty()
    }

    /// The step `n` the grid is at.
    pub fn step(&self) -> u64 {
        self.step
    }

    /// Moves to the next step.
    pub fn advance(&mut self) {
        self.step += 1;
        if !self.sines.is_empty() {
            self.fill(self.step.is_multiple_of(SINE_ANCHOR_STEPS));
        }
    }

    /// The sum at `t`: the grid's value when `t` is one of the current step's times
    /// (`n dt`, `n dt + dt / 2`, `n dt + dt`, computed as the simulation and RK4 compute
    /// them), otherwise the exact sum.
    #[inline]
    pub fn sum_at(&self, t: f64) -> Vec8 {
        let t_n = self.step as f64 * self.dt;
        if t == t_n {
            self.sums[0]
        } else if t == t_n + 0.5 * self.dt {
            self.sums[1]
        } else if t == t_n + self.dt {
            self.sums[2]
        } else {
            let mut d = Vec8::zeros();
            for s in &self.sines {
                d[s.sine.channel] += s.sine.eval(t);
            }
            d
        }
    }

    /// The phasors and sums of the current step: `now` exactly at an anchor, else the last
    /// step's `end`; then two half-step rotations.
    fn fill(&mut self, anchor: bool) {
        let t_n = self.step as f64 * self.dt;
        let mut sums = [Vec8::zeros(); 3];
        for s in &mut self.sines {
            let SineComponent {
                channel,
                amplitude,
                omega,
                phase,
                ..
            } = s.sine;
            s.now = if anchor {
                (omega * t_n + phase).sin_cos()
            } else {
                s.end
            };
            let mid = rotate(s.now, s.half);
            s.end = rotate(mid, s.half);
            sums[0][channel] += amplitude * s.now.0;
            sums[1][channel] += amplitude * mid.0;
            sums[2][channel] += amplitude * s.end.0;
        }
        self.sums = sums;
    }
}

/// The phasor `(sin a, cos a)` rotated by `(sin b, cos b)`: `(sin, cos)(a + b)`.
#[inline]
fn rotate((s, c): (f64, f64), (sb, cb): (f64, f64)) -> (f64, f64) {
    (s * cb + c * sb, c * cb - s * sb)
}
