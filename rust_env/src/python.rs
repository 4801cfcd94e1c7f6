//! PyO3 bindings: the extension module `uam_gym._core` (feature `python`).
//!
//! Everything the Python package needs and nothing more: the plant's `M`, `C xi_dot`, `G`
//! for cross-checks, the default scenarios, a bare scenario run, and [`AgentEnv`] /
//! [`AgentBatch`] wrapped for the environments. The Python layer builds configurations; the
//! Rust validation speaks for bad values through `ConfigError` (a `ValueError`).
//!
//! Robustness: every entry point runs inside [`guard`], which turns a Rust panic into a
//! `RuntimeError`, so no `PanicException` reaches Python; user input is checked before it is
//! used, so a panic would be a bug.

use std::collections::BTreeMap;
use std::panic::{catch_unwind, AssertUnwindSafe};

use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray1, PyArrayDyn, PyArrayMethods, PyReadonlyArray1, PyReadwriteArray1,
    PyReadwriteArray2,
};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

use crate::agent::{
    ActionMode, AgentBatch, AgentConfig, AgentEnv, AgentError, Autoreset, BatchOut, RewardWeights,
    DEFAULT_AUTHORITY, DEFAULT_GAIN_RANGE, D_HAT_SCALE, EPS1_SCALE, EPS2_SCALE, ERR_CLIP, INFO_LEN,
    OBS_CLIP, OBS_DIM,
};
use crate::controller::Overrides;
use crate::error::check;
use crate::metrics::Metrics;
use crate::plant::{BodyParams, Plant, State};
use crate::scenario::Scenario;
use crate::sim::Sim;
use crate::types::{Vec8, NDOF, STATE_NAMES};

create_exception!(
    uam_gym,
    ConfigError,
    PyValueError,
    "An invalid configuration value. The message starts with the dotted field path (also in \
     the attribute `field`) and states the allowed range."
);

fn config_err(e: &crate::ConfigError) -> PyErr {
    let err = ConfigError::new_err(e.to_string());
    Python::attach(|py| {
        let _ = err.value(py).setattr("field", e.field());
    });
    err
}

fn agent_err(e: AgentError) -> PyErr {
    match e {
        AgentError::Config(c) if c.field().starts_with("action") => {
            PyValueError::new_err(c.to_string())
        }
        AgentError::Config(c) => config_err(&c),
        AgentError::NeedsReset(m) => PyRuntimeError::new_err(m),
    }
}

/// Runs `f`, turning a panic into a `RuntimeError` (never a `PanicException`).
fn guard<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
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

// ---------------------------------------------------------------------------------------
// Input conversion

