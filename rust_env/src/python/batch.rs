//! N environments stepped in parallel (`_core.AgentBatch`), writing into caller-owned numpy
//! buffers with the interpreter released.

use numpy::{PyReadonlyArray1, PyReadwriteArray1, PyReadwriteArray2, PyReadwriteArrayDyn};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use super::conversions::{array1, first_non_finite, metrics_dict, shaped};
use super::env::{config_arg, PyAgentConfig};
use super::errors::{agent_err, config_err, guard, input_err, raise};
use super::plant::body_params_dict;
use super::scenario::{scenario_arg, PyScenario};
use crate::agent::{
    ActuationOut, AgentBatch, AgentEnv, Autoreset, BatchOut, BufferSpec, BATCH_OUTPUTS,
};
use crate::error::{Category, ConfigError, Loc};

/// N agent environments stepped in parallel with the interpreter released:
/// `AgentBatch(config, scenario, num_envs)` (arguments as `AgentEnv`'s). `reset` and `step`
/// write into the caller's buffers, one object `out` whose attributes are named as
/// `_core.BATCH_OUTPUTS` declares them ([`BATCH_OUTPUTS`]: name, dtype, shape per
/// environment, when lent), each C-contiguous of shape `(N, *shape)` (the rows of
/// `_core.OBS_BUFFERS` of length `obs_dim`); the actuation pair is lent when
/// `actuation=True` (when [`actuated`](PyAgentBatch::actuated) says so), `final_obs` on a
/// same-step `step` (no `mask`) and `privileged` when the configuration asks for it.
#[pyclass(module = "uam_gym._core", name = "AgentBatch")]
pub struct PyAgentBatch {
    inner: AgentBatch,
}

fn contiguous<'a, T: numpy::Element>(
    a: &'a PyReadonlyArray1<'_, T>,
    name: &str,
) -> PyResult<&'a [T]> {
    a.as_slice()
        .map_err(|_| input_err(name, "must be C-contiguous"))
}

/// The caller's output buffers, borrowed by their [`BATCH_OUTPUTS`] names from one object.
struct Borrowed<'py> {
    obs: PyReadwriteArray2<'py, f32>,
    reward: PyReadwriteArray1<'py, f64>,
    terminated: PyReadwriteArray1<'py, bool>,
    truncated: PyReadwriteArray1<'py, bool>,
    info: PyReadwriteArrayDyn<'py, f64>,
    rule_count: PyReadwriteArray1<'py, i64>,
    final_obs: Option<PyReadwriteArray2<'py, f32>>,
    actuation: Option<(PyReadwriteArray2<'py, f64>, PyReadwriteArray2<'py, i64>)>,
    privileged: Option<PyReadwriteArray2<'py, f64>>,
}

/// The buffer `spec` names, as a writable array of its dtype.
fn buffer<'py, T: FromPyObject<'py>>(out: &Bound<'py, PyAny>, spec: &BufferSpec) -> PyResult<T> {
    let shape = || {
        let dims: Vec<String> = spec.shape.iter().map(|d| d.to_string()).collect();
        format!("(N, {})", dims.join(", ")).replace(", )", ")")
    };
    let value = out.getattr(spec.name).map_err(|_| {
        input_err(
            "out",
            format!(
                "has no buffer '{}': allowed an object with the attributes of \
                 _core.BATCH_OUTPUTS (uam_gym.envs.batch.Buffers)",
                spec.name
            ),
        )
    })?;
    value.extract().map_err(|_| {
        input_err(
            spec.name,
            format!(
                "must be a writable {} array of shape {}",
                spec.dtype,
                shape()
            ),
        )
    })
}

impl<'py> Borrowed<'py> {
    /// The buffers of `out` a call lends: `final_obs` on a same-step step, the actuation
    /// pair with `actuation`.
    fn from(
        out: &Bound<'py, PyAny>,
        same_step: bool,
        actuation: bool,
        privileged: bool,
    ) -> PyResult<Self> {
        let [obs, reward, terminated, truncated, info, rule_count, final_obs, act, flags, prv] =
            &BATCH_OUTPUTS;
        Ok(Borrowed {
            obs: buffer(out, obs)?,
            reward: buffer(out, reward)?,
            terminated: buffer(out, terminated)?,
            truncated: buffer(out, truncated)?,
            info: buffer(out, info)?,
            rule_count: buffer(out, rule_count)?,
            final_obs: same_step.then(|| buffer(out, final_obs)).transpose()?,
            actuation: actuation
                .then(|| Ok::<_, PyErr>((buffer(out, act)?, buffer(out, flags)?)))
                .transpose()?,
            privileged: privileged.then(|| buffer(out, prv)).transpose()?,
        })
    }

