//! N agent environments of one configuration stepped in parallel, with Gymnasium's
//! `NEXT_STEP` and SB3's same-step autoreset. Generic plumbing: the environment logic is in
//! [`super::env`].

use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use super::env::{
    AgentConfig, AgentEnv, AgentError, ACT_FLAGS, ACT_INFO_LEN, INFO_LEN, INFO_ROWS, MAX_ACT_DIM,
    OBS_DIM, PRIV_LEN,
};
use crate::actuation::ActuationModel;
use crate::error::{ConfigError, Loc, Termination};
use crate::metrics::Metrics;
use crate::scenario::{Scenario, ValidScenario};
use crate::types::NDOF;

/// The end of an episode inside a batch step, kept for the caller (the environment may
/// already have been reset).
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeEnd {
    /// Why it terminated (None: truncated).
    pub termination: Option<Termination>,
    /// The §7 metrics.
    pub metrics: Metrics,
}

/// When a batch call lends an output buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lent {
    /// Every call.
    Always,
    /// A step with SB3's same-step autoreset ([`Autoreset::SameStep`]).
    SameStep,
    /// A call where some member can have rotors ([`AgentBatch::actuated`]).
    Actuated,
    /// A batch whose configuration asks for the privileged block
    /// ([`AgentConfig::privileged`]).
    Privileged,
}

impl Lent {
    /// The name the bindings export.
    pub fn as_str(self) -> &'static str {
        match self {
            Lent::Always => "always",
            Lent::SameStep => "same_step",
            Lent::Actuated => "actuated",
            Lent::Privileged => "privileged",
        }
    }
}

/// One output buffer of a batch call: its name (a [`BatchOut`] field, or an
/// [`ActuationOut`] field prefixed `actuation`), element type (numpy's name), shape per
/// environment and when it is lent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BufferSpec {
    /// The field's name.
    pub name: &'static str,
    /// The element type, as numpy names it.
    pub dtype: &'static str,
    /// The shape of one environment's row (empty: a scalar per environment).
    pub shape: &'static [usize],
    /// When the buffer is lent.
    pub lent: Lent,
}

/// The buffers whose row is one observation: their declared shape is the default layout's
/// `[OBS_DIM]`; a batch's own is `[AgentBatch::obs_dim]`.
pub const OBS_BUFFERS: [&str; 2] = ["obs", "final_obs"];

/// The output buffers of a batch call, in [`BatchOut`]'s field order: the one declaration
/// that the bindings read the caller's buffers by and that the Python layer allocates from
/// (the rows of [`OBS_BUFFERS`] sized by the batch's observation).
pub const BATCH_OUTPUTS: [BufferSpec; 10] = [
    BufferSpec {
        name: "obs",
        dtype: "float32",
        shape: &[OBS_DIM],
        lent: Lent::Always,
    },
    BufferSpec {
        name: "reward",
        dtype: "float64",
        shape: &[],
        lent: Lent::Always,
    },
    BufferSpec {
        name: "terminated",
        dtype: "bool",
        shape: &[],
        lent: Lent::Always,
    },
    BufferSpec {
        name: "truncated",
        dtype: "bool",
        shape: &[],
        lent: Lent::Always,
    },
    BufferSpec {
        name: "info",
        dtype: "float64",
        shape: &[INFO_ROWS, NDOF],
        lent: Lent::Always,
    },
    BufferSpec {
        name: "rule_count",
        dtype: "int64",
        shape: &[],
        lent: Lent::Always,
    },
    BufferSpec {
        name: "final_obs",
        dtype: "float32",
        shape: &[OBS_DIM],
        lent: Lent::SameStep,
    },
    BufferSpec {
        name: "actuation",
        dtype: "float64",
        shape: &[ACT_INFO_LEN],
        lent: Lent::Actuated,
    },
    BufferSpec {
        name: "actuation_flags",
        dtype: "int64",
        shape: &[ACT_FLAGS],
        lent: Lent::Actuated,
    },
    BufferSpec {
        name: "privileged",
        dtype: "float64",
        shape: &[PRIV_LEN],
        lent: Lent::Privileged,
    },
];