/// Any array-like of real numbers as `(shape, values in C order)`. Anything else (strings,
/// booleans, complex, objects, ragged lists) is a `ValueError` naming `name`.
fn real_array(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Vec<usize>, Vec<f64>)> {
    fn read<T: numpy::Element + Copy + Into<f64>>(
        a: &Bound<'_, PyArrayDyn<T>>,
        name: &str,
    ) -> PyResult<(Vec<usize>, Vec<f64>)> {
        let ro = a
            .try_readonly()
            .map_err(|e| PyValueError::new_err(format!("{name}: {e}")))?;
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
    let arr = np.call_method1("asarray", (obj,)).map_err(|e| {
        PyValueError::new_err(format!("{name} is not an array of real numbers: {e}"))
    })?;
    let kind: String = arr
        .getattr("dtype")
        .and_then(|d| d.getattr("kind"))
        .and_then(|k| k.extract())
        .unwrap_or_default();
    if !matches!(kind.as_str(), "f" | "i" | "u") {
        let dtype = arr
            .getattr("dtype")
            .map(|d| d.to_string())
            .unwrap_or_default();
        return Err(PyValueError::new_err(format!(
            "{name} has dtype {dtype}: allowed real numbers (a float or integer dtype)"
        )));
    }
    let arr = arr.call_method1("astype", ("float64",))?;
    let a = arr
        .downcast::<PyArrayDyn<f64>>()
        .map_err(|e| PyValueError::new_err(format!("{name}: {e}")))?;
    read(a, name)
}

/// A real vector of exactly `len` finite values.
fn finite_vec(obj: &Bound<'_, PyAny>, name: &str, len: usize) -> PyResult<Vec<f64>> {
    let (shape, v) = real_array(obj, name)?;
    if shape != [len] {
        return Err(PyValueError::new_err(format!(
            "{name} has shape {}: allowed ({len},)",
            fmt_shape(&shape)
        )));
    }
    if let Some((k, x)) = first_non_finite(&v) {
        return Err(PyValueError::new_err(format!(
            "{name}[{k}] = {x} is not finite: allowed a finite number"
        )));
    }
    Ok(v)
}

/// Index and value of the first NaN or infinite entry.
fn first_non_finite(v: &[f64]) -> Option<(usize, f64)> {
    v.iter().copied().enumerate().find(|(_, x)| !x.is_finite())
}

fn fmt_shape(shape: &[usize]) -> String {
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

fn vec8(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec8> {
    Ok(Vec8::from_vec(finite_vec(obj, name, NDOF)?))
}

/// A number for configuration field `field` (a `ConfigError` otherwise).
fn config_number(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<f64> {
    if obj.is_instance_of::<pyo3::types::PyBool>() {
        return Err(config_err(&crate::ConfigError::invalid(
            field,
            "got a bool: allowed a number",
        )));
    }
    obj.extract::<f64>().map_err(|_| {
        config_err(&crate::ConfigError::invalid(
            field,
            format!("got {}: allowed a number", type_name(obj)),
        ))
    })
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into())
}

/// A vector of `N` numbers for configuration field `field` (NaN allowed here: validation
/// names it).
fn config_array<const N: usize>(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<[f64; N]> {
    let (shape, v) = real_array(obj, field).map_err(|e| {
        config_err(&crate::ConfigError::invalid(
            field,
            Python::attach(|py| e.value(py).to_string()),
        ))
    })?;
    if shape != [N] {
        return Err(config_err(&crate::ConfigError::invalid(
            field,
            format!("has shape {}: allowed ({N},)", fmt_shape(&shape)),
        )));
    }
    let mut out = [0.0; N];
    out.copy_from_slice(&v);
    Ok(out)
}

const BODY_FIELDS: &str = "m_u, i_b, m_1, m_2, l_1, l_2, r_0, g";

/// Body parameters from a dict of `BodyParams` fields; missing keys take the paper's values.
fn body_params(params: Option<&Bound<'_, PyAny>>) -> PyResult<BodyParams> {
    let mut p = BodyParams::default();
    let Some(obj) = params else {
        return Ok(p);
    };
    if obj.is_none() {
        return Ok(p);
    }
    let dict = obj.downcast::<PyDict>().map_err(|_| {
        config_err(&crate::ConfigError::invalid(
            "params",
            format!(
                "got {}: allowed a dict with keys {BODY_FIELDS}",
                type_name(obj)
            ),
        ))
    })?;
    for (k, v) in dict.iter() {
        let key: String = k.extract().map_err(|_| {
            config_err(&crate::ConfigError::invalid(
                "params",
                format!("keys must be strings: allowed {BODY_FIELDS}"),
            ))
        })?;
        let field = format!("params.{key}");
        match key.as_str() {
            "m_u" => p.m_u = config_number(&v, &field)?,
            "m_1" => p.m_1 = config_number(&v, &field)?,
            "m_2" => p.m_2 = config_number(&v, &field)?,
            "l_1" => p.l_1 = config_number(&v, &field)?,
            "l_2" => p.l_2 = config_number(&v, &field)?,
            "g" => p.g = config_number(&v, &field)?,
            "i_b" => p.i_b = config_array::<3>(&v, &field)?,
            "r_0" => p.r_0 = config_array::<3>(&v, &field)?,
            _ => {
                return Err(config_err(&crate::ConfigError::invalid(
                    field,
                    format!("unknown body parameter: allowed {BODY_FIELDS}"),
                )))
            }
        }
    }
    p.validate("params").map_err(|e| config_err(&e))?;
    Ok(p)
}

fn body_params_dict<'py>(py: Python<'py>, p: &BodyParams) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("m_u", p.m_u)?;
    d.set_item("i_b", p.i_b.to_vec())?;
    d.set_item("m_1", p.m_1)?;
    d.set_item("m_2", p.m_2)?;
    d.set_item("l_1", p.l_1)?;
    d.set_item("l_2", p.l_2)?;
    d.set_item("r_0", p.r_0.to_vec())?;
    d.set_item("g", p.g)?;
    Ok(d)
}

fn parse_scenario(json: &str) -> PyResult<Scenario> {
    Scenario::from_json_str(json).map_err(|e| config_err(&e))
}

// ---------------------------------------------------------------------------------------
// Output conversion

fn channel_dict<'py>(py: Python<'py>, m: &BTreeMap<String, f64>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    // In channel order (x, y, z, ...) rather than the map's alphabetical order.
    for name in STATE_NAMES {
        if let Some(v) = m.get(name) {
            d.set_item(name, *v)?;
        }
    }
    Ok(d)
}

/// The §7 metrics as a dict (NaN stays NaN; absent values are None).
fn metrics_dict<'py>(py: Python<'py>, m: &Metrics) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("steady_state_rmse", channel_dict(py, &m.steady_state_rmse)?)?;
    d.set_item("steady_state_std", channel_dict(py, &m.steady_state_std)?)?;
    d.set_item("steady_state_peak", channel_dict(py, &m.steady_state_peak)?)?;
    d.set_item("convergence_time_s", m.convergence_time_s)?;
    d.set_item("convergence_tol", m.convergence_tol)?;
    d.set_item("max_abs_eps1_at_ta", m.max_abs_eps1_at_ta)?;
    d.set_item("estimation_rmse", channel_dict(py, &m.estimation_rmse)?)?;
    d.set_item("effort_rms", channel_dict(py, &m.effort_rms)?)?;
    d.set_item("effort_peak", channel_dict(py, &m.effort_peak)?)?;
    d.set_item("rules_added", m.rules_added)?;
    d.set_item("rule_count", m.rule_count)?;
    d.set_item("t_end", m.t_end)?;
    d.set_item("terminated", m.terminated.map(|t| t.as_str()))?;
    Ok(d)
}

