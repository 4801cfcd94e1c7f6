//! The typed scenario: one serde struct (TOML, JSON or a Python dict) holding every setting
//! of a run, with validation that names the offending field.
//!
//! # Presets and partial settings
//! A scenario is read as a *partial* document over a named preset: its `name` selects the
//! preset ([`PRESETS`]: `paper`, the default, `randomized`, a ladder rung, `delayed`,
//! `limited`, or a hardware level, `actuated`, `realistic`, `underactuated`, `hard`; any other
//! name is a label over `paper`), and every given field replaces the preset's, tables merging
//! key by key (a `null`
//! / `None` replaces, e.g. switches a disturbance family off). So
//! `{"name": "randomized", "sim": {"duration": 5}}` is the randomised family cut to 5 s.
//!
//! # Validated once
//! [`ValidScenario`] is a scenario that passed [`Scenario::validate`]; it can only be made by
//! validating (or from a preset). Everything that runs a scenario ([`Sim::from_valid`],
//! the agent environments) takes a `ValidScenario` and checks nothing again; the readers
//! ([`Scenario::from_toml_str`], [`Scenario::from_json_str`], the Python bindings) and the
//! convenience constructors taking a raw `&Scenario` ([`Sim::with_seed`]) validate exactly
//! once on the way in.
//!
//! [`Sim::from_valid`]: crate::sim::Sim::from_valid
//! [`Sim::with_seed`]: crate::sim::Sim::with_seed

use std::ops::Deref;

use serde::{Deserialize, Deserializer, Serialize};