/// Output buffers of a batch step, one row per environment ([`BATCH_OUTPUTS`] describes
/// each).
#[derive(Debug)]
pub struct BatchOut<'a> {
    /// `N x OBS_DIM` observations.
    pub obs: &'a mut [f32],
    /// `N` rewards.
    pub reward: &'a mut [f64],
    /// `N` terminated flags.
    pub terminated: &'a mut [bool],
    /// `N` truncated flags.
    pub truncated: &'a mut [bool],
    /// `N x INFO_LEN` info blocks.
    pub info: &'a mut [f64],
    /// `N` rule counts.
    pub rule_count: &'a mut [i64],
    /// `N x OBS_DIM` final observations of the environments that ended and were reset in
    /// the same step (SB3 semantics); rows of the others are untouched.
    pub final_obs: Option<&'a mut [f32]>,
    /// The actuation blocks ([`AgentEnv::actuation_info`]); lent only when some member has
    /// rotors, so that the ideal path writes nothing more.
    pub actuation: Option<ActuationOut<'a>>,
    /// `N x PRIV_LEN` privileged blocks ([`AgentEnv::privileged`]); lent only when the
    /// configuration asks for them.
    pub privileged: Option<&'a mut [f64]>,
}

/// The actuation output buffers of a batch step, one row per environment.
#[derive(Debug)]
pub struct ActuationOut<'a> {
    /// `N x ACT_INFO_LEN` actuation info blocks.
    pub info: &'a mut [f64],
    /// `N x ACT_FLAGS` flags ([`super::ActuationInfo::flags`]).
    pub flags: &'a mut [i64],
}

/// Owned output buffers for a batch of `n` environments, for Rust callers (the Python
/// bindings lend numpy arrays instead): [`BatchBuffers::out`] borrows them as a [`BatchOut`].
#[derive(Debug, Clone, PartialEq)]
pub struct BatchBuffers {
    /// `n x OBS_DIM` observations.
    pub obs: Vec<f32>,
    /// `n` rewards.
    pub reward: Vec<f64>,
    /// `n` terminated flags.
    pub terminated: Vec<bool>,
    /// `n` truncated flags.
    pub truncated: Vec<bool>,
    /// `n x INFO_LEN` info blocks.
    pub info: Vec<f64>,
    /// `n` rule counts.
    pub rule_count: Vec<i64>,
    /// `n x OBS_DIM` final observations (same-step resets).
    pub final_obs: Vec<f32>,
    /// `n x ACT_INFO_LEN` actuation info blocks.
    pub actuation: Vec<f64>,
    /// `n x ACT_FLAGS` actuation flags.
    pub actuation_flags: Vec<i64>,
    /// `n x PRIV_LEN` privileged blocks.
    pub privileged: Vec<f64>,
}

impl BatchBuffers {
    /// Zeroed buffers for `n` environments of the default observation ([`OBS_DIM`]).
    pub fn new(n: usize) -> Self {
        BatchBuffers::with_obs_dim(n, OBS_DIM)
    }

    /// Zeroed buffers for `n` environments with observations of `obs_dim` entries
    /// ([`AgentBatch::obs_dim`]).
    pub fn with_obs_dim(n: usize, obs_dim: usize) -> Self {
        BatchBuffers {
            obs: vec![0.0; n * obs_dim],
            reward: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            info: vec![0.0; n * INFO_LEN],
            rule_count: vec![0; n],
            final_obs: vec![0.0; n * obs_dim],
            actuation: vec![0.0; n * ACT_INFO_LEN],
            actuation_flags: vec![0; n * ACT_FLAGS],
            privileged: vec![0.0; n * PRIV_LEN],
        }
    }

    /// The buffers as a [`BatchOut`]; `with_final` lends `final_obs` (needed by
    /// [`Autoreset::SameStep`]). The actuation buffers are not lent.
    pub fn out(&mut self, with_final: bool) -> BatchOut<'_> {
        self.out_with(with_final, false)
    }

    /// As [`BatchBuffers::out`]; `with_actuation` also lends the actuation buffers.
    pub fn out_with(&mut self, with_final: bool, with_actuation: bool) -> BatchOut<'_> {
        self.out_all(with_final, with_actuation, false)
    }

    /// As [`BatchBuffers::out_with`]; `with_privileged` also lends the privileged blocks.
    pub fn out_all(
        &mut self,
        with_final: bool,
        with_actuation: bool,
        with_privileged: bool,
    ) -> BatchOut<'_> {
        BatchOut {
            obs: &mut self.obs,
            reward: &mut self.reward,
            terminated: &mut self.terminated,
            truncated: &mut self.truncated,
            info: &mut self.info,
            rule_count: &mut self.rule_count,
            final_obs: with_final.then_some(&mut self.final_obs[..]),
            actuation: with_actuation.then_some(ActuationOut {
                info: &mut self.actuation,
                flags: &mut self.actuation_flags,
            }),
            privileged: with_privileged.then_some(&mut self.privileged[..]),
        }
    }
}

