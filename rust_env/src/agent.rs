//! The agent's view of a simulation, as the Gymnasium environments of `uam_gym` present it:
//! actions mapped to controller [`Overrides`], the observation, the reward and the episode
//! end. Pure Rust (no Python) so that the single environment, the vector environment and the
//! SB3 adapter share one implementation, and so that [`AgentBatch`] can step N environments
//! in parallel without the interpreter.
//!
//! # Actions
//! Every action component lives in `[-1, 1]`; values outside are clipped, non-finite values
//! are an error.
//! - [`ActionMode::Residual`] (8 components): a generalised force added to E16,
//!   `residual_i = authority_i a_i` (N on x, y, z; N m on the other channels). The zero
//!   action is the paper's controller.
//! - [`ActionMode::Gains`] (3 components): `rho_1 = rho_1_nom r_0^a_0`,
//!   `rho_2 = rho_2_nom r_1^a_1`, `Gamma scale = r_2^a_2` with `r = gain_range`. The zero
//!   action gives the scenario's nominal gains exactly.
//!
//! # Observation ([`OBS_DIM`] = 36 `f32`, each in `[-OBS_CLIP, OBS_CLIP]`)
//! | index | feature |
//! |---|---|
//! | 0–7 | `symlog(eps1 / EPS1_SCALE)`, true errors at the end of the step |
//! | 8–15 | `symlog(eps2 / EPS2_SCALE)` |
//! | 16–23 | `symlog(d_hat / D_HAT_SCALE)`, the estimate of the last control update |
//! | 24 | time to go `clip((t_a - t) / (t_a - t_0), 0, 1)` |
//! | 25 | episode progress `clip(t / T, 0, 1)` |
//! | 26–35 | `sin, cos` of the reference phases: x, y, q1, q2, yaw |
//!
//! `symlog(x) = sign(x) ln(1 + |x|)`, then clipped to `OBS_CLIP`; NaN maps to 0, so the
//! observation is always finite.
//!
//! # Reward
//! `r = -(w_eps1 |eps1|^2 + w_eps2 |eps2|^2 + w_action |a|^2) - w_termination [terminated]`,
//! with the SI errors at the end of the step clipped to `ERR_CLIP` = 10 per component (so the
//! reward is finite even on a diverged run) and `a` the clipped action.

use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::controller::Overrides;
use crate::error::{check, ConfigError, Termination};
use crate::estimator::Estimator;
use crate::metrics::Metrics;
use crate::scenario::Scenario;
use crate::sim::Sim;
use crate::types::{Vec8, NDOF};

/// Length of the observation vector.
pub const OBS_DIM: usize = 36;
/// Largest action dimension (the residual's).
pub const MAX_ACT_DIM: usize = NDOF;
/// Rows of the per-step info block: `eps1, eps2, d, d_hat, tau`, each of [`NDOF`] values.
pub const INFO_ROWS: usize = 5;
/// Length of the per-step info block.
pub const INFO_LEN: usize = INFO_ROWS * NDOF;
/// Scale of `eps1` in the observation, m or rad: `symlog(eps1 / 0.01)` resolves mm while
/// staying below 10 up to the 100-m divergence bound.
pub const EPS1_SCALE: f64 = 0.01;
/// Scale of `eps2` in the observation, m/s or rad/s.
pub const EPS2_SCALE: f64 = 0.1;
/// Scale of `d_hat` in the observation, N or N m.
pub const D_HAT_SCALE: f64 = 0.1;
/// Bound of every observation component.
pub const OBS_CLIP: f64 = 10.0;
/// Per-component bound on the SI errors entering the reward, m, rad, m/s or rad/s: keeps
/// the reward of a diverging step within a few hundred, so one step cannot swamp a critic.
pub const ERR_CLIP: f64 = 10.0;
/// Default residual authority per channel: twice the paper's disturbance amplitude
/// (2 N on x, y, z; 0.4 N m on phi, theta, psi, q1, q2).
pub const DEFAULT_AUTHORITY: [f64; NDOF] = [2.0, 2.0, 2.0, 0.4, 0.4, 0.4, 0.4, 0.4];
/// Default gain ranges `[r_rho1, r_rho2, r_gamma]`: `rho_1, rho_2` within a factor 3 of
/// nominal, the `Gamma` scale within `[0.1, 10]`.
pub const DEFAULT_GAIN_RANGE: [f64; 3] = [3.0, 3.0, 10.0];