use crate::actuation::{ActuationConfig, ActuationModel, RotorFaultConfig};
use crate::controller::ControllerConfig;
use crate::disturbance::{DisturbanceConfig, GustConfig, PayloadConfig};
use crate::error::{check, ConfigError};
use crate::estimator::{EstimatorConfig, EstimatorKind};
use crate::metrics::DEFAULT_CONVERGENCE_TOL;
use crate::plant::BodyParams;
use crate::reference::ReferenceConfig;
use crate::sensing::{SensingConfig, SensorNoiseConfig};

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
    /// Terminate when the tilt of body z from the vertical, [`tilt`] `= acos(cos phi cos
    /// theta)`, exceeds this, rad, in `(0, pi)`. `None` (the default): [`DEFAULT_MAX_TILT`]
    /// for a vehicle with rotors, no bound for the ideal actuation (see
    /// [`SimConfig::tilt_bound`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_tilt: Option<f64>,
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
            max_tilt: None,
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
        if let Some(b) = self.max_tilt {
            let field = format!("{prefix}.max_tilt");
            check::finite(&field, b)?;
            if !(b > 0.0 && b < std::f64::consts::PI) {
                return Err(ConfigError::out_of_range(field, b, "(0, pi)"));
            }
        }
        check::positive(&format!("{prefix}.max_abs_error"), self.max_abs_error)?;
        check::positive(&format!("{prefix}.convergence_tol"), self.convergence_tol)
    }

    /// The tilt bound of an episode with the actuation `model`, rad: `max_tilt` if given,
    /// else [`DEFAULT_MAX_TILT`] with rotors and none for the ideal actuation (whose
    /// generalised forces do not depend on which way body z points: only the Euler chart's
    /// singularity, `max_abs_theta`, ends its episodes, as in the paper).
    pub fn tilt_bound(&self, model: ActuationModel) -> Option<f64> {
        self.max_tilt
            .or((model != ActuationModel::Ideal).then_some(DEFAULT_MAX_TILT))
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

/// Default tilt bound of a vehicle with rotors, rad ([`SimConfig::tilt_bound`]): body z
/// horizontal. Beyond it the rotors push the vehicle down as well as sideways; it has
/// flipped (the suite's quadrotor commands at most `tilt_limit_deg` = 45 degrees, its hard
/// limit is 75), and the law's model-based command, fed such a state, grows without bound
/// until it overflows.
pub const DEFAULT_MAX_TILT: f64 = std::f64::consts::FRAC_PI_2;

/// The tilt of body z from the vertical at ZYX Euler roll `phi` and pitch `theta` (rad),
/// rad in `[0, pi]`: `acos(e_z . R e_z) = acos(cos phi cos theta)` (the yaw does not tilt).
pub fn tilt(phi: f64, theta: f64) -> f64 {
    (phi.cos() * theta.cos()).clamp(-1.0, 1.0).acos()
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
    /// Checks ranges; `max_abs_theta` is the episode's attitude bound (`sim.max_abs_theta`),
    /// which every initial pitch must lie strictly inside.
    pub fn validate(&self, prefix: &str, max_abs_theta: f64) -> Result<(), ConfigError> {
        for k in 0..8 {
            check::finite(&format!("{prefix}.xi[{k}]"), self.xi[k])?;
            check::finite(&format!("{prefix}.xi_dot[{k}]"), self.xi_dot[k])?;
            check::non_negative(&format!("{prefix}.xi_offset[{k}]"), self.xi_offset[k])?;
            check::non_negative(
                &format!("{prefix}.xi_dot_offset[{k}]"),
                self.xi_dot_offset[k],
            )?;
        }
        if self.xi[4].abs() + self.xi_offset[4] >= max_abs_theta {
            return Err(ConfigError::out_of_range(
                format!("{prefix}.xi[4]"),
                self.xi[4],
                format!("|theta(0)| + xi_offset[4] < sim.max_abs_theta = {max_abs_theta}"),
            ));
        }
        Ok(())
    }
}

impl InitialConfig {
    /// Checks that every initial attitude (`xi` within its offsets) lies strictly inside the
    /// tilt bound `bound` (rad). With `|theta| < pi/2` the tilt grows with `|phi|` (up to
    /// pi) and is monotone in `|theta|`, so the largest is at a corner of the offset box.
    pub fn validate_tilt(&self, prefix: &str, bound: f64) -> Result<(), ConfigError> {
        let phi = (self.xi[3].abs() + self.xi_offset[3]).min(std::f64::consts::PI);
        let (th, dth) = (self.xi[4].abs(), self.xi_offset[4]);
        let worst = [(th - dth).max(0.0), th + dth]
            .iter()
            .map(|&t| tilt(phi, t))
            .fold(0.0f64, f64::max);
        if worst < bound {
            return Ok(());
        }
        Err(ConfigError::out_of_range(
            format!("{prefix}.xi[3]"),
            self.xi[3],
            format!(
                "initial attitudes (with xi_offset) tilted less than the tilt bound {bound} rad (sim.max_tilt): this one reaches {worst}"
            ),
        ))
    }
}

/// Everything that defines a run. `Scenario::paper()` is the paper's section IV-A with the
/// completions of docs/model.md §8.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// A label for reports; when it is one of [`PRESETS`] it also selects the preset a
    /// partial document is read over.
    pub name: String,
    /// Seed of every random draw (disturbance, mismatch, payload, rotor fault, sensor noise,
    /// initial offsets), an
    /// integer in `[0, 2^64 - 1]`.
    #[serde(deserialize_with = "seed_u64")]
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
    /// What acts on the plant: external disturbance and parameter mismatch.
    pub disturbance: DisturbanceConfig,
    /// Arbitrary-time controller.
    pub controller: ControllerConfig,
    /// Disturbance estimator.
    pub estimator: EstimatorConfig,
    /// Actuation between the controller and the plant (`Default`: ideal, the paper's).
    pub actuation: ActuationConfig,
    /// Measurement noise, latency and bias (`Default`: none).
    pub sensing: SensingConfig,
}

/// Names of the preset scenarios, in the order [`Scenario::preset`] knows them: the paper's
/// idealisation, its randomised family, the two ladder rungs between it and the hardware
/// ([`Scenario::delayed`], [`Scenario::limited`]), then the hardware levels (see
/// [`Scenario::realistic`]).
pub const PRESETS: [&str; 8] = [
    "paper",
    "randomized",
    "delayed",
    "limited",
    "actuated",
    "realistic",
    "underactuated",
    "hard",
];

/// The suite's measurement latency, s ([`Scenario::realistic`]).
pub const SUITE_LATENCY_S: f64 = 0.01;

