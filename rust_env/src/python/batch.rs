//! N environments stepped in parallel (`_core.AgentBatch`), writing into caller-owned numpy
//! buffers with the interpreter released.

use numpy::{PyReadonlyArray1, PyReadwriteArray1, PyReadwriteArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use super::conversions::{array1, first_non_finite, metrics_dict, shaped};
use super::env::{config_arg, PyAgentConfig};
use super::errors::{agent_err, config_err, guard, input_err, raise};
use super::plant::body_params_dict;
use super::scenario::{scenario_arg, PyScenario};
use crate::agent::{ActuationOut, AgentBatch, AgentEnv, Autoreset, BatchOut};
use crate::error::{Category, ConfigError, Loc};

/// N agent environments stepped in parallel with the interpreter released:
/// `AgentBatch(config, scenario, num_envs)` (arguments as `AgentEnv`'s). Buffers are
/// C-contiguous: `obs (N, OBS_DIM) float32`, `reward (N,) float64`, `terminated, truncated
/// (N,) bool`, `info (N, INFO_ROWS, NDOF) float64`, `rule_count (N,) int64`, and, lent
/// together when [`actuated`](PyAgentBatch::actuated) says so, `actuation (N, ACT_INFO_LEN)
/// float64` and `actuation_flags (N, ACT_FLAGS) int64` (rows of the members written).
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

/// The actuation buffers, both or neither.
fn actuation_out<'a>(
    info: &'a mut Option<PyReadwriteArray2<'_, f64>>,
    flags: &'a mut Option<PyReadwriteArray2<'_, i64>>,
) -> PyResult<Option<ActuationOut<'a>>> {
    match (info.as_mut(), flags.as_mut()) {
        (None, None) => Ok(None),
        (Some(i), Some(f)) => Ok(Some(ActuationOut {
            info: slice_mut(i, "actuation")?,
            flags: slice_mut(f, "actuation_flags")?,
        })),
        (Some(_), None) => Err(input_err(
            "actuation_flags",
            "missing: allowed both actuation and actuation_flags, or neither",
        )),
        (None, Some(_)) => Err(input_err(
            "actuation",
            "missing: allowed both actuation and actuation_flags, or neither",
        )),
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
    /// (a `Scenario` or anything `Scenario()` takes) if given.
    #[pyo3(signature = (seeds, mask, scenario, obs, reward, terminated, truncated, info, rule_count, actuation=None, actuation_flags=None))]
    #[allow(clippy::too_many_arguments)]
    fn reset(
        &mut self,
        py: Python<'_>,
        seeds: PyReadonlyArray1<'_, u64>,
        mask: Option<PyReadonlyArray1<'_, bool>>,
        scenario: Option<&Bound<'_, PyAny>>,
        mut obs: PyReadwriteArray2<'_, f32>,
        mut reward: PyReadwriteArray1<'_, f64>,
        mut terminated: PyReadwriteArray1<'_, bool>,
        mut truncated: PyReadwriteArray1<'_, bool>,
        mut info: numpy::PyReadwriteArrayDyn<'_, f64>,
        mut rule_count: PyReadwriteArray1<'_, i64>,
        mut actuation: Option<PyReadwriteArray2<'_, f64>>,
        mut actuation_flags: Option<PyReadwriteArray2<'_, i64>>,
    ) -> PyResult<()> {
        guard(|| {
            let sc = scenario
                .filter(|s| !s.is_none())
                .map(scenario_arg)
                .transpose()?;
            let out = BatchOut {
                obs: slice_mut(&mut obs, "obs")?,
                reward: slice_mut(&mut reward, "reward")?,
                terminated: slice_mut(&mut terminated, "terminated")?,
                truncated: slice_mut(&mut truncated, "truncated")?,
                info: slice_mut(&mut info, "info")?,
                rule_count: slice_mut(&mut rule_count, "rule_count")?,
                final_obs: None,
                actuation: actuation_out(&mut actuation, &mut actuation_flags)?,
            };
            let seeds = contiguous(&seeds, "seeds")?;
            let mask = mask.as_ref().map(|m| contiguous(m, "mask")).transpose()?;
            let inner = &mut self.inner;
            py.detach(|| inner.reset(seeds, mask, sc, out))
                .map_err(agent_err)
        })
    }

    /// One agent step of every environment. With `mask` (Gymnasium `NEXT_STEP`): the masked
    /// environments are reset with their seeds instead. Without it (SB3 same-step): an
    /// environment whose episode ends writes its last observation to `final_obs` and is
    /// reset with its seed at once. Returns how many episodes ended at this step.
    #[pyo3(signature = (actions, seeds, mask, obs, reward, terminated, truncated, info, rule_count, final_obs=None, actuation=None, actuation_flags=None))]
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
        mut actuation: Option<PyReadwriteArray2<'_, f64>>,
        mut actuation_flags: Option<PyReadwriteArray2<'_, i64>>,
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
                actuation: actuation_out(&mut actuation, &mut actuation_flags)?,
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

/// Registers the batch class.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyAgentBatch>()
}
