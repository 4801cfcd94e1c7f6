//! The agent configuration (`_core.AgentConfig`) and one environment (`_core.AgentEnv`).

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use super::conversions::{array1, dict_arg, metrics_dict, read, real_array, write};
use super::errors::{agent_err, config_err, guard, input_err};
use super::plant::body_params_dict;
use super::scenario::{scenario_arg, PyScenario};
use crate::agent::{
    AgentConfig, AgentEnv, Interface, ACT_COMMANDED_ATTITUDE, ACT_INFO_LEN, ACT_ROTOR_COMMAND,
    ACT_ROTOR_THRUST, INFO_KEYS, INFO_LEN, PRIV_LEN,
};
use crate::error::Loc;
use crate::types::NDOF;

/// Samples of the desired path `reference_path` gives by default (what a rendered frame
/// draws).
pub const REFERENCE_PATH_SAMPLES: usize = 400;

/// The agent's settings: `AgentConfig(settings)` with `settings` a dict of
/// `uam_env::agent::AgentConfig` fields (`mode`, `agent_period`, `authority`, `gain_range`,
/// `reward_weights`; missing ones take their defaults). Read once here; checked against a
/// scenario when an environment is built. Errors raise `ConfigError` with `.loc`
/// (`("reward_weights", "eps1")`).
#[pyclass(module = "uam_gym._core", name = "AgentConfig", frozen, eq)]
#[derive(Debug, Clone, PartialEq)]
pub struct PyAgentConfig {
    /// The configuration.
    pub inner: AgentConfig,
}

/// The agent configuration of an argument that may be an `AgentConfig` or a dict.
pub fn config_arg(obj: &Bound<'_, PyAny>) -> PyResult<AgentConfig> {
    if let Ok(c) = obj.downcast::<PyAgentConfig>() {
        return Ok(c.get().inner);
    }
    let d = dict_arg(obj, "config", "an AgentConfig or a dict of its fields")?;
    read(d.as_any(), &Loc::root()).map_err(|e| config_err(&e))
}

#[pymethods]
impl PyAgentConfig {
    #[new]
    #[pyo3(signature = (settings=None))]
    fn new(settings: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        guard(|| {
            let inner = match settings.filter(|s| !s.is_none()) {
                Some(s) => config_arg(s)?,
                None => AgentConfig::default(),
            };
            Ok(PyAgentConfig { inner })
        })
    }

    /// Every field, as a dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        write(py, &self.inner)
    }

    /// Seconds of simulated time per agent step.
    #[getter]
    fn agent_period(&self) -> f64 {
        self.inner.agent_period
    }

    /// `"residual"`, `"gains"` or `"direct"`.
    #[getter]
    fn mode(&self) -> &'static str {
        match self.inner.mode {
            crate::agent::ActionMode::Residual => "residual",
            crate::agent::ActionMode::Gains => "gains",
            crate::agent::ActionMode::Direct => "direct",
        }
    }

    /// Number of action components; None for `"direct"`, whose count is the scenario's
    /// (`interface(scenario)["act_dim"]`).
    #[getter]
    fn act_dim(&self) -> Option<usize> {
        self.inner.mode.fixed_act_dim()
    }

    /// This configuration resolved against `scenario` (its base scenario): `act_dim`,
    /// `obs_dim`, `obs_layout` (name -> `(start, stop)`), `authority` and the resolved
    /// `reward_weights`; a `ConfigError` if it does not fit.
    fn interface<'py>(
        &self,
        py: Python<'py>,
        scenario: &Bound<'_, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        guard(|| {
            let sc = scenario_arg(scenario)?;
            let i = self.inner.interface(&sc).map_err(|e| config_err(&e))?;
            interface_dict(py, &i)
        })
    }

    /// Physics steps per agent step on `scenario` (`agent_period / sim.dt`); a
    /// `ConfigError` if the period does not fit the scenario.
    fn substeps(&self, scenario: &Bound<'_, PyAny>) -> PyResult<u64> {
        guard(|| {
            let sc = scenario_arg(scenario)?;
            self.inner.validate(&sc).map_err(|e| config_err(&e))
        })
    }

    /// Agent steps of an episode of `scenario` (the last one shorter if the period does not
    /// divide the duration).
    fn episode_steps(&self, scenario: &Bound<'_, PyAny>) -> PyResult<u64> {
        guard(|| {
            let sc = scenario_arg(scenario)?;
            let n_sub = self.inner.validate(&sc).map_err(|e| config_err(&e))?;
            Ok(sc.sim.n_steps().div_ceil(n_sub))
        })
    }

    /// The `sim.duration` (s) of an episode of `steps` agent steps on `scenario`.
    fn episode_duration(&self, scenario: &Bound<'_, PyAny>, steps: u64) -> PyResult<f64> {
        guard(|| {
            let sc = scenario_arg(scenario)?;
            let n_sub = self.inner.validate(&sc).map_err(|e| config_err(&e))?;
            Ok(steps as f64 * n_sub as f64 * sc.sim.dt)
        })
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let cls = py.get_type::<PyAgentConfig>();
        let args = PyTuple::new(py, [self.to_dict(py)?])?;
        PyTuple::new(py, [cls.into_any(), args.into_any()])
    }
}