    /// The buffers as the core's [`BatchOut`].
    fn out(&mut self) -> PyResult<BatchOut<'_>> {
        let [obs, reward, terminated, truncated, info, rule_count, final_obs, act, flags, prv] =
            &BATCH_OUTPUTS;
        Ok(BatchOut {
            obs: slice_mut(&mut self.obs, obs.name)?,
            reward: slice_mut(&mut self.reward, reward.name)?,
            terminated: slice_mut(&mut self.terminated, terminated.name)?,
            truncated: slice_mut(&mut self.truncated, truncated.name)?,
            info: slice_mut(&mut self.info, info.name)?,
            rule_count: slice_mut(&mut self.rule_count, rule_count.name)?,
            final_obs: match self.final_obs.as_mut() {
                Some(f) => Some(slice_mut(f, final_obs.name)?),
                None => None,
            },
            actuation: match self.actuation.as_mut() {
                Some((i, f)) => Some(ActuationOut {
                    info: slice_mut(i, act.name)?,
                    flags: slice_mut(f, flags.name)?,
                }),
                None => None,
            },
            privileged: match self.privileged.as_mut() {
                Some(p) => Some(slice_mut(p, prv.name)?),
                None => None,
            },
        })
    }
}

/// A writable array of any dimension as one C-contiguous slice.
fn slice_mut<'a, T: numpy::Element, D: numpy::ndarray::Dimension>(
    a: &'a mut numpy::PyReadwriteArray<'_, T, D>,
    name: &str,
) -> PyResult<&'a mut [T]> {
    a.as_slice_mut()
        .map_err(|_| input_err(name, "must be C-contiguous"))
}

#[pymethods]
impl PyAgentBatch {
    #[new]
    fn new(
        config: &Bound<'_, PyAny>,
        scenario: &Bound<'_, PyAny>,
        num_envs: usize,
    ) -> PyResult<Self> {
        guard(|| {
            let cfg = config_arg(config)?;
            let sc = scenario_arg(scenario)?;
            let inner = AgentBatch::from_valid(cfg, sc, num_envs).map_err(|e| config_err(&e))?;
            Ok(PyAgentBatch { inner })
        })
    }

    /// Number of environments.
    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// Number of action components.
    #[getter]
    fn act_dim(&self) -> usize {
        self.inner.act_dim()
    }

    /// Length of one observation (the row of `obs` and `final_obs`).
    #[getter]
    fn obs_dim(&self) -> usize {
        self.inner.obs_dim()
    }