/// How a batch step treats environments whose episode is over.
#[derive(Debug, Clone, Copy)]
pub enum Autoreset<'a> {
    /// Gymnasium's `NEXT_STEP`: environments with `mask[k]` are reset with `seeds[k]`
    /// instead of stepped (reward 0, flags false); the others step.
    NextStep {
        /// Which environments to reset.
        mask: &'a [bool],
        /// Their seeds.
        seeds: &'a [u64],
    },
    /// SB3's same-step reset: every environment steps; one whose episode ends writes its
    /// final observation to `final_obs` and is reset with `seeds[k]` at once.
    SameStep {
        /// The seed of each environment's next episode.
        seeds: &'a [u64],
    },
}

/// N agent environments of one configuration, stepped in parallel.
#[derive(Debug, Clone)]
pub struct AgentBatch {
    envs: Vec<AgentEnv>,
    ends: Vec<Option<EpisodeEnd>>,
}

/// Below this many environments a batch steps them on the calling thread (rayon's fork-join
/// costs more than it saves).
const PARALLEL_MIN: usize = 4;

/// One environment's share of a batch call: the environment and its rows of every buffer.
struct Row<'r> {
    k: usize,
    env: &'r mut AgentEnv,
    end: &'r mut Option<EpisodeEnd>,
    action: [f64; MAX_ACT_DIM],
    obs: &'r mut [f32],
    info: &'r mut [f64],
    reward: &'r mut f64,
    terminated: &'r mut bool,
    truncated: &'r mut bool,
    rule_count: &'r mut i64,
    final_obs: Option<&'r mut [f32]>,
    actuation: Option<(&'r mut [f64], &'r mut [i64])>,
    privileged: Option<&'r mut [f64]>,
}

impl Row<'_> {
    fn write(&mut self) {
        self.env.observe(self.obs);
        self.env.info(self.info);
        *self.rule_count = self.env.rule_count() as i64;
        if let Some((info, flags)) = self.actuation.as_mut() {
            flags.copy_from_slice(&self.env.actuation_info(info).flags());
        }
        if let Some(p) = self.privileged.as_deref_mut() {
            self.env.privileged(p);
        }
    }
}

fn for_each_row<'r>(rows: Vec<Row<'r>>, work: impl Fn(Row<'r>) + Sync + Send) {
    if rows.len() < PARALLEL_MIN {
        rows.into_iter().for_each(work);
    } else {
        rows.into_par_iter().for_each(work);
    }
}

impl AgentBatch {
    /// `n` copies of an environment over `scenario` (validated here, once; at least one).
    pub fn new(cfg: AgentConfig, scenario: &Scenario, n: usize) -> Result<Self, ConfigError> {
        AgentBatch::from_valid(cfg, scenario.clone().validated()?, n)
    }

    /// `n` copies of an environment over an already valid scenario.
    pub fn from_valid(
        cfg: AgentConfig,
        scenario: ValidScenario,
        n: usize,
    ) -> Result<Self, ConfigError> {
        if n == 0 {
            return Err(ConfigError::invalid(
                "num_envs",
                "a batch needs at least one environment: allowed >= 1",
            ));
        }
        let env = AgentEnv::from_valid(cfg, scenario)?;
        Ok(AgentBatch {
            envs: vec![env; n],
            ends: vec![None; n],
        })
    }

    /// Number of environments.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Always false: a batch has at least one member.
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// The members.
    pub fn envs(&self) -> &[AgentEnv] {
        &self.envs
    }

    /// Number of action components.
    pub fn act_dim(&self) -> usize {
        self.envs[0].act_dim()
    }

    /// Length of one observation.
    pub fn obs_dim(&self) -> usize {
        self.envs[0].obs_dim()
    }