/// An [`Interface`] as a dict.
pub fn interface_dict<'py>(py: Python<'py>, i: &Interface) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("act_dim", i.act_dim)?;
    d.set_item("obs_dim", i.layout.dim())?;
    let layout = PyDict::new(py);
    for (name, start, stop) in i.layout.slices() {
        layout.set_item(name, (start, stop))?;
    }
    d.set_item("obs_layout", layout)?;
    d.set_item("authority", i.authority.to_vec())?;
    d.set_item("reward_weights", write(py, &i.reward.as_weights())?)?;
    d.set_item("rotors", i.rotors)?;
    Ok(d)
}

/// The per-step info dict of one environment.
fn info_dict<'py>(py: Python<'py>, env: &AgentEnv) -> PyResult<Bound<'py, PyDict>> {
    let mut buf = [0.0; INFO_LEN];
    env.info(&mut buf);
    let d = PyDict::new(py);
    for (row, key) in INFO_KEYS.iter().enumerate() {
        d.set_item(*key, array1(py, &buf[row * NDOF..(row + 1) * NDOF]))?;
    }
    if env.config().privileged {
        let mut p = [0.0; PRIV_LEN];
        env.privileged(&mut p);
        d.set_item("privileged", array1(py, &p))?;
    }
    d.set_item("rule_count", env.rule_count())?;
    d.set_item("saturated", env.saturated())?;
    // The MPC's keys exist only under the MPC.
    if let Some(st) = env.sim().mpc_stats() {
        d.set_item("mpc_status", st.last_status.as_str())?;
        d.set_item("mpc_iterations", st.last_iterations)?;
        d.set_item("mpc_fallbacks", st.fallbacks)?;
    }
    // The rotor keys exist only with rotors: the ideal path builds nothing more.
    if env.actuated() {
        let mut act = [0.0; ACT_INFO_LEN];
        let a = env.actuation_info(&mut act);
        let n = a.rotors;
        let thrust = &act[ACT_ROTOR_THRUST..ACT_ROTOR_THRUST + n];
        d.set_item("rotor_thrust", array1(py, thrust))?;
        let command = &act[ACT_ROTOR_COMMAND..ACT_ROTOR_COMMAND + n];
        d.set_item("rotor_command", array1(py, command))?;
        if a.commanded_attitude {
            let att = &act[ACT_COMMANDED_ATTITUDE..ACT_INFO_LEN];
            d.set_item("commanded_attitude", array1(py, att))?;
        }
    }
    Ok(d)
}

fn obs_array<'py>(py: Python<'py>, env: &AgentEnv) -> Bound<'py, PyArray1<f32>> {
    let mut obs = vec![0.0f32; env.obs_dim()];
    env.observe(&mut obs);
    PyArray1::from_slice(py, &obs)
}

/// One agent environment (see `uam_env::agent`): `AgentEnv(config, scenario)` with
/// `config` an `AgentConfig` (or dict) and `scenario` a `Scenario` (or anything `Scenario()`
/// takes). `reset`, `step`, observation, reward and info in Rust. Pickles by replaying the
/// episode's actions from its seed.
#[pyclass(module = "uam_gym._core", name = "AgentEnv")]
pub struct PyAgentEnv {
    inner: AgentEnv,
}

#[pymethods]
impl PyAgentEnv {
    #[new]
    fn new(config: &Bound<'_, PyAny>, scenario: &Bound<'_, PyAny>) -> PyResult<Self> {
        guard(|| {
            let cfg = config_arg(config)?;
            let sc = scenario_arg(scenario)?;
            let mut inner = AgentEnv::from_valid(cfg, sc).map_err(|e| config_err(&e))?;
            inner.set_recording(true);
            Ok(PyAgentEnv { inner })
        })
    }

    /// Number of action components.
    #[getter]
    fn act_dim(&self) -> usize {
        self.inner.act_dim()
    }