/// What the agent's action drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ActionMode {
    /// An additive generalised force on top of the paper's control (8 components).
    Residual,
    /// A schedule of `rho_1`, `rho_2` and the `Gamma` scale (3 components).
    Gains,
}

impl ActionMode {
    /// Number of action components.
    pub fn act_dim(&self) -> usize {
        match self {
            ActionMode::Residual => NDOF,
            ActionMode::Gains => 3,
        }
    }
}

/// Weights of the reward terms; all must be finite and `>= 0`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardWeights {
    /// Weight of `|eps1|^2` (per m^2 or rad^2).
    pub eps1: f64,
    /// Weight of `|eps2|^2` (per (m/s)^2 or (rad/s)^2).
    pub eps2: f64,
    /// Weight of `|a|^2` (dimensionless action).
    pub action: f64,
    /// Penalty paid once when the episode terminates (diverges); without it an agent facing
    /// negative rewards could learn to end the episode early.
    pub termination: f64,
}

impl Default for RewardWeights {
    fn default() -> Self {
        RewardWeights {
            eps1: 1.0,
            eps2: 0.1,
            action: 0.01,
            termination: 100.0,
        }
    }
}

/// Settings of the agent's interface. `Default` is the residual environment's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AgentConfig {
    /// What the action drives.
    pub mode: ActionMode,
    /// Agent period, s: an integer multiple of the scenario's physics step `sim.dt`.
    pub agent_period: f64,
    /// Residual authority per channel (N or N m per unit action), `> 0`.
    pub authority: [f64; NDOF],
    /// Gain ranges `[r_rho1, r_rho2, r_gamma]`, each `>= 1`.
    pub gain_range: [f64; 3],
    /// Reward weights.
    pub reward_weights: RewardWeights,
}

impl Default for AgentConfig {
    fn default() -> Self {
        AgentConfig {
            mode: ActionMode::Residual,
            agent_period: 0.01,
            authority: DEFAULT_AUTHORITY,
            gain_range: DEFAULT_GAIN_RANGE,
            reward_weights: RewardWeights::default(),
        }
    }
}

impl AgentConfig {
    /// Checks every field against the scenario it will drive; returns the number of physics
    /// steps per agent step. Errors name the field as the Python keyword does
    /// (`agent_period`, `authority[3]`, `reward_weights.eps1`).
    pub fn validate(&self, scenario: &Scenario) -> Result<u64, ConfigError> {
        let dt = scenario.sim.dt;
        let duration = scenario.sim.duration;
        check::positive("agent_period", self.agent_period)?;
        if self.agent_period < dt * (1.0 - 1e-9) || self.agent_period > duration {
            return Err(ConfigError::out_of_range(
                "agent_period",
                self.agent_period,
                format!("[sim.dt = {dt}, sim.duration = {duration}]"),
            ));
        }
        let ratio = self.agent_period / dt;
        let n = ratio.round();
        if (ratio - n).abs() > 1e-6 * n {
            return Err(ConfigError::invalid(
                "agent_period",
                format!(
                    "{} s is not an integer multiple of sim.dt = {dt} s: allowed k * sim.dt",
                    self.agent_period
                ),
            ));
        }
        for (k, &a) in self.authority.iter().enumerate() {
            check::positive(&format!("authority[{k}]"), a)?;
        }
        for (k, &r) in self.gain_range.iter().enumerate() {
            check::finite(&format!("gain_range[{k}]"), r)?;
            if r < 1.0 {
                return Err(ConfigError::out_of_range(
                    format!("gain_range[{k}]"),
                    r,
                    "[1, inf)",
                ));
            }
        }
        let w = &self.reward_weights;
        check::non_negative("reward_weights.eps1", w.eps1)?;
        check::non_negative("reward_weights.eps2", w.eps2)?;
        check::non_negative("reward_weights.action", w.action)?;
        check::non_negative("reward_weights.termination", w.termination)?;
        Ok(n as u64)
    }
}