/// The per-step info dict of one environment.
fn info_dict<'py>(py: Python<'py>, env: &AgentEnv) -> PyResult<Bound<'py, PyDict>> {
    let mut buf = [0.0; INFO_LEN];
    env.info(&mut buf);
    let d = PyDict::new(py);
    for (row, key) in ["eps1", "eps2", "d", "d_hat", "tau"].iter().enumerate() {
        d.set_item(
            *key,
            PyArray1::from_slice(py, &buf[row * NDOF..(row + 1) * NDOF]),
        )?;
    }
    d.set_item("rule_count", env.rule_count())?;
    Ok(d)
}

fn obs_array<'py>(py: Python<'py>, env: &AgentEnv) -> Bound<'py, PyArray1<f32>> {
    let mut obs = [0.0f32; OBS_DIM];
    env.observe(&mut obs);
    PyArray1::from_slice(py, &obs)
}

// ---------------------------------------------------------------------------------------
// Plant functions

/// `M(xi)`, the 8x8 mass matrix of the bodies `params` (dict of body parameters; missing keys
/// take the paper's values).
#[pyfunction]
#[pyo3(signature = (xi, params=None))]
fn mass_matrix<'py>(
    py: Python<'py>,
    xi: &Bound<'py, PyAny>,
    params: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    guard(|| {
        let xi = vec8(xi, "xi")?;
        let plant = Plant::new(body_params(params)?);
        let m = plant.dynamics(&xi, &Vec8::zeros()).m;
        Ok(Array2::from_shape_fn((NDOF, NDOF), |(i, j)| m[(i, j)]).into_pyarray(py))
    })
}

/// `C(xi, xi_dot) xi_dot`, the Coriolis and centrifugal generalised force (8,).
#[pyfunction]
#[pyo3(signature = (xi, xi_dot, params=None))]
fn coriolis<'py>(
    py: Python<'py>,
    xi: &Bound<'py, PyAny>,
    xi_dot: &Bound<'py, PyAny>,
    params: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    guard(|| {
        let (xi, xi_dot) = (vec8(xi, "xi")?, vec8(xi_dot, "xi_dot")?);
        let plant = Plant::new(body_params(params)?);
        Ok(PyArray1::from_slice(
            py,
            plant.dynamics(&xi, &xi_dot).h.as_slice(),
        ))
    })
}

/// `G(xi)`, the gravity generalised force (8,).
#[pyfunction]
#[pyo3(signature = (xi, params=None))]
fn gravity<'py>(
    py: Python<'py>,
    xi: &Bound<'py, PyAny>,
    params: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    guard(|| {
        let xi = vec8(xi, "xi")?;
        let plant = Plant::new(body_params(params)?);
        Ok(PyArray1::from_slice(
            py,
            plant.dynamics(&xi, &Vec8::zeros()).g.as_slice(),
        ))
    })
}

/// Total mechanical energy `T + V`, J.
#[pyfunction]
#[pyo3(signature = (xi, xi_dot, params=None))]
fn energy(
    xi: &Bound<'_, PyAny>,
    xi_dot: &Bound<'_, PyAny>,
    params: Option<&Bound<'_, PyAny>>,
) -> PyResult<f64> {
    guard(|| {
        let (xi, xi_dot) = (vec8(xi, "xi")?, vec8(xi_dot, "xi_dot")?);
        let plant = Plant::new(body_params(params)?);
        Ok(plant.energy(&State { xi, xi_dot }))
    })
}

/// `xi_ddot = M^-1 (f - C xi_dot - G)` for the total generalised force `f` (8,).
#[pyfunction]
#[pyo3(signature = (xi, xi_dot, f, params=None))]
fn forward_dynamics<'py>(
    py: Python<'py>,
    xi: &Bound<'py, PyAny>,
    xi_dot: &Bound<'py, PyAny>,
    f: &Bound<'py, PyAny>,
    params: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    guard(|| {
        let (xi, xi_dot, f) = (vec8(xi, "xi")?, vec8(xi_dot, "xi_dot")?, vec8(f, "f")?);
        let plant = Plant::new(body_params(params)?);
        let acc = plant.acceleration(&xi, &xi_dot, &f).ok_or_else(|| {
            PyValueError::new_err("xi: the mass matrix is not numerically positive definite here")
        })?;
        Ok(PyArray1::from_slice(py, acc.as_slice()))
    })
}