    /// Length of the observation.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.inner.obs_dim()
    }

    /// The configuration resolved against the base scenario (`AgentConfig.interface`).
    fn interface<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        guard(|| interface_dict(py, self.inner.interface()))
    }

    /// Physics steps per agent step.
    #[getter]
    fn substeps(&self) -> u64 {
        self.inner.substeps()
    }

    /// Agent steps in a full episode of the current scenario.
    #[getter]
    fn episode_steps(&self) -> u64 {
        self.inner.episode_steps()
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

    /// The agent configuration.
    #[getter]
    fn config(&self) -> PyAgentConfig {
        PyAgentConfig {
            inner: *self.inner.config(),
        }
    }

    /// Starts an episode: `(obs, info)`. `scenario` (a `Scenario`, or anything `Scenario()`
    /// takes) replaces the base scenario for this episode only.
    #[pyo3(signature = (seed, scenario=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: u64,
        scenario: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyDict>)> {
        guard(|| {
            let sc = scenario
                .filter(|s| !s.is_none())
                .map(scenario_arg)
                .transpose()?;
            self.inner
                .reset_valid(seed, sc)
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
                return Err(input_err(
                    "action",
                    format!(
                        "has shape {}: allowed ({n},)",
                        super::conversions::fmt_shape(&shape)
                    ),
                ));
            }
            let o = self.inner.step(&a).map_err(agent_err)?;
            let info = info_dict(py, &self.inner)?;
            if let Some(reason) = self.inner.termination() {
                info.set_item("terminated_reason", reason.as_str())?;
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
        array1(py, self.inner.sim().state().xi.as_slice())
    }

    /// The plant's true rates `xi_dot` (8,).
    fn xi_dot<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array1(py, self.inner.sim().state().xi_dot.as_slice())
    }

    /// The true (possibly perturbed) body parameters of this episode, as a dict.
    fn body_params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        body_params_dict(py, &self.inner.sim().plant().params)
    }

    /// `n` samples of the desired position over the episode, shape `(n, 3)`.
    #[pyo3(signature = (n=REFERENCE_PATH_SAMPLES))]
    fn reference_path<'py>(
        &self,
        py: Python<'py>,
        n: usize,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        guard(|| {
            let n = n.clamp(2, 100_000);
            let path = self.inner.reference_path(n);
            Ok(Array2::from_shape_fn((n, 3), |(i, j)| path[i][j]).into_pyarray(py))
        })
    }

    /// The scenario of the current episode.
    fn scenario(&self) -> PyScenario {
        PyScenario {
            inner: self.inner.scenario().clone(),
        }
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        guard(|| {
            let restore = py.get_type::<PyAgentEnv>().getattr("_restore")?;
            // Recording is switched on at construction: the log is always there.
            let actions = self
                .inner
                .episode_actions()
                .ok_or_else(|| {
                    pyo3::exceptions::PyRuntimeError::new_err("the episode was not recorded")
                })?
                .to_vec();
            let current = self.inner.off_base().then(|| self.scenario());
            let args = (
                self.config(),
                PyScenario {
                    inner: self.inner.base_scenario().clone(),
                },
                current,
                self.inner.seed(),
                self.inner.started(),
                actions,
            );
            PyTuple::new(py, [restore, args.into_pyobject(py)?.into_any()])
        })
    }

    /// Rebuilds a pickled environment by replaying its episode.
    #[staticmethod]
    fn _restore(
        config: &Bound<'_, PyAny>,
        base: &Bound<'_, PyAny>,
        current: Option<&Bound<'_, PyAny>>,
        seed: u64,
        started: bool,
        actions: Vec<f64>,
    ) -> PyResult<Self> {
        guard(|| {
            let mut env = PyAgentEnv::new(config, base)?;
            if started {
                let sc = current
                    .filter(|c| !c.is_none())
                    .map(scenario_arg)
                    .transpose()?;
                env.inner.replay(seed, sc, &actions).map_err(agent_err)?;
            }
            Ok(env)
        })
    }
}

/// The gap between the scenario's law and the `base` law along one episode of `seed` flown
/// by the scenario's law, over the control updates at `t >= from_t` s
/// (`uam_env::agent::law_gap`): a dict of per-channel `rms`, `p95`, `max` (N, N m),
/// `updates` and `terminated` (the reason, or None).
#[pyfunction]
#[pyo3(signature = (scenario, seed, base="paper", from_t=0.0))]
fn law_gap<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    seed: u64,
    base: &str,
    from_t: f64,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let sc = scenario_arg(scenario)?;
        let law = crate::controller::Law::ALL
            .into_iter()
            .find(|l| l.as_str() == base)
            .ok_or_else(|| {
                let names: Vec<&str> = crate::controller::Law::ALL.map(|l| l.as_str()).to_vec();
                input_err(
                    "base",
                    format!("got {base:?}: allowed {}", names.join(", ")),
                )
            })?;
        let g = py.detach(|| crate::agent::law_gap(&sc, seed, law, from_t));
        let d = PyDict::new(py);
        d.set_item("rms", g.rms.to_vec())?;
        d.set_item("p95", g.p95.to_vec())?;
        d.set_item("max", g.max.to_vec())?;
        d.set_item("updates", g.updates)?;
        d.set_item("terminated", g.terminated.map(|t| t.as_str()))?;
        Ok(d)
    })
}

/// Registers the configuration and environment classes.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(law_gap, m)?)?;
    m.add_class::<PyAgentConfig>()?;
    m.add_class::<PyAgentEnv>()?;
    m.add("REFERENCE_PATH_SAMPLES", REFERENCE_PATH_SAMPLES)?;
    Ok(())
}
