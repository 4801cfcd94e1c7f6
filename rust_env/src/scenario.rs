//! The typed scenario: one serde struct (TOML and JSON) holding every setting of a run,
//! with validation that names the offending field.

use serde::{Deserialize, Serialize};

use crate::actuation::ActuationConfig;
use crate::controller::ControllerConfig;
use crate::disturbance::DisturbanceConfig;
use crate::error::{check, ConfigError};
use crate::estimator::{EstimatorConfig, EstimatorKind};
use crate::metrics::DEFAULT_CONVERGENCE_TOL;
use crate::plant::BodyParams;
use crate::reference::ReferenceConfig;
use crate::sensing::SensingConfig;

/// Integration and episode settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Physics step (RK4), s.
    pub dt: f64,
    /// The controller and estimator run every `control_divisor` physics steps.
    pub control_divisor: u32,
    /// Episode length, s.
    pub duration: f64,
    /// Terminate when `|theta|` exceeds this, rad (the ZYX chart is singular at pi/2).
    pub max_abs_theta: f64,
    /// Terminate when any `|eps1_i|` exceeds this (m or rad): the run has diverged.
    pub max_abs_error: f64,
    /// Tolerance on `max |eps1|` for the convergence time.
    pub convergence_tol: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            dt: 1e-3,
            control_divisor: 1,
            duration: 40.0,
            max_abs_theta: 1.4,
            max_abs_error: 100.0,
            convergence_tol: DEFAULT_CONVERGENCE_TOL,
        }
    }
}

impl SimConfig {
    /// Checks ranges.
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        check::positive(&format!("{prefix}.dt"), self.dt)?;
        if self.dt > 0.1 {
            return Err(ConfigError::out_of_range(
                format!("{prefix}.dt"),
                self.dt,
                "(0, 0.1]",
            ));
        }
        if self.control_divisor == 0 {
            return Err(ConfigError::out_of_range(
                format!("{prefix}.control_divisor"),
                0.0,
                "integers >= 1",
            ));
        }
        check::positive(&format!("{prefix}.duration"), self.duration)?;
        if self.duration / self.dt > 1e9 {
            return Err(ConfigError::out_of_range(
                format!("{prefix}.duration"),
                self.duration,
                format!("(0, 1e9 * dt = {}]", 1e9 * self.dt),
            ));
        }
        check::in_closed(
            &format!("{prefix}.max_abs_theta"),
            self.max_abs_theta,
            1e-3,
            1.55,
        )?;
        check::positive(&format!("{prefix}.max_abs_error"), self.max_abs_error)?;
        check::positive(&format!("{prefix}.convergence_tol"), self.convergence_tol)
    }

    /// The control period `dt * control_divisor`, s.
    pub fn control_period(&self) -> f64 {
        self.dt * self.control_divisor as f64
    }

    /// Number of physics steps in an episode.
    pub fn n_steps(&self) -> u64 {
        (self.duration / self.dt).round() as u64
    }
}

/// Initial state, optionally randomised per episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct InitialConfig {
    /// `xi(0)` (m, rad).
    pub xi: [f64; 8],
    /// `xi_dot(0)` (m/s, rad/s).
    pub xi_dot: [f64; 8],
    /// Per-channel half-width of a uniform random offset added to `xi(0)` (seeded).
    pub xi_offset: [f64; 8],
    /// Per-channel half-width of a uniform random offset added to `xi_dot(0)` (seeded).
    pub xi_dot_offset: [f64; 8],
}

impl InitialConfig {
    /// Checks ranges.
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        for k in 0..8 {
            check::finite(&format!("{prefix}.xi[{k}]"), self.xi[k])?;
            check::finite(&format!("{prefix}.xi_dot[{k}]"), self.xi_dot[k])?;
            check::non_negative(&format!("{prefix}.xi_offset[{k}]"), self.xi_offset[k])?;
            check::non_negative(
                &format!("{prefix}.xi_dot_offset[{k}]"),
                self.xi_dot_offset[k],
            )?;
        }
        if self.xi[4].abs() + self.xi_offset[4] >= 1.4 {
            return Err(ConfigError::out_of_range(
                format!("{prefix}.xi[4]"),
                self.xi[4],
                "|theta(0)| + xi_offset[4] < 1.4",
            ));
        }
        Ok(())
    }
}

/// Everything that defines a run. `Scenario::paper()` is the paper's section IV-A with the
/// completions of MODEL.md.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// A label for reports.
    pub name: String,
    /// Seed of every random draw (disturbance, mismatch, sensor noise, initial offsets).
    pub seed: u64,
    /// Integration and episode settings.
    pub sim: SimConfig,
    /// The nominal bodies: the controller's model, and the plant's unless
    /// `disturbance.mismatch` perturbs it.
    pub model: BodyParams,
    /// Initial state.
    pub initial: InitialConfig,
    /// Desired trajectory.
    pub reference: ReferenceConfig,
    /// External disturbance, parameter mismatch and sensor noise.
    pub disturbance: DisturbanceConfig,
    /// Arbitrary-time controller.
    pub controller: ControllerConfig,
    /// Disturbance estimator.
    pub estimator: EstimatorConfig,
    /// Actuation between the controller and the plant (`Default`: ideal, the paper's).
    pub actuation: ActuationConfig,
    /// Measurement latency and bias (`Default`: none).
    pub sensing: SensingConfig,
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario::paper()
    }
}

impl Scenario {
    /// The paper's scenario (section IV-A): no randomness at all.
    pub fn paper() -> Self {
        Scenario {
            name: "paper".into(),
            seed: 0,
            sim: SimConfig::default(),
            model: BodyParams::default(),
            initial: InitialConfig::default(),
            reference: ReferenceConfig::default(),
            disturbance: DisturbanceConfig::paper(),
            controller: ControllerConfig::default(),
            estimator: EstimatorConfig::default(),
            actuation: ActuationConfig::default(),
            sensing: SensingConfig::default(),
        }
    }

    /// The seeded training/evaluation family: the paper's trajectory and controller with the
    /// randomised disturbance families of [`DisturbanceConfig::randomized`] and small random
    /// initial offsets.
    pub fn randomized() -> Self {
        let mut s = Scenario::paper();
        s.name = "randomized".into();
        s.disturbance = DisturbanceConfig::randomized();
        s.initial.xi_offset = [0.05, 0.05, 0.05, 0.02, 0.02, 0.02, 0.05, 0.05];
        s
    }

    /// The same scenario with another estimator kind.
    pub fn with_estimator(mut self, kind: EstimatorKind) -> Self {
        self.estimator.kind = kind;
        self
    }

    /// Checks every field; the error names the first offending one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.sim.validate("sim")?;
        self.model.validate("model")?;
        self.initial.validate("initial")?;
        self.reference.validate("reference")?;
        self.disturbance.validate("disturbance")?;
        self.controller.validate("controller")?;
        self.estimator.validate("estimator")?;
        self.actuation.validate("actuation", &self.model)?;
        self.sensing.validate("sensing", self.sim.control_period())
    }

    /// Parses TOML and validates.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let s: Scenario = toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        s.validate()?;
        Ok(s)
    }

    /// Parses JSON and validates.
    pub fn from_json_str(text: &str) -> Result<Self, ConfigError> {
        let s: Scenario =
            serde_json::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        s.validate()?;
        Ok(s)
    }

    /// TOML text of this scenario.
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// JSON text of this scenario.
    pub fn to_json_string(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }
}
