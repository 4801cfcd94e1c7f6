//! Python objects to and from the typed structs, and numbers and arrays from Python.
//!
//! Settings cross the boundary once, as Python objects: [`read`] deserialises them straight
//! into the serde structs (`pythonize`), with the path of the first type or unknown-field
//! error (`serde_path_to_error`); [`write`] is the reverse. No JSON text on the way.

use std::collections::BTreeMap;

use numpy::{PyArray1, PyArrayDyn, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyBytes, PyDict, PyList, PyString, PyTuple};
use serde::de::DeserializeOwned;
use serde::Serialize;

use super::errors::{config_err, input_err};
use crate::error::{ConfigError, Loc};
use crate::metrics::Metrics;
use crate::scenario::path_error;
use crate::types::{Vec8, NDOF, STATE_NAMES};

/// `obj` with numpy arrays and scalars made plain Python (lists, floats, ints) and every
/// dict and list copied, so that merging into it never touches the caller's objects.
pub fn plain<'py>(obj: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let py = obj.py();
    if let Ok(d) = obj.downcast::<PyDict>() {
        let out = PyDict::new(py);
        for (k, v) in d.iter() {
            out.set_item(k, plain(&v)?)?;
        }
        return Ok(out.into_any());
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let items: Vec<_> = obj
            .try_iter()?
            .map(|v| plain(&v?))
            .collect::<PyResult<_>>()?;
        return Ok(PyList::new(py, items)?.into_any());
    }
    if obj.is_instance_of::<PyString>() || obj.is_instance_of::<PyBytes>() {
        return Ok(obj.clone());
    }
    // numpy arrays and scalars (np.float32, np.int64, ...): their plain Python value.
    let np_type = obj
        .get_type()
        .module()
        .is_ok_and(|m| m.to_str().is_ok_and(|m| m == "numpy"));
    if np_type && obj.hasattr("tolist")? {
        return plain(&obj.call_method0("tolist")?);
    }
    Ok(obj.clone())
}

/// Deep merge of `over` into `base`: dicts merge key by key, anything else (None included)
/// replaces.
pub fn merge(base: &Bound<'_, PyDict>, over: &Bound<'_, PyDict>) -> PyResult<()> {
    for (k, v) in over.iter() {
        if let (Ok(o), Some(b)) = (v.downcast::<PyDict>(), base.get_item(&k)?) {
            if let Ok(b) = b.downcast::<PyDict>() {
                merge(b, o)?;
                continue;
            }
        }
        base.set_item(k, v)?;
    }
    Ok(())
}

/// Reads a typed struct from a Python object (see the module docs); errors are located
/// under `at` (e.g. `params`), as `uam_gym.ConfigError`.
pub fn read<T: DeserializeOwned + Serialize>(
    obj: &Bound<'_, PyAny>,
    at: &Loc,
) -> Result<T, ConfigError> {
    let obj = plain(obj).map_err(|e| ConfigError::parse(at.clone(), e.to_string()))?;
    let mut de = pythonize::Depythonizer::from_object(&obj);
    let value: T = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let shown = value_at(&obj, e.path()).map(|v| type_name(&v));
        path_error(
            e.path(),
            &user_terms(&e.inner().to_string(), shown.as_deref()),
        )
        .under(at)
    })?;
    // pythonize extracts numbers with Python's own conversions, which take `True` for 1:
    // a bool is only accepted where the struct has a bool.
    let read_back =
        serde_json::to_value(&value).map_err(|e| ConfigError::parse(at.clone(), e.to_string()))?;
    reject_bools_read_as_numbers(&obj, Some(&read_back), at.clone())?;
    Ok(value)
}

/// The value at a reader's `path` in `obj` (None where the path leaves it).
fn value_at<'py>(
    obj: &Bound<'py, PyAny>,
    path: &serde_path_to_error::Path,
) -> Option<Bound<'py, PyAny>> {
    use serde_path_to_error::Segment;
    let mut at = obj.clone();
    for seg in path.iter() {
        at = match seg {
            Segment::Seq { index } => at.get_item(*index).ok()?,
            Segment::Map { key } => at.get_item(key).ok()?,
            Segment::Enum { .. } | Segment::Unknown => at,
        };
    }
    Some(at)
}

