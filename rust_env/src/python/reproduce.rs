//! The paper's reproduction (`uam-gym reproduce`, [`crate::reproduce`]): runs, traces,
//! summary, Table I and the written files, with the interpreter released.

use std::io::ErrorKind;
use std::path::PathBuf;

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyPermissionError, PyRuntimeError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyList, PyString};

use super::conversions::{read, type_name};
use super::errors::{config_err, guard};
use super::scenario::{scenario_arg, PyScenario};
use crate::error::Loc;
use crate::reproduce::{self as rep, Options, ReproduceError, Reproduction, Trace};
use crate::scenario::PRESETS;
use crate::types::{Vec8, NDOF};
use crate::{ConfigError, Scenario};

fn reproduce_err(e: ReproduceError) -> PyErr {
    let msg = e.to_string();
    match e {
        ReproduceError::Config(c) => config_err(&c),
        // In the user's terms: the file and what is wrong with it, not the OS's error code.
        ReproduceError::Io { path, source } => {
            let path = path.display();
            match source.kind() {
                ErrorKind::NotFound => {
                    PyFileNotFoundError::new_err(format!("{path}: no such file or directory"))
                }
                ErrorKind::PermissionDenied => {
                    PyPermissionError::new_err(format!("{path}: permission denied"))
                }
                kind => PyOSError::new_err(format!("{path}: {kind}")),
            }
        }
        ReproduceError::Serialise { .. } => PyRuntimeError::new_err(msg),
    }
}

/// The base scenario: the paper's (None), a `Scenario`, a preset name, a scenario dict
/// (read once over its preset, as `Scenario(...)` reads it), or a TOML/JSON file's path.
fn base_scenario(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Scenario> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(Scenario::paper());
    };
    let preset = obj
        .extract::<String>()
        .is_ok_and(|n| PRESETS.contains(&n.as_str()));
    if preset || obj.is_instance_of::<PyDict>() || obj.is_instance_of::<PyScenario>() {
        return Ok(scenario_arg(obj)?.into_inner());
    }
    let path: PathBuf = obj.extract().map_err(|_| {
        config_err(&ConfigError::invalid(
            "scenario",
            format!(
                "got {}: allowed a scenario dict or the path of a TOML/JSON file",
                type_name(obj)
            ),
        ))
    })?;
    rep::load_scenario_file(&path).map_err(reproduce_err)
}

/// Estimator names from a list or tuple of strings (a bare string is refused: it
/// would read as a list of letters).
fn estimator_list(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<crate::EstimatorKind>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(rep::DEFAULT_ESTIMATORS.to_vec());
    };
    let wrong = || {
        config_err(&ConfigError::invalid(
            "estimators",
            format!(
                "got {}: allowed a list of names from {}",
                type_name(obj),
                crate::EstimatorKind::ALL.map(|k| k.as_str()).join(", ")
            ),
        ))
    };
    if obj.is_instance_of::<PyString>() {
        return Err(wrong());
    }
    let names: Vec<String> = obj.extract().map_err(|_| wrong())?;
    names
        .iter()
        .map(|n| rep::parse_estimator(n).map_err(|e| config_err(&e)))
        .collect()
}

fn rows<'py>(py: Python<'py>, v: &[Vec8]) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((v.len(), NDOF), |(i, j)| v[i][j]).into_pyarray(py)
}

fn trace_dict<'py>(py: Python<'py>, tr: &Trace) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t", PyArray1::from_slice(py, &tr.t))?;
    for (name, v) in Trace::GROUPS.iter().zip(tr.groups()) {
        d.set_item(*name, rows(py, v))?;
    }
    let rules: Vec<i64> = tr.rules.iter().map(|&r| r as i64).collect();
    d.set_item("rules", PyArray1::from_vec(py, rules))?;
    Ok(d)
}

fn json_loads<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

