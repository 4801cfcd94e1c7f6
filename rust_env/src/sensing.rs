//! Sensing between the plant and the controller: measurement latency and a constant bias.
//!
//! At every control update the sensor takes a measurement of the true state (plus the white
//! sensor noise of [`crate::disturbance::SensorNoiseConfig`], which still lives with the
//! disturbance families and is drawn at measurement time), stores it, and hands the
//! controller and the estimator the measurement taken `latency_s` ago, plus the bias.
//! Latency is exact to the control period: it must be a whole number `k` of control periods
//! (`sim.dt * sim.control_divisor`), and the measurements are kept in a ring buffer of
//! `k + 1` states. Before `latency_s` has elapsed the sensor reports its first measurement
//! (the state at `t = 0`), as if the vehicle had been holding it.
//!
//! `latency_s = 0` with zero bias (the `Default`) is the ideal sensor: the simulation then
//! takes exactly today's code path.

use serde::{Deserialize, Serialize};

use crate::error::{check, ConfigError};
use crate::plant::State;
use crate::types::{Vec8, NDOF};

/// Upper bound of `latency_s`, s.
pub const MAX_LATENCY_S: f64 = 1.0;

/// `scenario.sensing`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SensingConfig {
    /// Measurement latency, s: a whole multiple of the control period, in `[0, 1]`.
    pub latency_s: f64,
    /// Constant bias added to the measured `xi` (m, rad).
    pub bias_xi: [f64; NDOF],
    /// Constant bias added to the measured `xi_dot` (m/s, rad/s).
    pub bias_xi_dot: [f64; NDOF],
}

impl SensingConfig {
    /// True for the ideal sensor (no latency, no bias).
    pub fn is_ideal(&self) -> bool {
        self.latency_s == 0.0
            && self.bias_xi.iter().all(|b| *b == 0.0)
            && self.bias_xi_dot.iter().all(|b| *b == 0.0)
    }

    /// Checks ranges; `control_period` is `sim.dt * sim.control_divisor` (s).
    pub fn validate(&self, prefix: &str, control_period: f64) -> Result<(), ConfigError> {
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

    /// Latency in control periods (the config must be valid).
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