/// A reader's complaint in the user's terms: Python's and serde's phrasings of a value of
/// the wrong type (`TypeError: must be real number, not str`, `expected either a str or dict
/// for enum`) become what was given and what is allowed.
fn user_terms(message: &str, given: Option<&str>) -> String {
    let got = given.unwrap_or("a value of another type");
    if let Some(rest) = message.strip_prefix("TypeError: must be real number, not ") {
        return format!("got {rest}: allowed a number");
    }
    if message.contains("cannot be interpreted as an integer") {
        return format!("got {got}: allowed an integer");
    }
    if message.contains("expected either a str or dict for enum") {
        return format!("got {got}: allowed a name (a str)");
    }
    if let Some(rest) = message.strip_prefix("TypeError: ") {
        return format!("got {got}: {rest}");
    }
    message.to_string()
}

/// The first Python bool in `obj` whose place in `read_back` (the struct it was read into,
/// serialised) holds anything but a bool, as an error at its location.
fn reject_bools_read_as_numbers(
    obj: &Bound<'_, PyAny>,
    read_back: Option<&serde_json::Value>,
    at: Loc,
) -> Result<(), ConfigError> {
    use serde_json::Value;
    if obj.is_instance_of::<PyBool>() {
        if matches!(read_back, Some(Value::Bool(_))) {
            return Ok(());
        }
        let shown = if obj.is_truthy().unwrap_or(false) {
            "True"
        } else {
            "False"
        };
        return Err(ConfigError::invalid(
            at,
            format!("got {shown}, a bool: allowed a number"),
        ));
    }
    if let Ok(d) = obj.downcast::<PyDict>() {
        for (k, v) in d.iter() {
            let key = k.str().map(|s| s.to_string()).unwrap_or_default();
            let inner = match read_back {
                Some(Value::Object(m)) => m.get(&key),
                _ => None,
            };
            reject_bools_read_as_numbers(&v, inner, at.clone().key(key))?;
        }
    } else if let Ok(l) = obj.downcast::<PyList>() {
        for (i, v) in l.iter().enumerate() {
            let inner = match read_back {
                Some(Value::Array(a)) => a.get(i),
                _ => None,
            };
            reject_bools_read_as_numbers(&v, inner, at.clone().index(i))?;
        }
    }
    Ok(())
}

/// A typed struct as Python objects (dicts, lists, floats; fixed-size arrays as lists too,
/// as JSON has them).
pub fn write<'py, T: Serialize>(py: Python<'py>, value: &T) -> PyResult<Bound<'py, PyAny>> {
    let obj = pythonize::pythonize(py, value)
        .map_err(|e| PyValueError::new_err(format!("could not convert to Python: {e}")))?;
    plain(&obj)
}

/// A dict for a settings argument named `name` (a `ConfigError` naming it otherwise).
pub fn dict_arg<'a, 'py>(
    obj: &'a Bound<'py, PyAny>,
    name: &str,
    allowed: &str,
) -> PyResult<&'a Bound<'py, PyDict>> {
    obj.downcast::<PyDict>().map_err(|_| {
        config_err(&ConfigError::invalid(
            name,
            format!("got {}: allowed {allowed}", type_name(obj)),
        ))
    })
}

/// The type name of `obj`, for messages.
pub fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into())
}

// ---------------------------------------------------------------------------------------
// Arrays (per-call inputs: a `ValueError`)

/// Any array-like of real numbers as `(shape, values in C order)`. Anything else (strings,
/// booleans, complex, objects, ragged lists) is a `ValueError` at `name`.
pub fn real_array(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Vec<usize>, Vec<f64>)> {
    fn read<T: numpy::Element + Copy + Into<f64>>(
        a: &Bound<'_, PyArrayDyn<T>>,
        name: &str,
    ) -> PyResult<(Vec<usize>, Vec<f64>)> {
        let ro = a
            .try_readonly()
            .map_err(|e| input_err(name, e.to_string()))?;
        let view = ro.as_array();
        Ok((
            view.shape().to_vec(),
            view.iter().map(|&x| x.into()).collect(),
        ))
    }
    if let Ok(a) = obj.downcast::<PyArrayDyn<f32>>() {
        return read(a, name);
    }
    if let Ok(a) = obj.downcast::<PyArrayDyn<f64>>() {
        return read(a, name);
    }
    let py = obj.py();
    let np = py.import("numpy")?;
    let arr = np
        .call_method1("asarray", (obj,))
        .map_err(|e| input_err(name, format!("is not an array of real numbers: {e}")))?;
    let dtype = arr.getattr("dtype")?;
    let kind: String = dtype.getattr("kind")?.extract()?;
    if !matches!(kind.as_str(), "f" | "i" | "u") {
        return Err(input_err(
            name,
            format!("has dtype {dtype}: allowed real numbers (a float or integer dtype)"),
        ));
    }
    let arr = arr.call_method1("astype", ("float64",))?;
    let a = arr
        .downcast::<PyArrayDyn<f64>>()
        .map_err(|e| input_err(name, e.to_string()))?;
    read(a, name)
}