// ---------------------------------------------------------------------------------------
// Scenarios

/// The JSON of a named scenario: `"paper"` (section IV-A, no randomness) or `"randomized"`
/// (the seeded training/evaluation family).
#[pyfunction]
fn default_scenario(name: &str) -> PyResult<String> {
    guard(|| match name {
        "paper" => Ok(Scenario::paper().to_json_string()),
        "randomized" => Ok(Scenario::randomized().to_json_string()),
        _ => Err(config_err(&crate::ConfigError::invalid(
            "scenario",
            format!("unknown scenario {name:?}: allowed \"paper\", \"randomized\""),
        ))),
    })
}

/// Validates a scenario's JSON (raises `ConfigError`) and returns it normalised.
#[pyfunction]
fn validate_scenario(json: &str) -> PyResult<String> {
    guard(|| Ok(parse_scenario(json)?.to_json_string()))
}

/// Runs a scenario to its end with the nominal controller (no agent) and returns the §7
/// metrics as a dict: the reference the environments' zero action must reproduce. The seed
/// defaults to the scenario's own.
#[pyfunction]
#[pyo3(signature = (json, seed=None))]
fn run_scenario<'py>(
    py: Python<'py>,
    json: &str,
    seed: Option<u64>,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let sc = parse_scenario(json)?;
        let mut sim = Sim::with_seed(&sc, seed.unwrap_or(sc.seed)).map_err(|e| config_err(&e))?;
        let ov = Overrides::nominal(&sc.controller);
        let m = py
            .detach(|| sim.run(&ov, |_| {}))
            .map_err(|e| config_err(&e))?;
        metrics_dict(py, &m)
    })
}

// ---------------------------------------------------------------------------------------
// Agent configuration

const REWARD_KEYS: &str = "eps1, eps2, action, termination";

/// The agent configuration as JSON, from the environments' keywords. Values are checked for
/// type and finiteness here; ranges are checked against the scenario by `AgentEnv` /
/// `AgentBatch`.
#[pyfunction]
#[pyo3(signature = (mode, agent_period, authority=None, gain_range=None, reward_weights=None))]
fn make_agent_config(
    mode: &str,
    agent_period: &Bound<'_, PyAny>,
    authority: Option<&Bound<'_, PyAny>>,
    gain_range: Option<&Bound<'_, PyAny>>,
    reward_weights: Option<&Bound<'_, PyAny>>,
) -> PyResult<String> {
    guard(|| {
        let mut cfg = AgentConfig {
            mode: match mode {
                "residual" => ActionMode::Residual,
                "gains" => ActionMode::Gains,
                _ => {
                    return Err(config_err(&crate::ConfigError::invalid(
                        "mode",
                        format!("unknown mode {mode:?}: allowed \"residual\", \"gains\""),
                    )))
                }
            },
            agent_period: config_number(agent_period, "agent_period")?,
            ..AgentConfig::default()
        };
        if let Some(a) = authority.filter(|a| !a.is_none()) {
            cfg.authority = config_array::<NDOF>(a, "authority")?;
        }
        if let Some(g) = gain_range.filter(|g| !g.is_none()) {
            cfg.gain_range = config_array::<3>(g, "gain_range")?;
        }
        if let Some(w) = reward_weights.filter(|w| !w.is_none()) {
            let dict = w.downcast::<PyDict>().map_err(|_| {
                config_err(&crate::ConfigError::invalid(
                    "reward_weights",
                    format!(
                        "got {}: allowed a dict with keys {REWARD_KEYS}",
                        type_name(w)
                    ),
                ))
            })?;
            let mut rw = RewardWeights::default();
            for (k, v) in dict.iter() {
                let key: String = k.extract().unwrap_or_else(|_| k.to_string());
                let field = format!("reward_weights.{key}");
                let x = match key.as_str() {
                    "eps1" => &mut rw.eps1,
                    "eps2" => &mut rw.eps2,
                    "action" => &mut rw.action,
                    "termination" => &mut rw.termination,
                    _ => {
                        return Err(config_err(&crate::ConfigError::invalid(
                            field,
                            format!("unknown reward weight: allowed {REWARD_KEYS}"),
                        )))
                    }
                };
                *x = config_number(&v, &field)?;
            }
            cfg.reward_weights = rw;
        }
        // Finiteness here (JSON cannot carry NaN); ranges against the scenario later.
        let w = &cfg.reward_weights;
        let named = [
            ("agent_period".to_string(), cfg.agent_period),
            ("reward_weights.eps1".into(), w.eps1),
            ("reward_weights.eps2".into(), w.eps2),
            ("reward_weights.action".into(), w.action),
            ("reward_weights.termination".into(), w.termination),
        ];
        let arrays = cfg
            .authority
            .iter()
            .enumerate()
            .map(|(k, v)| (format!("authority[{k}]"), *v))
            .chain(
                cfg.gain_range
                    .iter()
                    .enumerate()
                    .map(|(k, v)| (format!("gain_range[{k}]"), *v)),
            );
        for (field, v) in named.into_iter().chain(arrays) {
            check::finite(&field, v).map_err(|e| config_err(&e))?;
        }
        serde_json::to_string(&cfg).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    })
}