fn result_dict<'py>(
    py: Python<'py>,
    rep: &Reproduction,
    summary: &str,
    files: &[PathBuf],
) -> PyResult<Bound<'py, PyDict>> {
    let traces = PyDict::new(py);
    let rule_bases = PyDict::new(py);
    for r in &rep.runs {
        let name = r.kind.as_str();
        traces.set_item(name, trace_dict(py, &r.trace)?)?;
        if let Some(rules) = &r.rule_base {
            let text = serde_json::to_string(rules).map_err(|e| {
                PyRuntimeError::new_err(format!("could not serialise the rule base: {e}"))
            })?;
            rule_bases.set_item(name, json_loads(py, &text)?)?;
        }
    }
    let d = PyDict::new(py);
    d.set_item("summary", json_loads(py, summary)?)?;
    d.set_item("table_i", rep.table_i())?;
    d.set_item("report", PyList::new(py, rep.report_lines())?)?;
    d.set_item("traces", traces)?;
    d.set_item("rule_bases", rule_bases)?;
    let files: Vec<String> = files.iter().map(|p| p.display().to_string()).collect();
    d.set_item("files", PyList::new(py, files)?)?;
    Ok(d)
}

/// The paper's comparison (what the `uam-reproduce` binary does): the scenario run once
/// per estimator with the nominal controller, the interpreter released meanwhile.
///
/// `scenario` is a scenario dict, the path of a TOML/JSON file, or None for the paper's;
/// `duration`, `s_hold` and `post_ta` ("hold" or "literal") override it; `estimators`
/// is a list of names (default `["kfri", "tsk"]`). With `out`, writes `table_i.md`,
/// `<estimator>.csv`, `<estimator>_rules.json` and `summary.json` there.
///
/// Returns a dict: `summary` (the content of `summary.json`), `table_i` (markdown, or
/// None unless both kfri and tsk ran), `report` (one line per run), `traces` (per
/// estimator: `t` (n,), `xi`, `xi_d`, `d`, `d_hat`, `tau` (n, 8), `rules` (n,), every
/// 10th control update), `rule_bases` (per TSK-based estimator) and `files` (written).
#[pyfunction]
#[pyo3(signature = (out=None, *, duration=None, s_hold=None, post_ta=None, estimators=None, scenario=None))]
fn reproduce<'py>(
    py: Python<'py>,
    out: Option<PathBuf>,
    duration: Option<&Bound<'py, PyAny>>,
    s_hold: Option<&Bound<'py, PyAny>>,
    post_ta: Option<&str>,
    estimators: Option<&Bound<'py, PyAny>>,
    scenario: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let opts = Options {
            duration: duration.map(|d| number(d, "sim.duration")).transpose()?,
            s_hold: s_hold.map(|s| number(s, "controller.s_hold")).transpose()?,
            post_ta: post_ta
                .map(rep::parse_post_ta)
                .transpose()
                .map_err(|e| config_err(&e))?,
            estimators: estimator_list(estimators)?,
        };
        let base = base_scenario(scenario)?;
        let (rep, summary, files) = py
            .detach(|| -> Result<_, ReproduceError> {
                let rep = rep::run(base, &opts)?;
                let summary = rep.summary_json()?;
                let files = match &out {
                    Some(dir) => rep::write_outputs(dir, &rep)?,
                    None => Vec::new(),
                };
                Ok((rep, summary, files))
            })
            .map_err(reproduce_err)?;
        result_dict(py, &rep, &summary, &files)
    })
}

/// A number for the scenario field `field` (a bool is refused: Python's `True` is an int).
fn number(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<f64> {
    if obj.is_instance_of::<PyBool>() {
        return Err(config_err(&ConfigError::invalid(
            field,
            "got a bool: allowed a number",
        )));
    }
    read::<f64>(obj, &Loc::from(field)).map_err(|e| config_err(&e))
}

/// Registers `reproduce`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(reproduce, m)?)
}
