//! Scenarios: `_core.Scenario`, a validated scenario object, and the bare scenario run.
//!
//! A `Scenario` is read once from Python objects over a named preset (see
//! [`crate::scenario`]) and validated once, at construction; environments, batches and
//! `run_scenario` take it as is, so nothing downstream validates it again.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use super::conversions::{dict_arg, merge, metrics_dict, plain, read, type_name, write};
use super::errors::{config_err, guard};
use crate::controller::Overrides;
use crate::error::{ConfigError, Loc};
use crate::scenario::{Scenario, ValidScenario, PRESETS};
use crate::sim::Sim;

/// A validated scenario. `Scenario(spec="paper", overlay=None)`: `spec` is a preset name
/// (`PRESETS`), a scenario dict (partial: merged onto the preset its `"name"` selects, the
/// paper's by default) or another `Scenario`; `overlay`, a dict deep-merged on top (how the
/// environments' keywords reach the scenario). Errors raise `ConfigError` with `.loc` in the
/// scenario (`("controller", "t_a")`). Pickles, compares by value.
#[pyclass(module = "uam_gym._core", name = "Scenario", frozen, eq)]
#[derive(Debug, Clone, PartialEq)]
pub struct PyScenario {
    /// The validated scenario.
    pub inner: ValidScenario,
}

fn preset_names() -> String {
    PRESETS
        .iter()
        .map(|n| format!("'{n}'"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A user's value as the message quotes it: a string in quotes (cut at 40 characters), else
/// its type.
fn shown(obj: &Bound<'_, PyAny>) -> String {
    match obj.extract::<String>() {
        Ok(name) => {
            let cut: String = name.chars().take(40).collect();
            let more = if cut.len() < name.len() { "..." } else { "" };
            format!("'{cut}{more}'")
        }
        Err(_) => type_name(obj),
    }
}

/// The scenario `spec` and `overlay` describe (see [`PyScenario`]), read and validated once.
pub fn scenario_from(
    spec: &Bound<'_, PyAny>,
    overlay: Option<&Bound<'_, PyAny>>,
) -> PyResult<ValidScenario> {
    let overlay = overlay.filter(|o| !o.is_none());
    if let Ok(s) = spec.downcast::<PyScenario>() {
        if overlay.is_none() {
            return Ok(s.get().inner.clone());
        }
    }
    let py = spec.py();
    let doc = if let Ok(s) = spec.downcast::<PyScenario>() {
        write(py, &*s.get().inner)?.downcast_into::<PyDict>()?
    } else if let Ok(name) = spec.extract::<String>() {
        let Some(preset) = Scenario::preset(&name) else {
            return Err(config_err(&ConfigError::invalid(
                "scenario",
                format!(
                    "got {}: allowed {} or a scenario dict",
                    shown(spec),
                    preset_names()
                ),
            )));
        };
        write(py, &preset)?.downcast_into::<PyDict>()?
    } else if let Ok(d) = spec.downcast::<PyDict>() {
        let name = match d.get_item("name")? {
            None => None,
            Some(n) => match n.extract::<String>() {
                Ok(n) if Scenario::preset(&n).is_some() => Some(n),
                // A name the presets do not have would silently run the paper's scenario.
                _ => {
                    return Err(config_err(&ConfigError::invalid(
                        "scenario.name",
                        format!(
                            "got {}: allowed {} (a dict without \"name\" is read over 'paper')",
                            shown(&n),
                            preset_names()
                        ),
                    )))
                }
            },
        };
        let base = write(py, &Scenario::base_for(name.as_deref()))?.downcast_into::<PyDict>()?;
        merge(&base, plain(d.as_any())?.downcast::<PyDict>()?)?;
        base
    } else {
        return Err(config_err(&ConfigError::invalid(
            "scenario",
            format!(
                "got {}: allowed {} or a scenario dict",
                type_name(spec),
                preset_names()
            ),
        )));
    };
    if let Some(o) = overlay {
        let o = dict_arg(o, "overlay", "a dict")?;
        merge(&doc, plain(o.as_any())?.downcast::<PyDict>()?)?;
    }
    let sc: Scenario = read(doc.as_any(), &Loc::root()).map_err(|e| config_err(&e))?;
    sc.validated().map_err(|e| config_err(&e))
}

/// The scenario of an argument that may be a `Scenario` (taken as is) or anything
/// `Scenario(spec)` takes.
pub fn scenario_arg(obj: &Bound<'_, PyAny>) -> PyResult<ValidScenario> {
    scenario_from(obj, None)
}

#[pymethods]
impl PyScenario {
    #[new]
    #[pyo3(signature = (spec=None, overlay=None))]
    fn new(spec: Option<&Bound<'_, PyAny>>, overlay: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        guard(|| {
            let inner = match spec.filter(|s| !s.is_none()) {
                Some(s) => scenario_from(s, overlay)?,
                None => {
                    let py = overlay.map(|o| o.py());
                    match (py, overlay) {
                        (Some(py), Some(o)) => {
                            let paper = "paper".into_pyobject(py)?.into_any();
                            scenario_from(&paper, Some(o))?
                        }
                        _ => ValidScenario::paper(),
                    }
                }
            };
            Ok(PyScenario { inner })
        })
    }

    /// The scenario as a dict in the core's schema (every field).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        write(py, &*self.inner)
    }

    /// The scenario as JSON text (for files).
    fn to_json(&self) -> PyResult<String> {
        self.inner.to_json_string().map_err(|e| config_err(&e))
    }

    /// The scenario as TOML text (for files).
    fn to_toml(&self) -> PyResult<String> {
        self.inner.to_toml_string().map_err(|e| config_err(&e))
    }

    /// The scenario's name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// The scenario's own seed.
    #[getter]
    fn seed(&self) -> u64 {
        self.inner.seed
    }

    /// The episode length, s.
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.sim.duration
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario(name={:?}, seed={})",
            self.inner.name, self.inner.seed
        )
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let cls = py.get_type::<PyScenario>();
        let args = PyTuple::new(py, [self.to_dict(py)?])?;
        PyTuple::new(py, [cls.into_any(), args.into_any()])
    }
}

/// The JSON of a named preset (for files and tools that read JSON; the environments take
/// `Scenario(name)`).
#[pyfunction]
fn default_scenario(name: &str) -> PyResult<String> {
    guard(|| {
        let sc = ValidScenario::preset(name).ok_or_else(|| {
            config_err(&ConfigError::invalid(
                "scenario",
                format!("unknown scenario {name:?}: allowed {}", preset_names()),
            ))
        })?;
        sc.to_json_string().map_err(|e| config_err(&e))
    })
}

/// Runs a scenario (a `Scenario`, a preset name or a scenario dict) to its end with the
/// nominal controller (no agent) and returns the §7 metrics as a dict: the reference the
/// environments' zero action must reproduce. The seed defaults to the scenario's own.
#[pyfunction]
#[pyo3(signature = (scenario, seed=None))]
fn run_scenario<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    seed: Option<u64>,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let sc = scenario_arg(scenario)?;
        let mut sim = Sim::from_valid(&sc, seed.unwrap_or(sc.seed));
        let ov = Overrides::nominal(&sc.controller);
        let m = py
            .detach(|| sim.run(&ov, |_| {}))
            .map_err(|e| config_err(&e))?;
        metrics_dict(py, &m)
    })
}

/// Registers the scenario class and functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyScenario>()?;
    m.add_function(wrap_pyfunction!(default_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(run_scenario, m)?)?;
    m.add("PRESETS", PRESETS.to_vec())?;
    Ok(())
}
