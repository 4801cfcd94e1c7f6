//! `uam_env`: the simulation core of uam-gym.
//!
//! An unmanned aerial manipulator (a fully actuated quadrotor base carrying a planar two-joint
//! arm) under a lumped disturbance, controlled by the arbitrary-time backstepping law of
//! Chen et al. with a TSK fuzzy disturbance estimator that grows its rule base by K-closest
//! fuzzy rule interpolation (K-FRI). `docs/model.md` describes the model as implemented; the
//! module docs cite its sections.
#![warn(missing_docs)]

pub mod actuation;
pub mod agent;
pub mod controller;
pub mod disturbance;
pub mod error;
pub mod estimator;
pub mod metrics;
pub mod plant;
#[cfg(feature = "python")]
pub mod python;
pub mod reference;
pub mod reproduce;
pub mod scenario;
pub mod sensing;
pub mod sim;
pub mod types;

pub use controller::{ControllerConfig, Law, Overrides, PostTa};
pub use error::{ConfigError, Termination};
pub use estimator::{EstimatorConfig, EstimatorKind};
pub use scenario::{Scenario, ValidScenario, PRESETS};
pub use sim::Sim;
pub use types::{Mat8, Vec8, NDOF, STATE_NAMES};