fn parse_agent_config(json: &str) -> PyResult<AgentConfig> {
    serde_json::from_str(json).map_err(|e| {
        config_err(&crate::ConfigError::Parse(format!(
            "agent config (use make_agent_config): {e}"
        )))
    })
}

fn termination_name(env: &AgentEnv) -> Option<&'static str> {
    env.termination().map(|t| t.as_str())
}

// ---------------------------------------------------------------------------------------
// One environment

/// One agent environment (see `uam_env::agent`): `reset`, `step`, observation, reward and
/// info in Rust. Pickles by replaying the episode's actions from its seed.
#[pyclass(module = "uam_gym._core", name = "AgentEnv")]
struct PyAgentEnv {
    inner: AgentEnv,
}

#[pymethods]
impl PyAgentEnv {
    #[new]
    fn new(config_json: &str, scenario_json: &str) -> PyResult<Self> {
        guard(|| {
            let cfg = parse_agent_config(config_json)?;
            let sc = parse_scenario(scenario_json)?;
            let mut inner = AgentEnv::new(cfg, &sc).map_err(|e| config_err(&e))?;
            inner.set_recording(true);
            Ok(PyAgentEnv { inner })
        })
    }

    /// Number of action components.
    #[getter]
    fn act_dim(&self) -> usize {
        self.inner.act_dim()
    }

    /// Physics steps per agent step.
    #[getter]
    fn substeps(&self) -> u64 {
        self.inner.substeps()
    }

    /// Simulated time, s.
    #[getter]
    fn t(&self) -> f64 {
        self.inner.sim().t()
    }

    /// The current episode's seed.
    #[getter]
    fn seed(&self) -> u64 {
        self.inner.seed()
    }

    /// Starts an episode: `(obs, info)`. `scenario_json` replaces the base scenario for this
    /// episode only.
    #[pyo3(signature = (seed, scenario_json=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: u64,
        scenario_json: Option<&str>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyDict>)> {
        guard(|| {
            let sc = scenario_json.map(parse_scenario).transpose()?;
            self.inner
                .reset(seed, sc.as_ref())
                .map_err(|e| config_err(&e))?;
            Ok((obs_array(py, &self.inner), info_dict(py, &self.inner)?))
        })
    }

    /// One agent step: `(obs, reward, terminated, truncated, info)`. The action is any real
    /// array of shape `(act_dim,)`; non-finite values raise `ValueError`, values outside
    /// `[-1, 1]` are clipped.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f32>>,
        f64,
        bool,
        bool,
        Bound<'py, PyDict>,
    )> {
        guard(|| {
            let (shape, a) = real_array(action, "action")?;
            let n = self.inner.act_dim();
            if shape != [n] {
                return Err(PyValueError::new_err(format!(
                    "action has shape {}: allowed ({n},)",
                    fmt_shape(&shape)
                )));
            }
            let o = self.inner.step(&a).map_err(agent_err)?;
            let info = info_dict(py, &self.inner)?;
            if let Some(reason) = termination_name(&self.inner) {
                info.set_item("terminated_reason", reason)?;
            }
            if o.terminated || o.truncated {
                info.set_item("metrics", metrics_dict(py, &self.inner.metrics())?)?;
            }
            Ok((
                obs_array(py, &self.inner),
                o.reward,
                o.terminated,
                o.truncated,
                info,
            ))
        })
    }

    /// The metrics of the episode so far.
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        guard(|| metrics_dict(py, &self.inner.metrics()))
    }

    /// The plant's true generalised coordinates `xi` (8,).
    fn xi<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.sim().state().xi.as_slice())
    }

    /// The plant's true rates `xi_dot` (8,).
    fn xi_dot<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.sim().state().xi_dot.as_slice())
    }

    /// The true (possibly perturbed) body parameters of this episode, as a dict.
    fn body_params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        body_params_dict(py, &self.inner.sim().plant().params)
    }

    /// `n` samples of the desired position over the episode, shape `(n, 3)`.
    #[pyo3(signature = (n=200))]
    fn reference_path<'py>(
        &self,
        py: Python<'py>,
        n: usize,
    ) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        guard(|| {
            let n = n.clamp(2, 100_000);
            let path = self.inner.reference_path(n);
            Ok(Array2::from_shape_fn((n, 3), |(i, j)| path[i][j]).into_pyarray(py))
        })
    }

    /// The JSON of the scenario of the current episode.
    fn scenario_json(&self) -> String {
        self.inner.sim().scenario().to_json_string()
    }

    /// The JSON of the agent configuration.
    fn config_json(&self) -> String {
        serde_json::to_string(self.inner.config()).unwrap_or_default()
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        guard(|| {
            let restore = py.get_type::<PyAgentEnv>().getattr("_restore")?;
            let current = self.inner.sim().scenario();
            let on_base = current == self.inner.base_scenario();
            let actions = self.inner.episode_actions().unwrap_or(&[]).to_vec();
            let args = (
                self.config_json(),
                self.inner.base_scenario().to_json_string(),
                if on_base {
                    None
                } else {
                    Some(current.to_json_string())
                },
                self.inner.seed(),
                self.inner.sim().steps_taken() > 0 || self.inner.running(),
                actions,
            );
            PyTuple::new(py, [restore, args.into_pyobject(py)?.into_any()])
        })
    }

    /// Rebuilds a pickled environment by replaying its episode.
    #[staticmethod]
    fn _restore(
        config_json: &str,
        base_json: &str,
        current_json: Option<&str>,
        seed: u64,
        started: bool,
        actions: Vec<f64>,
    ) -> PyResult<Self> {
        guard(|| {
            let mut env = PyAgentEnv::new(config_json, base_json)?;
            if started {
                let sc = current_json.map(parse_scenario).transpose()?;
                env.inner
                    .replay(seed, sc.as_ref(), &actions)
                    .map_err(agent_err)?;
            }
            Ok(env)
        })
    }
}