/// The suite's fast motors ([`Scenario::actuated`]), s: light 5-inch class propellers on
/// high-kV motors respond several times faster than the 30-ms 10-inch units of
/// [`ActuationConfig::hexarotor`]; 10 ms is the lag at which docs/survival.md and the issue's
/// measurement first see the paper's controller survive with a reduced Gamma.
pub const SUITE_FAST_MOTOR_S: f64 = 0.01;

/// The suite's noise std on the measured `xi` (m for x, y, z; rad for the others):
///
/// - position 0.5 mm: Vicon / OptiTrack class motion capture is sub-millimetre (Merriaux et
///   al., "A study of Vicon system positioning performance", Sensors 17(7):1591, 2017: static
///   errors of 0.1-0.2 mm, under 2 mm in motion);
/// - attitude 1e-3 rad (0.06 deg): the attitude of a mocap rigid body fused with the IMU, of
///   the order of the position noise over a marker baseline of ~0.3-0.5 m;
/// - joints 4.4e-4 rad: the quantisation of a 4096-count/rev servo encoder (Dynamixel XM430,
///   `2 pi / 4096 / sqrt 12`).
pub const SUITE_XI_STD: [f64; 8] = [5e-4, 5e-4, 5e-4, 1e-3, 1e-3, 1e-3, 4.4e-4, 4.4e-4];

/// The suite's noise std on the measured `xi_dot` (m/s, rad/s):
///
/// - linear velocity 1e-2 m/s: the velocity of a mocap/IMU estimator (a raw difference of
///   0.5-mm positions at 100 Hz would be 7e-2 m/s; filtering brings it to about 1e-2);
/// - Euler rates 2e-3 rad/s: a MEMS gyro of the MPU-6000 class (rate noise density
///   0.005 deg/s/sqrt(Hz) in its datasheet) sampled at the 1-kHz control rate,
///   `0.005 deg/s * sqrt(500 Hz) = 0.11 deg/s`;
/// - joint rates 7e-3 rad/s: the quantisation of the servo's velocity register (Dynamixel
///   XM430: 0.229 rev/min per count, `0.024 rad/s / sqrt 12`).
pub const SUITE_XI_DOT_STD: [f64; 8] = [1e-2, 1e-2, 1e-2, 2e-3, 2e-3, 2e-3, 7e-3, 7e-3];

/// The `hard` level's gusts: [`GustConfig::default`] three times as frequent (0.3/s, about
/// 12 per 40-s episode) and three times as strong (`U[0.6, 3]` N on x, y, z, `U[0.12, 0.6]`
/// N m on the rest). 3 N is the drag `0.5 rho C_d A v^2` of a 7-m/s gust on `C_d A = 0.1 m^2`
/// (a 2-kg multirotor with its arm), 1 N, the default's top, that of a 4-m/s one: a moderate
/// breeze (Beaufort 4) against a light one (Beaufort 3) outdoors.
pub fn suite_hard_gusts() -> GustConfig {
    let base = GustConfig::default();
    GustConfig {
        rate_hz: 3.0 * base.rate_hz,
        magnitude: base.magnitude.map(|[lo, hi]| [3.0 * lo, 3.0 * hi]),
        ..base
    }
}

