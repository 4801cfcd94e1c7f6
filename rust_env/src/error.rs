//! Errors returned for user-supplied configuration and for failed simulations.
//!
//! Every configuration error carries its location as data, a [`Loc`]: the path of keys and
//! indices from the root of the settings to the offending value, e.g. `("initial", "xi", 4)`.
//! Its one text form is [`Loc`]'s `Display` (`initial.xi[4]`; consecutive indices share one
//! bracket, `actions[2, 5]`), used in every message, Rust's and Python's alike.

use std::fmt;

use thiserror::Error;

/// One step of a [`Loc`]: a field name or a sequence index.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Seg {
    /// A field (struct member, dict key).
    Key(String),
    /// An index into a sequence.
    Index(usize),
}

/// Where a value sits in the settings, as pydantic-core's `loc`: keys and indices from the
/// root. The empty `Loc` is the root (e.g. a file that does not parse at all).
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default)]
pub struct Loc(pub Vec<Seg>);

impl Loc {
    /// The root.
    pub fn root() -> Self {
        Loc(Vec::new())
    }

    /// Parses the text form (`a.b[3].c`, `a[2, 5]` or `a[2][5]`). Anything that is not an
    /// index in brackets is a key, so parsing never fails.
    pub fn parse(text: &str) -> Self {
        let mut segs = Vec::new();
        for part in text.split('.').filter(|p| !p.is_empty()) {
            let (key, rest) = match part.find('[') {
                Some(i) => part.split_at(i),
                None => (part, ""),
            };
            if !key.is_empty() {
                segs.push(Seg::Key(key.to_string()));
            }
            let mut rest = rest;
            while let Some(inner) = rest.strip_prefix('[') {
                let Some(end) = inner.find(']') else {
                    segs.push(Seg::Key(rest.to_string()));
                    break;
                };
                for idx in inner[..end].split(',') {
                    match idx.trim().parse::<usize>() {
                        Ok(i) => segs.push(Seg::Index(i)),
                        Err(_) => segs.push(Seg::Key(idx.trim().to_string())),
                    }
                }
                rest = &inner[end + 1..];
            }
        }
        Loc(segs)
    }

    /// This location extended by a key.
    pub fn key(mut self, k: impl Into<String>) -> Self {
        self.0.push(Seg::Key(k.into()));
        self
    }

    /// This location extended by an index.
    pub fn index(mut self, i: usize) -> Self {
        self.0.push(Seg::Index(i));
        self
    }

    /// `prefix` followed by this location.
    pub fn under(self, prefix: &Loc) -> Self {
        Loc(prefix.0.iter().cloned().chain(self.0).collect())
    }

    /// True for the root.
    pub fn is_root(&self) -> bool {
        self.0.is_empty()
    }
}

impl fmt::Display for Loc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut in_index = false;
        for (n, seg) in self.0.iter().enumerate() {
            match seg {
                Seg::Key(k) => {
                    if in_index {
                        f.write_str("]")?;
                        in_index = false;
                    }
                    if n > 0 {
                        f.write_str(".")?;
                    }
                    f.write_str(k)?;
                }
                Seg::Index(i) => {
                    f.write_str(if in_index { ", " } else { "[" })?;
                    write!(f, "{i}")?;
                    in_index = true;
                }
            }
        }
        if in_index {
            f.write_str("]")?;
        }
        Ok(())
    }
}

impl From<&str> for Loc {
    fn from(text: &str) -> Self {
        Loc::parse(text)
    }
}

impl From<String> for Loc {
    fn from(text: String) -> Self {
        Loc::parse(&text)
    }
}

impl From<&String> for Loc {
    fn from(text: &String) -> Self {
        Loc::parse(text)
    }
}

/// An invalid configuration value. Every variant carries the value's [`Loc`] (e.g.
/// `controller.t_a`) so a user can find it in their TOML/JSON/dict; the message starts with
/// it.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ConfigError {
    /// A number outside its allowed range.
    #[error("{loc} = {value} is out of range: allowed {allowed}")]
    OutOfRange {
        /// Where the value is.
        loc: Loc,
        /// The offending value.
        value: f64,
        /// Human-readable allowed range, e.g. `(0, inf)`.
        allowed: String,
    },
    /// A value that is not a finite number.
    #[error("{loc} = {value} is not finite: allowed a finite number")]
    NotFinite {
        /// Where the value is.
        loc: Loc,
        /// The offending value.
        value: f64,
    },
    /// A structurally invalid value (wrong length, unknown name, inconsistent pair).
    #[error("{loc}: {message}")]
    Invalid {
        /// Where the value is.
        loc: Loc,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// The settings could not be read into their typed structs (wrong type, unknown field,
    /// text that does not parse); `loc` is as deep as the reader got.
    #[error("{}{message}", if loc.is_root() { String::new() } else { format!("{loc}: ") })]
    Parse {
        /// Where the reader stopped.
        loc: Loc,
        /// The reader's complaint.
        message: String,
    },
}

