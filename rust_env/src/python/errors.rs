//! Rust errors as Python exceptions. The class follows the error's [`Category`]: a setting
//! raises `uam_gym.ConfigError` (a `ValueError`), a per-call input a plain `ValueError`, a
//! call out of order a `RuntimeError`. Both value errors carry `.loc` (a tuple of keys and
//! indices, as pydantic-core's) and `.field` (its text form, `initial.xi[4]`).

use std::panic::{catch_unwind, AssertUnwindSafe};

use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::agent::AgentError;
use crate::error::{Category, ConfigError as RustConfigError, Loc, Seg};

create_exception!(
    uam_gym,
    ConfigError,
    PyValueError,
    "An invalid setting. The message starts with the value's location (also in the \
     attributes `loc`, a tuple such as ('initial', 'xi', 4), and `field`, its text form \
     'initial.xi[4]') and states the allowed range."
);

fn loc_tuple<'py>(py: Python<'py>, loc: &Loc) -> PyResult<Bound<'py, PyTuple>> {
    let mut items: Vec<Bound<'py, PyAny>> = Vec::with_capacity(loc.0.len());
    for s in &loc.0 {
        items.push(match s {
            Seg::Key(k) => k.into_pyobject(py)?.into_any(),
            Seg::Index(i) => i.into_pyobject(py)?.into_any(),
        });
    }
    PyTuple::new(py, items)
}

/// `text` with every number of 12 or more significant digits (a computed bound such as
/// `5.3900000000000015`) written with 6, as Python's `:g` does; shorter numbers, which a
/// user typed or a preset holds, stay as they are.
pub fn tidy_numbers(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let chars: Vec<char> = text.chars().collect();
    let mut i = 0;
    while i < chars.len() {
        let starts = chars[i].is_ascii_digit() && (i == 0 || !chars[i - 1].is_alphanumeric());
        if !starts {
            out.push(chars[i]);
            i += 1;
            continue;
        }
        let mut j = i;
        while j < chars.len() && (chars[j].is_ascii_digit() || chars[j] == '.') {
            j += 1;
        }
        if j < chars.len() && (chars[j] == 'e' || chars[j] == 'E') {
            let mut k = j + 1;
            if k < chars.len() && (chars[k] == '-' || chars[k] == '+') {
                k += 1;
            }
            if k < chars.len() && chars[k].is_ascii_digit() {
                j = k;
                while j < chars.len() && chars[j].is_ascii_digit() {
                    j += 1;
                }
            }
        }
        let token: String = chars[i..j].iter().collect();
        let mantissa = token.split(['e', 'E']).next().unwrap_or("");
        let digits = mantissa
            .chars()
            .filter(char::is_ascii_digit)
            .skip_while(|&c| c == '0')
            .count();
        match token.parse::<f64>() {
            Ok(v) if digits >= 12 && v.is_finite() => out.push_str(&format_g(v)),
            _ => out.push_str(&token),
        }
        i = j;
    }
    out
}

/// `v` with 6 significant digits, trailing zeros dropped (Python's `f"{v:g}"`).
fn format_g(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let exp = v.abs().log10().floor() as i32;
    if !(-5..6).contains(&exp) {
        let s = format!("{v:.5e}");
        let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
        let m = m.trim_end_matches('0').trim_end_matches('.');
        return format!("{m}e{e}");
    }
    let decimals = (5 - exp).max(0) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// `e` as a Python exception of `category`'s class, with `.loc` and `.field`.
pub fn raise(e: &RustConfigError, category: Category) -> PyErr {
    let msg = tidy_numbers(&e.to_string());
    let err = match category {
        Category::Settings => ConfigError::new_err(msg),
        Category::Input => PyValueError::new_err(msg),
        Category::State => return PyRuntimeError::new_err(msg),
    };
    Python::attach(|py| {
        let value = err.value(py);
        let set = loc_tuple(py, e.loc()).and_then(|t| value.setattr("loc", t));
        match set.and_then(|_| value.setattr("field", e.field())) {
            Ok(()) => err,
            Err(failed) => failed,
        }
    })
}

/// A settings error (`uam_gym.ConfigError`).
pub fn config_err(e: &RustConfigError) -> PyErr {
    raise(e, Category::Settings)
}

/// A per-call input error (`ValueError`) at `loc`.
pub fn input_err(loc: impl Into<Loc>, message: impl Into<String>) -> PyErr {
    raise(&RustConfigError::invalid(loc, message), Category::Input)
}

/// An agent call's error, by its category.
pub fn agent_err(e: AgentError) -> PyErr {
    let category = e.category();
    match e {
        AgentError::Config(c) | AgentError::Input(c) => raise(&c, category),
        AgentError::NeedsReset(m) => PyRuntimeError::new_err(m),
    }
}

/// Runs `f`, turning a panic into a `RuntimeError` (never a `PanicException`).
pub fn guard<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => {
            let msg = payload
                .downcast_ref::<String>()
                .map(String::as_str)
                .or_else(|| payload.downcast_ref::<&str>().copied())
                .unwrap_or("unknown panic");
            Err(PyRuntimeError::new_err(format!(
                "internal error in uam_gym._core (please report it): {msg}"
            )))
        }
    }
}

/// Registers the exception class.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("ConfigError", m.py().get_type::<ConfigError>())
}