/// A real array of exactly `shape` (a `ValueError` at `name` otherwise).
pub fn shaped(obj: &Bound<'_, PyAny>, name: &str, shape: &[usize]) -> PyResult<Vec<f64>> {
    let (got, v) = real_array(obj, name)?;
    if got != shape {
        return Err(input_err(
            name,
            format!(
                "has shape {}: allowed {}",
                fmt_shape(&got),
                fmt_shape(shape)
            ),
        ));
    }
    Ok(v)
}

/// A real vector of exactly `len` finite values.
pub fn finite_vec(obj: &Bound<'_, PyAny>, name: &str, len: usize) -> PyResult<Vec<f64>> {
    let v = shaped(obj, name, &[len])?;
    if let Some((k, x)) = first_non_finite(&v) {
        let e = ConfigError::not_finite(Loc::root().key(name).index(k), x);
        return Err(super::errors::raise(&e, crate::error::Category::Input));
    }
    Ok(v)
}

/// Index and value of the first NaN or infinite entry.
pub fn first_non_finite(v: &[f64]) -> Option<(usize, f64)> {
    v.iter().copied().enumerate().find(|(_, x)| !x.is_finite())
}

/// A shape as Python prints it: `(3,)`, `(2, 8)`.
pub fn fmt_shape(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|n| n.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// A finite 8-vector.
pub fn vec8(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec8> {
    Ok(Vec8::from_vec(finite_vec(obj, name, NDOF)?))
}

/// A float array of a Rust slice.
pub fn array1<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v)
}

// ---------------------------------------------------------------------------------------
// Metrics

fn channel_dict<'py>(py: Python<'py>, m: &BTreeMap<String, f64>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    // In channel order (x, y, z, ...) rather than the map's alphabetical order.
    for name in STATE_NAMES {
        if let Some(v) = m.get(name) {
            d.set_item(name, finite_or_none(*v))?;
        }
    }
    Ok(d)
}

/// One missing-value convention: a figure that does not exist (or is not a finite number)
/// is `None`, never NaN.
fn finite_or_none(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// The §7 metrics as a dict; a figure that does not exist is `None` (no NaN in the dict).
pub fn metrics_dict<'py>(py: Python<'py>, m: &Metrics) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("steady_state_rmse", channel_dict(py, &m.steady_state_rmse)?)?;
    d.set_item("steady_state_std", channel_dict(py, &m.steady_state_std)?)?;
    d.set_item("steady_state_peak", channel_dict(py, &m.steady_state_peak)?)?;
    d.set_item(
        "convergence_time_s",
        m.convergence_time_s.and_then(finite_or_none),
    )?;
    d.set_item("convergence_tol", finite_or_none(m.convergence_tol))?;
    d.set_item(
        "max_abs_eps1_at_ta",
        m.max_abs_eps1_at_ta.and_then(finite_or_none),
    )?;
    d.set_item("estimation_rmse", channel_dict(py, &m.estimation_rmse)?)?;
    d.set_item("effort_rms", channel_dict(py, &m.effort_rms)?)?;
    d.set_item("effort_peak", channel_dict(py, &m.effort_peak)?)?;
    d.set_item("rules_added", m.rules_added)?;
    d.set_item("rule_count", m.rule_count)?;
    d.set_item("t_end", m.t_end)?;
    d.set_item("terminated", m.terminated.map(|t| t.as_str()))?;
    // Actuation figures, present only with an actuation model (the ideal plant's dict stays
    // as it was, like the serde form of `reproduce`'s summary, which skips them).
    for (key, v) in [
        (
            "actuator_saturation_fraction",
            m.actuator_saturation_fraction,
        ),
        ("rotor_thrust_rms", m.rotor_thrust_rms),
        ("rotor_thrust_peak", m.rotor_thrust_peak),
        ("rotor_power_proxy", m.rotor_power_proxy),
    ] {
        if let Some(v) = v {
            d.set_item(key, finite_or_none(v))?;
        }
    }
    Ok(d)
}