    /// The configuration resolved against the base scenario (`AgentConfig.interface`).
    fn interface<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        guard(|| super::env::interface_dict(py, self.inner.envs()[0].interface()))
    }

    /// Agent steps in a full episode of the base scenario.
    #[getter]
    fn episode_steps(&self) -> u64 {
        self.inner.envs()[0].episode_steps()
    }

    /// True when the base scenario or some member's current episode has rotors: then lend
    /// the actuation buffers to `reset` and `step`.
    #[getter]
    fn actuated(&self) -> bool {
        self.inner.actuated()
    }

    /// The agent configuration.
    #[getter]
    fn config(&self) -> PyAgentConfig {
        PyAgentConfig {
            inner: *self.inner.config(),
        }
    }

    /// Resets the environments with `mask[k]` (all if None) with `seeds[k]`, on `scenario`
    /// (a `Scenario` or anything `Scenario()` takes) if given, writing into `out`.
    #[pyo3(signature = (seeds, mask, scenario, out, actuation=false))]
    fn reset(
        &mut self,
        py: Python<'_>,
        seeds: PyReadonlyArray1<'_, u64>,
        mask: Option<PyReadonlyArray1<'_, bool>>,
        scenario: Option<&Bound<'_, PyAny>>,
        out: &Bound<'_, PyAny>,
        actuation: bool,
    ) -> PyResult<()> {
        guard(|| {
            let sc = scenario
                .filter(|s| !s.is_none())
                .map(scenario_arg)
                .transpose()?;
            let privileged = self.inner.config().privileged;
            let mut lent = Borrowed::from(out, false, actuation, privileged)?;
            let out = lent.out()?;
            let seeds = contiguous(&seeds, "seeds")?;
            let mask = mask.as_ref().map(|m| contiguous(m, "mask")).transpose()?;
            let inner = &mut self.inner;
            py.detach(|| inner.reset(seeds, mask, sc, out))
                .map_err(agent_err)
        })
    }

    /// One agent step of every environment, writing into `out`. With `mask` (Gymnasium
    /// `NEXT_STEP`): the masked environments are reset with their seeds instead. Without it
    /// (SB3 same-step): an environment whose episode ends writes its last observation to
    /// `out.final_obs` and is reset with its seed at once. Returns how many episodes ended
    /// at this step.
    #[pyo3(signature = (actions, seeds, mask, out, actuation=false))]
    fn step(
        &mut self,
        py: Python<'_>,
        actions: &Bound<'_, PyAny>,
        seeds: PyReadonlyArray1<'_, u64>,
        mask: Option<PyReadonlyArray1<'_, bool>>,
        out: &Bound<'_, PyAny>,
        actuation: bool,
    ) -> PyResult<usize> {
        guard(|| {
            let (n, dim) = (self.inner.len(), self.inner.act_dim());
            let a = shaped(actions, "actions", &[n, dim])?;
            if let Some((i, x)) = first_non_finite(&a) {
                let loc = Loc::root().key("actions").index(i / dim).index(i % dim);
                return Err(raise(&ConfigError::not_finite(loc, x), Category::Input));
            }
            let seeds = contiguous(&seeds, "seeds")?;
            let mask = mask.as_ref().map(|m| contiguous(m, "mask")).transpose()?;
            let privileged = self.inner.config().privileged;
            let mut lent = Borrowed::from(out, mask.is_none(), actuation, privileged)?;
            let out = lent.out()?;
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
    fn xi<'py>(&self, py: Python<'py>, k: usize) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let env = self.env(k)?;
        Ok(array1(py, env.sim().state().xi.as_slice()))
    }

    /// Environment `k`'s episode seed.
    fn seed(&self, k: usize) -> PyResult<u64> {
        Ok(self.env(k)?.seed())
    }

    /// Environment `k`'s true `xi_dot` (8,).
    fn xi_dot<'py>(&self, py: Python<'py>, k: usize) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let env = self.env(k)?;
        Ok(array1(py, env.sim().state().xi_dot.as_slice()))
    }

    /// Environment `k`'s simulated time, s.
    fn t(&self, k: usize) -> PyResult<f64> {
        Ok(self.env(k)?.sim().t())
    }

    /// Environment `k`'s true (possibly perturbed) body parameters, as a dict.
    fn body_params<'py>(&self, py: Python<'py>, k: usize) -> PyResult<Bound<'py, PyDict>> {
        body_params_dict(py, &self.env(k)?.sim().plant().params)
    }

    /// Environment `k`'s current scenario.
    fn scenario(&self, k: usize) -> PyResult<PyScenario> {
        Ok(PyScenario {
            inner: self.env(k)?.scenario().clone(),
        })
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let cls = py.get_type::<PyAgentBatch>();
        let base = PyScenario {
            inner: self.inner.base_scenario().clone(),
        };
        let args = (self.config(), base, self.inner.len());
        PyTuple::new(py, [cls.into_any(), args.into_pyobject(py)?.into_any()])
    }
}

impl PyAgentBatch {
    fn env(&self, k: usize) -> PyResult<&AgentEnv> {
        self.inner.envs().get(k).ok_or_else(|| {
            input_err(
                "k",
                format!(
                    "environment index {k} out of range: allowed 0..{}",
                    self.inner.len()
                ),
            )
        })
    }
}

/// Registers the batch class and `BATCH_OUTPUTS`: `(name, dtype, shape per environment,
/// when lent)` of each output buffer, in order.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyAgentBatch>()?;
    let outputs: Vec<(&str, &str, Vec<usize>, &str)> = BATCH_OUTPUTS
        .iter()
        .map(|b| (b.name, b.dtype, b.shape.to_vec(), b.lent.as_str()))
        .collect();
    m.add("BATCH_OUTPUTS", outputs)?;
    m.add("OBS_BUFFERS", crate::agent::OBS_BUFFERS.to_vec())
}