// ---------------------------------------------------------------------------------------
// A batch of environments

/// N agent environments stepped in parallel with the interpreter released, writing into
/// caller-owned numpy buffers (C-contiguous): `obs (N, 36) float32`, `reward (N,) float64`,
/// `terminated, truncated (N,) bool`, `info (N, 5, 8) float64`, `rule_count (N,) int64`.
#[pyclass(module = "uam_gym._core", name = "AgentBatch")]
struct PyAgentBatch {
    inner: AgentBatch,
    config_json: String,
    scenario_json: String,
}

fn contiguous<'a, T: numpy::Element>(
    a: &'a PyReadonlyArray1<'_, T>,
    name: &str,
) -> PyResult<&'a [T]> {
    a.as_slice()
        .map_err(|_| PyValueError::new_err(format!("{name} must be C-contiguous")))
}

/// A writable array of any dimension as one C-contiguous slice.
fn slice_mut<'a, T: numpy::Element, D: numpy::ndarray::Dimension>(
    a: &'a mut numpy::PyReadwriteArray<'_, T, D>,
    name: &str,
) -> PyResult<&'a mut [T]> {
    a.as_slice_mut()
        .map_err(|_| PyValueError::new_err(format!("{name} must be C-contiguous")))
}

#[pymethods]
impl PyAgentBatch {
    #[new]
    fn new(config_json: &str, scenario_json: &str, num_envs: usize) -> PyResult<Self> {
        guard(|| {
            let cfg = parse_agent_config(config_json)?;
            let sc = parse_scenario(scenario_json)?;
            let inner = AgentBatch::new(cfg, &sc, num_envs).map_err(|e| config_err(&e))?;
            Ok(PyAgentBatch {
                inner,
                config_json: config_json.to_string(),
                scenario_json: scenario_json.to_string(),
            })
        })
    }

    /// Number of environments.
    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// Number of action components.
    #[getter]
    fn act_dim(&self) -> usize {
        self.inner.envs()[0].act_dim()
    }

    /// Resets the environments with `mask[k]` (all if None) with `seeds[k]`.
    #[pyo3(signature = (seeds, mask, scenario_json, obs, reward, terminated, truncated, info, rule_count))]
    #[allow(clippy::too_many_arguments)]
    fn reset(
        &mut self,
        py: Python<'_>,
        seeds: PyReadonlyArray1<'_, u64>,
        mask: Option<PyReadonlyArray1<'_, bool>>,
        scenario_json: Option<&str>,
        mut obs: PyReadwriteArray2<'_, f32>,
        mut reward: PyReadwriteArray1<'_, f64>,
        mut terminated: PyReadwriteArray1<'_, bool>,
        mut truncated: PyReadwriteArray1<'_, bool>,
        mut info: numpy::PyReadwriteArrayDyn<'_, f64>,
        mut rule_count: PyReadwriteArray1<'_, i64>,
    ) -> PyResult<()> {
        guard(|| {
            let sc = scenario_json.map(parse_scenario).transpose()?;
            let out = BatchOut {
                obs: slice_mut(&mut obs, "obs")?,
                reward: slice_mut(&mut reward, "reward")?,
                terminated: slice_mut(&mut terminated, "terminated")?,
                truncated: slice_mut(&mut truncated, "truncated")?,
                info: slice_mut(&mut info, "info")?,
                rule_count: slice_mut(&mut rule_count, "rule_count")?,
                final_obs: None,
            };
            let seeds = contiguous(&seeds, "seeds")?;
            let mask = mask.as_ref().map(|m| contiguous(m, "mask")).transpose()?;
            let inner = &mut self.inner;
            py.detach(|| inner.reset(seeds, mask, sc.as_ref(), out))
                .map_err(|e| config_err(&e))
        })
    }