/// Reads a seed from any integer (or integral float) and names the allowed range otherwise,
/// rather than leaving a negative number to an overflow deep in the reader.
fn seed_u64<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
    struct V;
    const WANT: &str = "an integer in [0, 2^64 - 1]";
    impl serde::de::Visitor<'_> for V {
        type Value = u64;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str(WANT)
        }
        fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<u64, E> {
            Ok(v)
        }
        fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<u64, E> {
            u64::try_from(v).map_err(|_| E::custom(format!("got {v}: allowed {WANT}")))
        }
        fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<u64, E> {
            if v.fract() == 0.0 && (0.0..1.8446744073709552e19).contains(&v) {
                Ok(v as u64)
            } else {
                Err(E::custom(format!("got {v}: allowed {WANT}")))
            }
        }
    }
    d.deserialize_any(V)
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
    /// randomised disturbance families of [`DisturbanceConfig::randomized`], the sensor noise
    /// of [`SensorNoiseConfig::default`] (`sensing.noise`) and small random initial offsets.
    pub fn randomized() -> Self {
        let mut s = Scenario::paper();
        s.name = "randomized".into();
        s.disturbance = DisturbanceConfig::randomized();
        s.sensing.noise = Some(SensorNoiseConfig::default());
        s.initial.xi_offset = [0.05, 0.05, 0.05, 0.02, 0.02, 0.02, 0.05, 0.05];
        s
    }

    /// The ladder's first rung: [`Scenario::randomized`] with the measurement one control
    /// period old (`sensing.latency_s` = 1 ms, the least a sampled loop has; actuation
    /// ideal). Where the paper's law starts to fail: on seeds 2000-2031 it survives 25 of 32
    /// episodes here, 1 of 32 at 2 ms, 32 of 32 without latency; the PD and geometric laws
    /// 32 of 32 at both (docs/suite.md, the ladder).
    pub fn delayed() -> Self {
        let mut s = Scenario::randomized();
        s.name = "delayed".into();
        s.sensing.latency_s = 1e-3;
        s
    }

    /// The ladder's second rung: [`Scenario::randomized`] on the hexarotor's limits with
    /// neither motor nor servo lag (8 N per rotor, 4.1 N m per joint, 20-degree rotor tilt;
    /// no latency, the randomised family's noise and start). The paper's law saturates the
    /// allocation in nearly every update and is lost within about 2 s; the geometric law
    /// flies it.
    pub fn limited() -> Self {
        let mut s = Scenario::randomized();
        s.name = "limited".into();
        s.actuation = ActuationConfig {
            motor_time_constant_s: 0.0,
            servo_time_constant_s: 0.0,
            ..ActuationConfig::hexarotor()
        };
        s
    }

    /// The suite's hardware-typical level: the [`Scenario::randomized`] families on a
    /// ~2-kg class fully actuated hexarotor with realistic lags, latency and sensor noise.
    ///
    /// - Actuation: [`ActuationConfig::hexarotor`] (thrust-to-weight 2.09, 30-ms motors,
    ///   4.1-N m / 20-ms joint servos; sources in [`crate::actuation`]).
    /// - Sensing: `latency_s = 0.01` (one 10-ms delay between the true state and what the
    ///   controller and the estimator see: motion capture itself adds a few ms of camera
    ///   exposure and processing, the radio link and the onboard estimator the rest, the
    ///   order usually budgeted for mocap-based flight stacks), and the white noise of
    ///   [`SUITE_XI_STD`], [`SUITE_XI_DOT_STD`] (mocap / IMU / servo-encoder levels, sources
    ///   there).
    /// - Start: on the reference (`xi(0) = xi_d(0)`, `xi_dot(0) = xi_d_dot(0)`) plus the
    ///   randomised offsets of `randomized`. The episode models the hand-over from a hover
    ///   (take-off) controller to the benchmark's controller at the path's start; the paper's
    ///   start at rest at the origin, 1 rad away from `q_d(0)`, asks the prescribed-time
    ///   transient for tens of newtons of lateral force within its first 10 ms, which no
    ///   2-kg class vehicle delivers (docs/survival.md: every hexarotor cell is lost within
    ///   0.8-2.7 s from it, 46-100 % of the updates saturated), so it would grade the rotors'
    ///   size, not the controller.
    /// - Disturbance: the randomised families ([`DisturbanceConfig::randomized`]).
    ///
    /// The levels model hardware: none is tuned to let the paper's controller survive.
    pub fn realistic() -> Self {
        let mut s = Scenario::randomized().started_on_reference();
        s.name = "realistic".into();
        s.actuation = ActuationConfig::hexarotor();
        s.sensing.latency_s = SUITE_LATENCY_S;
        s.sensing.noise = Some(SensorNoiseConfig {
            xi_std: SUITE_XI_STD,
            xi_dot_std: SUITE_XI_DOT_STD,
        });
        s
    }

    /// The suite's fast-actuator level: [`Scenario::realistic`] with 10-ms motors
    /// ([`SUITE_FAST_MOTOR_S`]) and no latency (the servos, noise and disturbances as
    /// there).
    pub fn actuated() -> Self {
        let mut s = Scenario::realistic();
        s.name = "actuated".into();
        s.actuation.motor_time_constant_s = SUITE_FAST_MOTOR_S;
        s.sensing.latency_s = 0.0;
        s
    }

    /// [`Scenario::realistic`] on the quadrotor ([`ActuationConfig::quadrotor`]: the paper's
    /// E1, four 12-N rotors along body z, thrust vectoring; thrust-to-weight 2.2).
    pub fn underactuated() -> Self {
        let mut s = Scenario::realistic();
        s.name = "underactuated".into();
        s.actuation = ActuationConfig::quadrotor();
        s
    }

    /// [`Scenario::realistic`] with stronger gusts ([`suite_hard_gusts`]), a payload of
    /// `U[0.1, 0.3]` kg that attaches at the end effector at `U[5, 35]` s
    /// ([`PayloadConfig::default`]) and one rotor, drawn per seed, degraded to `U[0.5, 0.8]`
    /// of its thrust from `U[5, 35]` s on ([`RotorFaultConfig::default`]); the controller's
    /// model and allocation know of neither.
    pub fn hard() -> Self {
        let mut s = Scenario::realistic();
        s.name = "hard".into();
        s.disturbance.gusts = Some(suite_hard_gusts());
        s.disturbance.payload = Some(PayloadConfig::default());
        s.actuation.rotor_fault = Some(RotorFaultConfig::default());
        s
    }

    /// The preset called `name` (one of [`PRESETS`]).
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "paper" => Some(Scenario::paper()),
            "randomized" => Some(Scenario::randomized()),
            "actuated" => Some(Scenario::actuated()),
            "realistic" => Some(Scenario::realistic()),
            "delayed" => Some(Scenario::delayed()),
            "limited" => Some(Scenario::limited()),
            "underactuated" => Some(Scenario::underactuated()),
            "hard" => Some(Scenario::hard()),
            _ => None,
        }
    }

    /// The preset a partial document with this `name` is read over: [`Scenario::preset`], or
    /// the paper's for any other (or no) name.
    pub fn base_for(name: Option<&str>) -> Self {
        name.and_then(Scenario::preset)
            .unwrap_or_else(Scenario::paper)
    }

    /// The same scenario with another estimator kind.
    pub fn with_estimator(mut self, kind: EstimatorKind) -> Self {
        self.estimator.kind = kind;
        self
    }

    /// The same scenario started on its reference: `xi(0)`, `xi_dot(0)` = `xi_d(0)`,
    /// `xi_d_dot(0)` (no start-up transient; the offsets, if any, still apply).
    pub fn started_on_reference(mut self) -> Self {
        let r = self.reference.eval(0.0);
        self.initial.xi = r.xi.into();
        self.initial.xi_dot = r.xi_dot.into();
        self
    }

    /// Checks every field; the error names the first offending one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.sim.validate("sim")?;
        self.model.validate("model")?;
        self.initial.validate("initial", self.sim.max_abs_theta)?;
        if let Some(bound) = self.sim.tilt_bound(self.actuation.model) {
            self.initial.validate_tilt("initial", bound)?;
        }
        self.reference.validate("reference")?;
        self.disturbance.validate("disturbance")?;
        self.controller.validate("controller")?;
        self.estimator.validate("estimator")?;
        self.actuation.validate("actuation", &self.model)?;
        self.sensing.validate("sensing", self.sim.control_period())
    }

    /// Validates and wraps: the only way to a [`ValidScenario`] besides the presets.
    pub fn validated(self) -> Result<ValidScenario, ConfigError> {
        self.validate()?;
        Ok(ValidScenario(self))
    }

    /// Parses a (partial, see the module docs) TOML document and validates.
    pub fn from_toml_str(text: &str) -> Result<ValidScenario, ConfigError> {
        let doc: toml::Table =
            toml::from_str(text).map_err(|e| ConfigError::parse("", e.to_string()))?;
        let name = doc.get("name").and_then(|n| n.as_str());
        let mut base = toml::Table::try_from(Scenario::base_for(name))
            .map_err(|e| ConfigError::parse("", e.to_string()))?;
        merge_toml(&mut base, doc);
        read_typed::<Scenario, _>(toml::Value::Table(base))?.validated()
    }

    /// Parses a (partial, see the module docs) JSON document and validates.
    pub fn from_json_str(text: &str) -> Result<ValidScenario, ConfigError> {
        let doc: serde_json::Value =
            serde_json::from_str(text).map_err(|e| ConfigError::parse("", e.to_string()))?;
        let name = doc.get("name").and_then(|n| n.as_str());
        let mut base = serde_json::to_value(Scenario::base_for(name))
            .map_err(|e| ConfigError::parse("", e.to_string()))?;
        merge_json(&mut base, doc);
        read_typed::<Scenario, _>(base)?.validated()
    }

    /// TOML text of this scenario.
    pub fn to_toml_string(&self) -> Result<String, ConfigError> {
        toml::to_string(self).map_err(|e| ConfigError::invalid("", format!("not TOML: {e}")))
    }

    /// JSON text of this scenario (a non-finite number, which JSON cannot carry, is an
    /// error rather than a silent `null`).
    pub fn to_json_string(&self) -> Result<String, ConfigError> {
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| ConfigError::invalid("", format!("not JSON: {e}")))?;
        // serde_json writes a NaN or an infinity as `null`; such text does not read back.
        let reads_back = || {
            serde_json::from_str::<serde_json::Value>(&text)
                .ok()
                .and_then(|v| read_typed::<Scenario, _>(v).ok())
                .is_some()
        };
        if text.contains("null") && !reads_back() {
            return Err(ConfigError::invalid(
                "",
                "holds a non-finite number, which JSON cannot carry: allowed finite numbers",
            ));
        }
        Ok(text)
    }
}