/// What one agent step returns besides the observation and info.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutcome {
    /// The reward of the step.
    pub reward: f64,
    /// The episode diverged (see [`AgentEnv::termination`]).
    pub terminated: bool,
    /// The episode reached its duration.
    pub truncated: bool,
}

/// Misuse of an [`AgentEnv`] (not a configuration problem).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AgentError {
    /// An invalid configuration or action value.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// `step` before the first `reset`, or after the episode ended.
    #[error("{0}")]
    NeedsReset(&'static str),
}

/// One environment: a [`Sim`] driven every `agent_period` by an action.
#[derive(Debug, Clone)]
pub struct AgentEnv {
    cfg: AgentConfig,
    n_sub: u64,
    base: Scenario,
    on_base: bool,
    sim: Sim,
    nominal: Overrides,
    started: bool,
    seed: u64,
    /// Actions of the current episode (clipped), kept only when recording; with the seed and
    /// the scenario they reproduce the episode exactly (used to pickle).
    log: Option<Vec<f64>>,
}

fn symlog(x: f64) -> f64 {
    if x.is_nan() {
        0.0
    } else {
        (x.signum() * x.abs().ln_1p()).clamp(-OBS_CLIP, OBS_CLIP)
    }
}

impl AgentEnv {
    /// An environment over `scenario` (validated, with `cfg`). It must be [`reset`](Self::reset)
    /// before the first step.
    pub fn new(cfg: AgentConfig, scenario: &Scenario) -> Result<Self, ConfigError> {
        let n_sub = cfg.validate(scenario)?;
        let sim = Sim::with_seed(scenario, scenario.seed)?;
        Ok(AgentEnv {
            cfg,
            n_sub,
            base: scenario.clone(),
            on_base: true,
            nominal: Overrides::nominal(&scenario.controller),
            sim,
            started: false,
            seed: scenario.seed,
            log: None,
        })
    }

    /// Keep (or stop keeping) the actions of each episode, for [`AgentEnv::episode_actions`].
    pub fn set_recording(&mut self, on: bool) {
        self.log = if on { Some(Vec::new()) } else { None };
    }

    /// The configuration.
    pub fn config(&self) -> &AgentConfig {
        &self.cfg
    }

    /// Physics steps per agent step.
    pub fn substeps(&self) -> u64 {
        self.n_sub
    }

    /// Number of action components.
    pub fn act_dim(&self) -> usize {
        self.cfg.mode.act_dim()
    }

    /// The scenario every reset without an explicit one uses.
    pub fn base_scenario(&self) -> &Scenario {
        &self.base
    }

    /// The simulation of the current episode.
    pub fn sim(&self) -> &Sim {
        &self.sim
    }

    /// The current episode's seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// True once reset and until the episode ends.
    pub fn running(&self) -> bool {
        self.started && !self.sim.done()
    }

    /// The clipped actions of the current episode, flattened (`act_dim` per step), if
    /// recording.
    pub fn episode_actions(&self) -> Option<&[f64]> {
        self.log.as_deref()
    }

    /// Starts an episode with seed `seed`, on `scenario` if given (validated against the
    /// agent config first; the environment is unchanged on error) or else on the base
    /// scenario.
    pub fn reset(&mut self, seed: u64, scenario: Option<&Scenario>) -> Result<(), ConfigError> {
        match scenario {
            Some(sc) => {
                let n_sub = self.cfg.validate(sc)?;
                self.sim = Sim::with_seed(sc, seed)?;
                self.n_sub = n_sub;
                self.nominal = Overrides::nominal(&sc.controller);
                self.on_base = false;
            }
            None if !self.on_base => {
                self.n_sub = self.cfg.validate(&self.base)?;
                self.sim = Sim::with_seed(&self.base, seed)?;
                self.nominal = Overrides::nominal(&self.base.controller);
                self.on_base = true;
            }
            None => self.sim.reset(seed),
        }
        self.seed = seed;
        self.started = true;
        if let Some(log) = self.log.as_mut() {
            log.clear();
        }
        Ok(())
    }