impl ConfigError {
    /// Shorthand for [`ConfigError::OutOfRange`].
    pub fn out_of_range(loc: impl Into<Loc>, value: f64, allowed: impl Into<String>) -> Self {
        ConfigError::OutOfRange {
            loc: loc.into(),
            value,
            allowed: allowed.into(),
        }
    }

    /// Shorthand for [`ConfigError::Invalid`].
    pub fn invalid(loc: impl Into<Loc>, message: impl Into<String>) -> Self {
        ConfigError::Invalid {
            loc: loc.into(),
            message: message.into(),
        }
    }

    /// Shorthand for [`ConfigError::NotFinite`].
    pub fn not_finite(loc: impl Into<Loc>, value: f64) -> Self {
        ConfigError::NotFinite {
            loc: loc.into(),
            value,
        }
    }

    /// Shorthand for [`ConfigError::Parse`].
    pub fn parse(loc: impl Into<Loc>, message: impl Into<String>) -> Self {
        ConfigError::Parse {
            loc: loc.into(),
            message: message.into(),
        }
    }

    /// Where the offending value is.
    pub fn loc(&self) -> &Loc {
        match self {
            ConfigError::OutOfRange { loc, .. }
            | ConfigError::NotFinite { loc, .. }
            | ConfigError::Invalid { loc, .. }
            | ConfigError::Parse { loc, .. } => loc,
        }
    }

    /// The location in its text form (`initial.xi[4]`; empty for the root).
    pub fn field(&self) -> String {
        self.loc().to_string()
    }

    /// The same error located under `prefix` (e.g. a keyword's sub-path under the scenario).
    pub fn under(self, prefix: &Loc) -> Self {
        let re = |loc: Loc| loc.under(prefix);
        match self {
            ConfigError::OutOfRange {
                loc,
                value,
                allowed,
            } => ConfigError::OutOfRange {
                loc: re(loc),
                value,
                allowed,
            },
            ConfigError::NotFinite { loc, value } => ConfigError::NotFinite {
                loc: re(loc),
                value,
            },
            ConfigError::Invalid { loc, message } => ConfigError::Invalid {
                loc: re(loc),
                message,
            },
            ConfigError::Parse { loc, message } => ConfigError::Parse {
                loc: re(loc),
                message,
            },
        }
    }
}

/// Deserialises a `bool` only from a boolean (readers that would take any truthy value, as
/// Python's, otherwise accept `"yes"`). For `#[serde(deserialize_with = ...)]`.
pub fn strict_bool<'de, D: serde::Deserializer<'de>>(d: D) -> Result<bool, D::Error> {
    struct V;
    impl serde::de::Visitor<'_> for V {
        type Value = bool;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("true or false")
        }
        fn visit_bool<E: serde::de::Error>(self, v: bool) -> Result<bool, E> {
            Ok(v)
        }
    }
    d.deserialize_any(V)
}

/// Who is at fault for an error, which decides how it surfaces (Python: the exception class).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Category {
    /// A setting (scenario, agent configuration, keyword): `uam_gym.ConfigError`.
    Settings,
    /// A per-call input (an action, a buffer of the wrong size): plain `ValueError`.
    Input,
    /// A call out of order (step before reset): `RuntimeError`.
    State,
}

/// Validation helpers shared by every config struct. Each takes the value's dotted path
/// (`controller.t_a`, `initial.xi[4]`) and builds the error's [`Loc`] from it.
pub mod check {
    use super::ConfigError;

    /// `value` must be finite.
    pub fn finite(field: &str, value: f64) -> Result<(), ConfigError> {
        if value.is_finite() {
            Ok(())
        } else {
            Err(ConfigError::not_finite(field, value))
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
    /// `|theta| > 1.4`: the ZYX Euler chart is near its singularity (docs/model.md §1).
    AttitudeSingularity,
    /// The tracking error exceeded the configured bound (`sim.max_abs_error`).
    ErrorBound,
    /// The tilt of body z from the vertical, `acos(cos phi cos theta)`, exceeded its bound
    /// (`sim.max_tilt`; by default pi/2 with rotors, none with the ideal actuation): the
    /// vehicle has flipped.
    Tilt,
}

impl Termination {
    /// The snake_case name used in CSV/JSON and in Python's `info["terminated_reason"]`.
    pub fn as_str(&self) -> &'static str {
        match self {
            Termination::NonFinite => "non_finite",
            Termination::AttitudeSingularity => "attitude_singularity",
            Termination::ErrorBound => "error_bound",
            Termination::Tilt => "tilt",
        }
    }
}
