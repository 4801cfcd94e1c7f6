//! Sensing between the plant and the controller: white measurement noise, latency and a
//! constant bias (`scenario.sensing`).
//!
//! At every control update the sensor takes a measurement of the true state plus the white
//! noise of [`SensorNoiseConfig`] (`sensing.noise`, drawn at measurement time from its own
//! seeded stream), stores it, and hands the controller and the estimator the measurement
//! taken `latency_s` ago, plus the bias.
//! Latency is exact to the control period: it must be a whole number `k` of control periods
//! (`sim.dt * sim.control_divisor`), and the measurements are kept in a ring buffer of
//! `k + 1` states. Before `latency_s` has elapsed the sensor reports its first measurement
//! (the state at `t = 0`), as if the vehicle had been holding it.
//!
//! `latency_s = 0` with zero bias and no noise (the `Default`) is the ideal sensor: the
//! simulation then takes exactly the ideal code path.

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::disturbance::rng::{family_rng, gaussian_pair, stream};
use crate::error::{check, ConfigError};
use crate::plant::State;
use crate::types::{Vec8, NDOF};

/// Upper bound of `latency_s`, s.
pub const MAX_LATENCY_S: f64 = 1.0;

/// `scenario.sensing`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SensingConfig {
    /// White Gaussian noise on the measured state (`None`: off).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise: Option<SensorNoiseConfig>,
    /// Measurement latency, s: a whole multiple of the control period, in `[0, 1]`.
    pub latency_s: f64,
    /// Constant bias added to the measured `xi` (m, rad).
    pub bias_xi: [f64; NDOF],
    /// Constant bias added to the measured `xi_dot` (m/s, rad/s).
    pub bias_xi_dot: [f64; NDOF],
}

impl SensingConfig {
    /// True without latency and bias (the noise, if any, is drawn by [`SensorNoise`]
    /// separately: [`SensingConfig::noise_generator`]).
    pub fn is_ideal(&self) -> bool {
        self.latency_s == 0.0
            && self.bias_xi.iter().all(|b| *b == 0.0)
            && self.bias_xi_dot.iter().all(|b| *b == 0.0)
    }

    /// Checks ranges; `control_period` is `sim.dt * sim.control_divisor` (s).
    pub fn validate(&self, prefix: &str, control_period: f64) -> Result<(), ConfigError> {
        if let Some(n) = &self.noise {
            n.validate(&format!("{prefix}.noise"))?;
        }
        let field = format!("{prefix}.latency_s");
        check::in_closed(&field, self.latency_s, 0.0, MAX_LATENCY_S)?;
        let k = self.latency_s / control_period;
        if (k - k.round()).abs() > 1e-9 * k.max(1.0) {
            return Err(ConfigError::out_of_range(
                field,
                self.latency_s,
                format!(
                    "whole multiples of the control period sim.dt * sim.control_divisor = {control_period} s in [0, {MAX_LATENCY_S}]"
                ),
            ));
        }
        for k in 0..NDOF {
            check::finite(&format!("{prefix}.bias_xi[{k}]"), self.bias_xi[k])?;
            check::finite(&format!("{prefix}.bias_xi_dot[{k}]"), self.bias_xi_dot[k])?;
        }
        Ok(())
    }

    /// The episode's noise generator, or `None` when the noise is off.
    pub fn noise_generator(&self, seed: u64) -> Option<SensorNoise> {
        self.noise.map(|c| SensorNoise::new(&c, seed))
    }

    /// Latency in control periods (the config must be valid), rounded to the nearest: a
    /// decimal latency is rarely an exact multiple in binary (`0.043 / 0.001` is
    /// `42.99999999999999`).
    pub fn delay_updates(&self, control_period: f64) -> usize {
        (self.latency_s / control_period).round() as usize
    }
}

/// The run-time sensor of one episode.
#[derive(Debug, Clone)]
pub struct Sensor {
    /// Ring buffer of the last `delay + 1` measurements.
    buf: Vec<State>,
    /// Index of the next write.
    head: usize,
    /// Measurements stored so far (saturates at `buf.len()`).
    filled: usize,
    bias: State,
}

impl Sensor {
    /// The sensor of `cfg`; `None` for the ideal one. `cfg` must be valid for this period.
    pub fn new(cfg: &SensingConfig, control_period: f64) -> Option<Self> {
        if cfg.is_ideal() {
            return None;
        }
        let n = cfg.delay_updates(control_period) + 1;
        Some(Sensor {
            buf: vec![State::default(); n],
            head: 0,
            filled: 0,
            bias: State {
                xi: Vec8::from(cfg.bias_xi),
                xi_dot: Vec8::from(cfg.bias_xi_dot),
            },
        })
    }

    /// Latency in control updates.
    pub fn delay_updates(&self) -> usize {
        self.buf.len() - 1
    }

    /// Forgets every stored measurement (start of an episode).
    pub fn reset(&mut self) {
        self.head = 0;
        self.filled = 0;
    }

    /// Stores the measurement `now` (taken at this control update) and returns what the
    /// controller sees: the measurement of `delay` updates ago (the first one while fewer
    /// are stored) plus the bias.
    pub fn measure(&mut self, now: State) -> State {
        let n = self.buf.len();
        self.buf[self.head] = now;
        self.head = (self.head + 1) % n;
        self.filled = (self.filled + 1).min(n);
        // Oldest stored: the slot about to be overwritten once full, else slot 0.
        let oldest = if self.filled == n { self.head } else { 0 };
        let s = self.buf[oldest];
        State {
            xi: s.xi + self.bias.xi,
            xi_dot: s.xi_dot + self.bias.xi_dot,
        }
    }
}

// ---------------------------------------------------------------- white noise

/// White Gaussian noise added to the measured `xi` and `xi_dot`, drawn once per control step.
///
/// The `Default` (used by [`Scenario::randomized`](crate::scenario::Scenario::randomized))
/// is std 1e-3 (m or rad) on every `xi` channel and 5e-3 (m/s or rad/s) on every `xi_dot`
/// channel; the suite's levels use mocap / IMU / encoder levels
/// ([`crate::scenario::SUITE_XI_STD`]).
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
    /// `sensing.noise`).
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