    /// The overrides an action gives (the action already clipped and finite).
    pub fn overrides(&self, a: &[f64]) -> Overrides {
        let mut ov = self.nominal;
        match self.cfg.mode {
            ActionMode::Residual => {
                ov.residual = Vec8::from_fn(|k, _| self.cfg.authority[k] * a[k]);
            }
            ActionMode::Gains => {
                let r = &self.cfg.gain_range;
                // r^0 = 1 exactly, so the zero action is the nominal controller bit for bit.
                ov.rho_1 *= r[0].powf(a[0]);
                ov.rho_2 *= r[1].powf(a[1]);
                ov.gamma_scale = r[2].powf(a[2]);
            }
        }
        ov
    }

    /// Checks and clips an action: `action.len()` must be [`AgentEnv::act_dim`] and every
    /// component finite; components outside `[-1, 1]` are clipped.
    pub fn clip_action(&self, action: &[f64]) -> Result<[f64; MAX_ACT_DIM], ConfigError> {
        let n = self.act_dim();
        if action.len() != n {
            return Err(ConfigError::invalid(
                "action",
                format!("got {} components: allowed exactly {n}", action.len()),
            ));
        }
        let mut a = [0.0; MAX_ACT_DIM];
        for (k, &v) in action.iter().enumerate() {
            check::finite(&format!("action[{k}]"), v)?;
            a[k] = v.clamp(-1.0, 1.0);
        }
        Ok(a)
    }

    /// One agent step: `agent_period` of physics with the action's overrides (fewer steps if
    /// the episode ends first).
    pub fn step(&mut self, action: &[f64]) -> Result<StepOutcome, AgentError> {
        if !self.started {
            return Err(AgentError::NeedsReset("call reset() before step()"));
        }
        if self.sim.done() {
            return Err(AgentError::NeedsReset(
                "the episode is over (terminated or truncated): call reset() before step()",
            ));
        }
        let a = self.clip_action(action)?;
        let ov = self.overrides(&a);
        self.sim.step(self.n_sub, &ov)?;
        let n = self.act_dim();
        if let Some(log) = self.log.as_mut() {
            log.extend_from_slice(&a[..n]);
        }
        let terminated = self.sim.terminated().is_some();
        let w = &self.cfg.reward_weights;
        let (e1, e2) = self.sim.true_errors();
        let sq = |v: &Vec8| -> f64 {
            v.iter()
                .map(|x| {
                    let c = if x.is_nan() {
                        ERR_CLIP
                    } else {
                        x.clamp(-ERR_CLIP, ERR_CLIP)
                    };
                    c * c
                })
                .sum()
        };
        let effort: f64 = a[..n].iter().map(|x| x * x).sum();
        let mut reward = -(w.eps1 * sq(&e1) + w.eps2 * sq(&e2) + w.action * effort);
        if terminated {
            reward -= w.termination;
        }
        Ok(StepOutcome {
            reward,
            terminated,
            truncated: self.sim.truncated(),
        })
    }

    /// Replays `actions` (flattened, `act_dim` per step) from a reset with `seed` on
    /// `scenario` (or the base): the exact state the original episode reached.
    pub fn replay(
        &mut self,
        seed: u64,
        scenario: Option<&Scenario>,
        actions: &[f64],
    ) -> Result<(), AgentError> {
        self.reset(seed, scenario)?;
        for a in actions.chunks(self.act_dim()) {
            self.step(a)?;
        }
        Ok(())
    }

    /// Why the episode terminated, if it did.
    pub fn termination(&self) -> Option<Termination> {
        self.sim.terminated()
    }