    /// The configuration every member shares.
    pub fn config(&self) -> &AgentConfig {
        self.envs[0].config()
    }

    /// The base scenario every member shares.
    pub fn base_scenario(&self) -> &ValidScenario {
        self.envs[0].base_scenario()
    }

    /// True when the base scenario or some member's current episode has rotors: the
    /// actuation buffers should be lent ([`BatchOut::actuation`]).
    pub fn actuated(&self) -> bool {
        self.base_scenario().actuation.model != ActuationModel::Ideal
            || self.envs.iter().any(AgentEnv::actuated)
    }

    /// How the episode of environment `k` ended at the last batch step that ended it (taken
    /// by the caller; None if it did not end).
    pub fn take_end(&mut self, k: usize) -> Option<EpisodeEnd> {
        self.ends.get_mut(k).and_then(Option::take)
    }

    /// Sizes of the inputs and buffers against the batch ([`AgentError::Input`] naming the
    /// first wrong one).
    fn check(
        &self,
        actions: Option<usize>,
        seeds: usize,
        mask: Option<&[bool]>,
        out: &BatchOut,
    ) -> Result<(), AgentError> {
        let n = self.envs.len();
        let bad = |name: &str, got: usize, want: usize| {
            AgentError::Input(ConfigError::invalid(
                name,
                format!("got {got} values for {n} environments: allowed {want}"),
            ))
        };
        if let Some(len) = actions {
            let dim = self.act_dim();
            if len != n * dim {
                return Err(bad("actions", len, n * dim));
            }
        }
        if seeds != n {
            return Err(bad("seeds", seeds, n));
        }
        if let Some(m) = mask {
            if m.len() != n {
                return Err(bad("reset_mask", m.len(), n));
            }
        }
        let od = self.obs_dim();
        if self.config().privileged != out.privileged.is_some() {
            return Err(AgentError::Input(ConfigError::invalid(
                "privileged",
                format!(
                    "lent = {}: allowed exactly when the configuration's privileged = {}",
                    out.privileged.is_some(),
                    self.config().privileged
                ),
            )));
        }
        for (name, len, want) in [
            ("obs", out.obs.len(), n * od),
            ("info", out.info.len(), n * INFO_LEN),
            ("reward", out.reward.len(), n),
            ("terminated", out.terminated.len(), n),
            ("truncated", out.truncated.len(), n),
            ("rule_count", out.rule_count.len(), n),
            (
                "final_obs",
                out.final_obs.as_ref().map_or(n * od, |f| f.len()),
                n * od,
            ),
            (
                "privileged",
                out.privileged.as_ref().map_or(n * PRIV_LEN, |p| p.len()),
                n * PRIV_LEN,
            ),
            (
                "actuation",
                out.actuation
                    .as_ref()
                    .map_or(n * ACT_INFO_LEN, |a| a.info.len()),
                n * ACT_INFO_LEN,
            ),
            (
                "actuation_flags",
                out.actuation
                    .as_ref()
                    .map_or(n * ACT_FLAGS, |a| a.flags.len()),
                n * ACT_FLAGS,
            ),
        ] {
            if len != want {
                return Err(bad(name, len, want));
            }
        }
        Ok(())
    }

    /// One [`Row`] per environment; `actions` holds one clipped action per environment (or
    /// is empty for a reset).
    fn rows<'r>(&'r mut self, actions: &[[f64; MAX_ACT_DIM]], out: BatchOut<'r>) -> Vec<Row<'r>> {
        let od = self.obs_dim();
        let mut fin = out.final_obs.map(|f| f.chunks_mut(od));
        let mut prv = out.privileged.map(|p| p.chunks_mut(PRIV_LEN));
        let mut act = out.actuation.map(|a| {
            a.info
                .chunks_mut(ACT_INFO_LEN)
                .zip(a.flags.chunks_mut(ACT_FLAGS))
        });
        self.envs
            .iter_mut()
            .zip(self.ends.iter_mut())
            .zip(out.obs.chunks_mut(od))
            .zip(out.info.chunks_mut(INFO_LEN))
            .zip(out.reward.iter_mut())
            .zip(out.terminated.iter_mut())
            .zip(out.truncated.iter_mut())
            .zip(out.rule_count.iter_mut())
            .enumerate()
            .map(
                |(
                    k,
                    (((((((env, end), obs), info), reward), terminated), truncated), rule_count),
                )| {
                    Row {
                        k,
                        env,
                        end,
                        action: actions.get(k).copied().unwrap_or([0.0; MAX_ACT_DIM]),
                        obs,
                        info,
                        reward,
                        terminated,
                        truncated,
                        rule_count,
                        final_obs: fin.as_mut().and_then(Iterator::next),
                        actuation: act.as_mut().and_then(Iterator::next),
                        privileged: prv.as_mut().and_then(Iterator::next),
                    }
                },
            )
            .collect()
    }