/// Deserialises a document into a [`Scenario`] with the path of the first error.
pub fn read_typed<'de, T: Deserialize<'de>, D: Deserializer<'de>>(doc: D) -> Result<T, ConfigError>
where
    D::Error: std::fmt::Display,
{
    serde_path_to_error::deserialize(doc).map_err(|e| path_error(e.path(), e.inner()))
}

/// A reader's error at `path` as a [`ConfigError::Parse`] with that location.
pub fn path_error(path: &serde_path_to_error::Path, inner: &impl std::fmt::Display) -> ConfigError {
    use serde_path_to_error::Segment;
    let mut loc = crate::error::Loc::root();
    for seg in path.iter() {
        loc = match seg {
            Segment::Seq { index } => loc.index(*index),
            Segment::Map { key } | Segment::Enum { variant: key } => loc.key(key.clone()),
            Segment::Unknown => loc,
        };
    }
    ConfigError::parse(loc, inner.to_string())
}

fn merge_toml(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_toml(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

fn merge_json(base: &mut serde_json::Value, over: serde_json::Value) {
    match (base, over) {
        (serde_json::Value::Object(b), serde_json::Value::Object(o)) => {
            for (k, v) in o {
                match b.get_mut(&k) {
                    Some(slot @ serde_json::Value::Object(_)) if v.is_object() => {
                        merge_json(slot, v)
                    }
                    _ => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (b, o) => *b = o,
    }
}

/// A scenario that passed [`Scenario::validate`] (see the module docs): read it through
/// `Deref`; change it only by going back to a [`Scenario`] and validating again.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(transparent)]
pub struct ValidScenario(Scenario);

impl ValidScenario {
    /// The paper's scenario (valid by construction; a test checks it).
    pub fn paper() -> Self {
        ValidScenario(Scenario::paper())
    }

    /// The randomised family (valid by construction; a test checks it).
    pub fn randomized() -> Self {
        ValidScenario(Scenario::randomized())
    }

    /// The preset called `name`.
    pub fn preset(name: &str) -> Option<Self> {
        Scenario::preset(name).map(ValidScenario)
    }

    /// The scenario, to modify (and validate again).
    pub fn into_inner(self) -> Scenario {
        self.0
    }
}

impl Deref for ValidScenario {
    type Target = Scenario;
    fn deref(&self) -> &Scenario {
        &self.0
    }
}

impl PartialEq<Scenario> for ValidScenario {
    fn eq(&self, other: &Scenario) -> bool {
        &self.0 == other
    }
}
