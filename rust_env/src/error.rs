//! Errors returned for user-supplied configuration and for failed simulations.

use thiserror::Error;

/// An invalid configuration value. Every variant names the field (dotted path,
/// e.g. `controller.t_a`) so a user can find it in their TOML/JSON.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ConfigError {
    /// A number outside its allowed range.
    #[error("{field} = {value} is out of range: allowed {allowed}")]
    OutOfRange {
        /// Dotted path of the field.
        field: String,
        /// The offending value.
        value: f64,
        /// Human-readable allowed range, e.g. `(0, inf)`.
        allowed: String,
    },
    /// A value that is not a finite number.
    #[error("{field} = {value} is not finite: allowed a finite number")]
    NotFinite {
        /// Dotted path of the field.
        field: String,
        /// The offending value.
        value: f64,
    },
    /// A structurally invalid value (wrong length, unknown name, inconsistent pair).
    #[error("{field}: {message}")]
    Invalid {
        /// Dotted path of the field.
        field: String,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// The TOML/JSON text could not be parsed into a scenario.
    #[error("could not parse scenario: {0}")]
    Parse(String),
}

impl ConfigError {
    /// Shorthand for [`ConfigError::OutOfRange`].
    pub fn out_of_range(field: impl Into<String>, value: f64, allowed: impl Into<String>) -> Self {
        ConfigError::OutOfRange {
            field: field.into(),
            value,
            allowed: allowed.into(),
        }
    }

    /// Shorthand for [`ConfigError::Invalid`].
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        ConfigError::Invalid {
            field: field.into(),
            message: message.into(),
        }
    }

    /// The dotted field path this error is about (empty for parse errors).
    pub fn field(&self) -> &str {
        match self {
            ConfigError::OutOfRange { field, .. }
            | ConfigError::NotFinite { field, .. }
            | ConfigError::Invalid { field, .. } => field,
            ConfigError::Parse(_) => "",
        }
    }
}

/// Validation helpers shared by every config struct.
pub mod check {
    use super::ConfigError;

    /// `value` must be finite.
    pub fn finite(field: &str, value: f64) -> Result<(), ConfigError> {
        if value.is_finite() {
            Ok(())
        } else {
            Err(ConfigError::NotFinite {
                field: field.to_string(),
                value,
            })
        }
    }

    /// `value` must be finite and `> 0`.
    pub fn positive(field: &str, value: f64) -> Result<(), ConfigError> {
        finite(field, value)?;
        if value > 0.0 {
            Ok(())
        } else {
            Err(ConfigError::out_of_range(field, value, "(0, inf)"))
        }
    }

    /// `value` must be finite and `>= 0`.
    pub fn non_negative(field: &str, value: f64) -> Result<(), ConfigError> {
        finite(field, value)?;
        if value >= 0.0 {
            Ok(())
        } else {
            Err(ConfigError::out_of_range(field, value, "[0, inf)"))
        }
    }

    /// `value` must be finite and in the closed interval `[lo, hi]`.
    pub fn in_closed(field: &str, value: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
        finite(field, value)?;
        if (lo..=hi).contains(&value) {
            Ok(())
        } else {
            Err(ConfigError::out_of_range(
                field,
                value,
                format!("[{lo}, {hi}]"),
            ))
        }
    }

    /// A `[lo, hi]` range given as a pair: both finite, `lo <= hi`, and within `[min, max]`.
    pub fn range_pair(field: &str, pair: [f64; 2], min: f64, max: f64) -> Result<(), ConfigError> {
        in_closed(&format!("{field}[0]"), pair[0], min, max)?;
        in_closed(&format!("{field}[1]"), pair[1], min, max)?;
        if pair[0] <= pair[1] {
            Ok(())
        } else {
            Err(ConfigError::invalid(
                field,
                format!(
                    "range [{}, {}] has lo > hi: allowed lo <= hi",
                    pair[0], pair[1]
                ),
            ))
        }
    }
}

/// Why a simulation stopped before its end time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    /// The state, its derivative or the control became NaN or infinite.
    NonFinite,
    /// `|theta| > 1.4`: the ZYX Euler chart is near its singularity (MODEL.md §1).
    AttitudeSingularity,
    /// The tracking error exceeded the configured bound (`sim.max_abs_error`).
    ErrorBound,
}

impl Termination {
    /// The snake_case name used in CSV/JSON and in Python's `info["terminated_reason"]`.
    pub fn as_str(&self) -> &'static str {
        match self {
            Termination::NonFinite => "non_finite",
            Termination::AttitudeSingularity => "attitude_singularity",
            Termination::ErrorBound => "error_bound",
        }
    }
}