    /// One agent step of every environment. With `mask` (Gymnasium `NEXT_STEP`): the masked
    /// environments are reset with their seeds instead. Without it (SB3 same-step): an
    /// environment whose episode ends writes its last observation to `final_obs` and is
    /// reset with its seed at once. Returns how many episodes ended at this step.
    #[pyo3(signature = (actions, seeds, mask, obs, reward, terminated, truncated, info, rule_count, final_obs=None))]
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        py: Python<'_>,
        actions: &Bound<'_, PyAny>,
        seeds: PyReadonlyArray1<'_, u64>,
        mask: Option<PyReadonlyArray1<'_, bool>>,
        mut obs: PyReadwriteArray2<'_, f32>,
        mut reward: PyReadwriteArray1<'_, f64>,
        mut terminated: PyReadwriteArray1<'_, bool>,
        mut truncated: PyReadwriteArray1<'_, bool>,
        mut info: numpy::PyReadwriteArrayDyn<'_, f64>,
        mut rule_count: PyReadwriteArray1<'_, i64>,
        final_obs: Option<PyReadwriteArray2<'_, f32>>,
    ) -> PyResult<usize> {
        guard(|| {
            let n = self.inner.len();
            let dim = self.act_dim();
            let (shape, a) = real_array(actions, "actions")?;
            if shape != [n, dim] {
                return Err(PyValueError::new_err(format!(
                    "actions has shape {}: allowed ({n}, {dim})",
                    fmt_shape(&shape)
                )));
            }
            if let Some((i, x)) = first_non_finite(&a) {
                return Err(PyValueError::new_err(format!(
                    "actions[{}, {}] = {x} is not finite: allowed a finite number",
                    i / dim,
                    i % dim
                )));
            }
            let seeds = contiguous(&seeds, "seeds")?;
            let mask = mask.as_ref().map(|m| contiguous(m, "mask")).transpose()?;
            let mut final_obs = final_obs;
            let out = BatchOut {
                obs: slice_mut(&mut obs, "obs")?,
                reward: slice_mut(&mut reward, "reward")?,
                terminated: slice_mut(&mut terminated, "terminated")?,
                truncated: slice_mut(&mut truncated, "truncated")?,
                info: slice_mut(&mut info, "info")?,
                rule_count: slice_mut(&mut rule_count, "rule_count")?,
                final_obs: match final_obs.as_mut() {
                    Some(f) => Some(slice_mut(f, "final_obs")?),
                    None => None,
                },
            };
            let autoreset = match mask {
                Some(mask) => Autoreset::NextStep { mask, seeds },
                None => Autoreset::SameStep { seeds },
            };
            let inner = &mut self.inner;
            py.detach(|| inner.step(&a, autoreset, out))
                .map_err(agent_err)
        })
    }

    /// How environment `k`'s episode ended at the last step that ended it:
    /// `(terminated_reason or None, metrics dict)`, or None. Each end is returned once.
    fn take_end<'py>(
        &mut self,
        py: Python<'py>,
        k: usize,
    ) -> PyResult<Option<(Option<&'static str>, Bound<'py, PyDict>)>> {
        guard(|| {
            self.inner
                .take_end(k)
                .map(|e| {
                    Ok((
                        e.termination.map(|t| t.as_str()),
                        metrics_dict(py, &e.metrics)?,
                    ))
                })
                .transpose()
        })
    }

    /// Environment `k`'s true `xi` (8,).
    fn xi<'py>(&self, py: Python<'py>, k: usize) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let env = self.env(k)?;
        Ok(PyArray1::from_slice(py, env.sim().state().xi.as_slice()))
    }

    /// Environment `k`'s episode seed.
    fn seed(&self, k: usize) -> PyResult<u64> {
        Ok(self.env(k)?.seed())
    }

    /// Environment `k`'s true `xi_dot` (8,).
    fn xi_dot<'py>(&self, py: Python<'py>, k: usize) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let env = self.env(k)?;
        Ok(PyArray1::from_slice(
            py,
            env.sim().state().xi_dot.as_slice(),
        ))
    }

    /// Environment `k`'s simulated time, s.
    fn t(&self, k: usize) -> PyResult<f64> {
        Ok(self.env(k)?.sim().t())
    }

    /// Environment `k`'s true (possibly perturbed) body parameters, as a dict.
    fn body_params<'py>(&self, py: Python<'py>, k: usize) -> PyResult<Bound<'py, PyDict>> {
        body_params_dict(py, &self.env(k)?.sim().plant().params)
    }

    /// The JSON of environment `k`'s current scenario.
    fn scenario_json(&self, k: usize) -> PyResult<String> {
        Ok(self.env(k)?.sim().scenario().to_json_string())
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let cls = py.get_type::<PyAgentBatch>();
        let args = (
            self.config_json.clone(),
            self.scenario_json.clone(),
            self.inner.len(),
        );
        PyTuple::new(py, [cls.into_any(), args.into_pyobject(py)?.into_any()])
    }
}