    /// Writes the observation (see the module docs) into `out[..OBS_DIM]`.
    pub fn observe(&self, out: &mut [f32]) {
        let sim = &self.sim;
        let sc = sim.scenario();
        let t = sim.t();
        let (e1, e2) = sim.true_errors();
        let d_hat = sim.last_control().map(|r| r.d_hat).unwrap_or_default();
        for k in 0..NDOF {
            out[k] = symlog(e1[k] / EPS1_SCALE) as f32;
            out[NDOF + k] = symlog(e2[k] / EPS2_SCALE) as f32;
            out[2 * NDOF + k] = symlog(d_hat[k] / D_HAT_SCALE) as f32;
        }
        let c = &sc.controller;
        out[24] = ((c.t_a - t) / (c.t_a - c.t_0)).clamp(0.0, 1.0) as f32;
        out[25] = (t / sc.sim.duration).clamp(0.0, 1.0) as f32;
        let r = &sc.reference;
        let phases = [
            r.xy_omega[0] * t + r.xy_phase[0],
            r.xy_omega[1] * t + r.xy_phase[1],
            r.joint_omega[0] * t,
            r.joint_omega[1] * t,
            r.yaw_omega * t,
        ];
        for (k, p) in phases.iter().enumerate() {
            let (s, co) = p.sin_cos();
            out[26 + 2 * k] = s as f32;
            out[27 + 2 * k] = co as f32;
        }
    }

    /// Writes `eps1, eps2` (true, SI, at the end of the step) and `d, d_hat, tau` (of the
    /// last control update; zero before the first) into `out[..INFO_LEN]`, row by row.
    pub fn info(&self, out: &mut [f64]) {
        let (e1, e2) = self.sim.true_errors();
        out[..NDOF].copy_from_slice(e1.as_slice());
        out[NDOF..2 * NDOF].copy_from_slice(e2.as_slice());
        match self.sim.last_control() {
            Some(r) => {
                out[2 * NDOF..3 * NDOF].copy_from_slice(r.d.as_slice());
                out[3 * NDOF..4 * NDOF].copy_from_slice(r.d_hat.as_slice());
                out[4 * NDOF..5 * NDOF].copy_from_slice(r.tau.as_slice());
            }
            None => out[2 * NDOF..INFO_LEN].fill(0.0),
        }
    }

    /// Rules in the estimator's base now.
    pub fn rule_count(&self) -> usize {
        self.sim.estimator().rule_count()
    }

    /// The §7 metrics of the episode so far.
    pub fn metrics(&self) -> Metrics {
        self.sim.metrics()
    }

    /// `n` samples of the desired position `p_d` over the episode, `[x, y, z]` per row.
    pub fn reference_path(&self, n: usize) -> Vec<[f64; 3]> {
        let sc = self.sim.scenario();
        let last = n.saturating_sub(1).max(1) as f64;
        (0..n)
            .map(|k| {
                let r = sc.reference.eval(sc.sim.duration * k as f64 / last);
                [r.xi[0], r.xi[1], r.xi[2]]
            })
            .collect()
    }
}

/// The end of an episode inside a batch step, kept for the caller (the environment may
/// already have been reset).
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeEnd {
    /// Why it terminated (None: truncated).
    pub termination: Option<Termination>,
    /// The §7 metrics.
    pub metrics: Metrics,
}

/// Output buffers of a batch step, one row per environment.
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
    action: &'r [f64],
    obs: &'r mut [f32],
    info: &'r mut [f64],
    reward: &'r mut f64,
    terminated: &'r mut bool,
    truncated: &'r mut bool,
    rule_count: &'r mut i64,
    final_obs: Option<&'r mut [f32]>,
}