    /// Resets every environment with `mask[k]` (all when `mask` is None) with `seeds[k]`,
    /// writing their observations, infos and rule counts (rewards and flags are zeroed). The
    /// scenario, if given, applies to every environment reset; it is checked against the
    /// agent configuration once, before anything moves.
    pub fn reset(
        &mut self,
        seeds: &[u64],
        mask: Option<&[bool]>,
        scenario: Option<ValidScenario>,
        out: BatchOut,
    ) -> Result<(), AgentError> {
        self.check(None, seeds.len(), mask, &out)?;
        let plan = scenario.map(|sc| self.envs[0].plan_for(sc)).transpose()?;
        let plan = plan.as_ref();
        let rows = self.rows(&[], out);
        for_each_row(rows, |mut row| {
            if mask.is_none_or(|m| m[row.k]) {
                row.env.reset_planned(seeds[row.k], plan);
                *row.end = None;
                *row.reward = 0.0;
                *row.terminated = false;
                *row.truncated = false;
                row.write();
            }
        });
        Ok(())
    }

    /// One agent step of every environment with `actions` (`N x act_dim`, row-major), in
    /// parallel. Every action is checked first: on error nothing moves. Returns how many
    /// episodes ended at this step.
    pub fn step(
        &mut self,
        actions: &[f64],
        autoreset: Autoreset,
        out: BatchOut,
    ) -> Result<usize, AgentError> {
        let (seeds, mask) = match autoreset {
            Autoreset::NextStep { mask, seeds } => (seeds, Some(mask)),
            Autoreset::SameStep { seeds } => (seeds, None),
        };
        self.check(Some(actions.len()), seeds.len(), mask, &out)?;
        let same_step = mask.is_none();
        if same_step && out.final_obs.is_none() {
            return Err(AgentError::Input(ConfigError::invalid(
                "final_obs",
                "a same-step reset needs it",
            )));
        }
        let dim = self.act_dim();
        let resets = |k: usize| mask.is_some_and(|m| m[k]);
        let mut clipped = Vec::with_capacity(self.envs.len());
        for (k, (env, a)) in self.envs.iter().zip(actions.chunks(dim)).enumerate() {
            if resets(k) {
                clipped.push([0.0; MAX_ACT_DIM]);
                continue;
            }
            if let Some(e) = env.step_blocked() {
                return Err(match e {
                    AgentError::NeedsReset(_) if env.started() => AgentError::NeedsReset(
                        "an environment's episode is over: reset it before step()",
                    ),
                    e => e,
                });
            }
            clipped.push(env.clip_action_at(a, &Loc::root().key("actions").index(k))?);
        }
        let ended = AtomicUsize::new(0);
        let rows = self.rows(&clipped, out);
        for_each_row(rows, |mut row| {
            let k = row.k;
            if resets(k) {
                row.env.reset_planned(seeds[k], None);
                *row.end = None;
                *row.reward = 0.0;
                *row.terminated = false;
                *row.truncated = false;
                row.write();
                return;
            }
            // Checked above: the environment may step and the action is clipped and finite.
            let o = row.env.step_clipped(&row.action);
            *row.reward = o.reward;
            *row.terminated = o.terminated;
            *row.truncated = o.truncated;
            let done = o.terminated || o.truncated;
            if done {
                ended.fetch_add(1, Ordering::Relaxed);
                *row.end = Some(EpisodeEnd {
                    termination: row.env.termination(),
                    metrics: row.env.metrics(),
                });
            }
            row.write();
            if same_step && done {
                if let Some(f) = row.final_obs.as_deref_mut() {
                    f.copy_from_slice(row.obs);
                }
                row.env.reset_planned(seeds[k], None);
                row.env.observe(row.obs);
            }
        });
        Ok(ended.into_inner())
    }
}