impl PyAgentBatch {
    fn env(&self, k: usize) -> PyResult<&AgentEnv> {
        self.inner.envs().get(k).ok_or_else(|| {
            PyValueError::new_err(format!(
                "environment index {k} out of range: allowed 0..{}",
                self.inner.len()
            ))
        })
    }
}

/// The extension module.
#[pymodule]
#[pyo3(name = "_core")]
fn core_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("ConfigError", py.get_type::<ConfigError>())?;
    m.add_function(wrap_pyfunction!(mass_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(coriolis, m)?)?;
    m.add_function(wrap_pyfunction!(gravity, m)?)?;
    m.add_function(wrap_pyfunction!(energy, m)?)?;
    m.add_function(wrap_pyfunction!(forward_dynamics, m)?)?;
    m.add_function(wrap_pyfunction!(default_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(validate_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(run_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(make_agent_config, m)?)?;
    m.add_function(wrap_pyfunction!(reproduction::reproduce, m)?)?;
    m.add_class::<PyAgentEnv>()?;
    m.add_class::<PyAgentBatch>()?;
    m.add("OBS_DIM", OBS_DIM)?;
    m.add("INFO_ROWS", crate::agent::INFO_ROWS)?;
    m.add("NDOF", NDOF)?;
    m.add("EPS1_SCALE", EPS1_SCALE)?;
    m.add("EPS2_SCALE", EPS2_SCALE)?;
    m.add("D_HAT_SCALE", D_HAT_SCALE)?;
    m.add("OBS_CLIP", OBS_CLIP)?;
    m.add("ERR_CLIP", ERR_CLIP)?;
    m.add("DEFAULT_AUTHORITY", PyList::new(py, DEFAULT_AUTHORITY)?)?;
    m.add("DEFAULT_GAIN_RANGE", PyList::new(py, DEFAULT_GAIN_RANGE)?)?;
    let rw = RewardWeights::default();
    let d = PyDict::new(py);
    d.set_item("eps1", rw.eps1)?;
    d.set_item("eps2", rw.eps2)?;
    d.set_item("action", rw.action)?;
    d.set_item("termination", rw.termination)?;
    m.add("DEFAULT_REWARD_WEIGHTS", d)?;
    m.add("STATE_NAMES", PyList::new(py, STATE_NAMES)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}

// ---------------------------------------------------------------------------------------
// The paper's reproduction (`uam-gym reproduce`). Self-contained, with its own imports and
// helpers, so it can live in a file of its own; from the rest of the bindings it uses only
// `guard`, `config_err`, `config_number` and `type_name`.

mod reproduction {
    use std::io::ErrorKind;
    use std::path::PathBuf;

    use numpy::ndarray::Array2;
    use numpy::{IntoPyArray, PyArray1, PyArray2};
    use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyPermissionError, PyRuntimeError};
    use pyo3::prelude::*;
    use pyo3::types::{PyDict, PyList, PyString};

    use super::{config_err, config_number, guard, type_name};
    use crate::reproduce::{self as rep, Options, ReproduceError, Reproduction, Trace};
    use crate::types::{Vec8, NDOF};
    use crate::{ConfigError, Scenario};

    fn reproduce_err(e: ReproduceError) -> PyErr {
        let msg = e.to_string();
        match e {
            ReproduceError::Config(c) => config_err(&c),
            ReproduceError::Io { source, .. } => match source.kind() {
                ErrorKind::NotFound => PyFileNotFoundError::new_err(msg),
                ErrorKind::PermissionDenied => PyPermissionError::new_err(msg),
                _ => PyOSError::new_err(msg),
            },
            ReproduceError::Serialise { .. } => PyRuntimeError::new_err(msg),
        }
    }

    /// The base scenario: the paper's (None), a scenario dict, or a TOML/JSON file's path.
    fn base_scenario(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Scenario> {
        let Some(obj) = obj.filter(|o| !o.is_none()) else {
            return Ok(Scenario::paper());
        };
        if obj.is_instance_of::<PyDict>() {
            let text: String = obj
                .py()
                .import("json")?
                .call_method1("dumps", (obj,))
                .and_then(|s| s.extract())
                .map_err(|e| {
                    config_err(&ConfigError::invalid(
                        "scenario",
                        format!("the dict is not JSON: {e}"),
                    ))
                })?;
            return Scenario::from_json_str(&text).map_err(|e| config_err(&e));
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
                    "got {}: allowed a list of names from kfri, tsk, none, oracle",
                    type_name(obj)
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
    pub(super) fn reproduce<'py>(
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
                duration: duration
                    .map(|d| config_number(d, "sim.duration"))
                    .transpose()?,
                s_hold: s_hold
                    .map(|s| config_number(s, "controller.s_hold"))
                    .transpose()?,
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
}