impl Row<'_> {
    fn write(&mut self) {
        self.env.observe(self.obs);
        self.env.info(self.info);
        *self.rule_count = self.env.rule_count() as i64;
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
    /// `n` copies of an environment over `scenario` (at least one).
    pub fn new(cfg: AgentConfig, scenario: &Scenario, n: usize) -> Result<Self, ConfigError> {
        if n == 0 {
            return Err(ConfigError::invalid(
                "num_envs",
                "a batch needs at least one environment: allowed >= 1",
            ));
        }
        let env = AgentEnv::new(cfg, scenario)?;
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

    /// The members, mutably.
    pub fn envs_mut(&mut self) -> &mut [AgentEnv] {
        &mut self.envs
    }

    /// How the episode of environment `k` ended at the last batch step that ended it (taken
    /// by the caller; None if it did not end).
    pub fn take_end(&mut self, k: usize) -> Option<EpisodeEnd> {
        self.ends.get_mut(k).and_then(Option::take)
    }

    fn check(
        &self,
        actions: Option<usize>,
        seeds: usize,
        mask: Option<&[bool]>,
        out: &BatchOut,
    ) -> Result<(), ConfigError> {
        let n = self.envs.len();
        let bad = |name: &str, got: usize, want: usize| {
            ConfigError::invalid(
                name,
                format!("got {got} values for {n} environments: allowed {want}"),
            )
        };
        if let Some(len) = actions {
            let dim = self.envs[0].act_dim();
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
        for (name, len, want) in [
            ("obs", out.obs.len(), n * OBS_DIM),
            ("info", out.info.len(), n * INFO_LEN),
            ("reward", out.reward.len(), n),
            ("terminated", out.terminated.len(), n),
            ("truncated", out.truncated.len(), n),
            ("rule_count", out.rule_count.len(), n),
            (
                "final_obs",
                out.final_obs.as_ref().map_or(n * OBS_DIM, |f| f.len()),
                n * OBS_DIM,
            ),
        ] {
            if len != want {
                return Err(bad(name, len, want));
            }
        }
        Ok(())
    }

    fn rows<'r>(&'r mut self, actions: &'r [f64], out: BatchOut<'r>) -> Vec<Row<'r>> {
        let dim = self.envs[0].act_dim();
        let mut fin = out.final_obs.map(|f| f.chunks_mut(OBS_DIM));
        let mut act = actions.chunks(dim);
        self.envs
            .iter_mut()
            .zip(self.ends.iter_mut())
            .zip(out.obs.chunks_mut(OBS_DIM))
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
                        action: act.next().unwrap_or(&[]),
                        obs,
                        info,
                        reward,
                        terminated,
                        truncated,
                        rule_count,
                        final_obs: fin.as_mut().and_then(Iterator::next),
                    }
                },
            )
            .collect()
    }

    /// Resets every environment with `mask[k]` (all when `mask` is None) with `seeds[k]`,
    /// writing their observations, infos and rule counts (rewards and flags are zeroed). The
    /// scenario, if given, applies to every environment reset.
    pub fn reset(
        &mut self,
        seeds: &[u64],
        mask: Option<&[bool]>,
        scenario: Option<&Scenario>,
        out: BatchOut,
    ) -> Result<(), ConfigError> {
        self.check(None, seeds.len(), mask, &out)?;
        if let Some(sc) = scenario {
            sc.validate()?;
            self.envs[0].config().validate(sc)?;
        }
        let rows = self.rows(&[], out);
        for_each_row(rows, |mut row| {
            if mask.is_none_or(|m| m[row.k]) {
                // Validated above: the reset cannot fail.
                let _ = row.env.reset(seeds[row.k], scenario);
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
            return Err(ConfigError::invalid("final_obs", "a same-step reset needs it").into());
        }
        let dim = self.envs[0].act_dim();
        for (k, (env, a)) in self.envs.iter().zip(actions.chunks(dim)).enumerate() {
            if mask.is_some_and(|m| m[k]) {
                continue;
            }
            if !env.started {
                return Err(AgentError::NeedsReset("call reset() before step()"));
            }
            if env.sim.done() {
                return Err(AgentError::NeedsReset(
                    "an environment's episode is over: reset it before step()",
                ));
            }
            env.clip_action(a).map_err(|e| match e {
                ConfigError::NotFinite { field, value } => ConfigError::NotFinite {
                    field: field.replacen("action", &format!("actions[{k}]"), 1),
                    value,
                },
                other => other,
            })?;
        }
        let ended = AtomicUsize::new(0);
        let rows = self.rows(actions, out);
        for_each_row(rows, |mut row| {
            let k = row.k;
            if mask.is_some_and(|m| m[k]) {
                let _ = row.env.reset(seeds[k], None);
                *row.end = None;
                *row.reward = 0.0;
                *row.terminated = false;
                *row.truncated = false;
                row.write();
                return;
            }
            // Checked above: the step cannot fail.
            let o = row.env.step(row.action).unwrap_or(StepOutcome {
                reward: 0.0,
                terminated: false,
                truncated: false,
            });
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
                let _ = row.env.reset(seeds[k], None);
                row.env.observe(row.obs);
            }
        });
        Ok(ended.into_inner())
    }
}
