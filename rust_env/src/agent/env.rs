//! One agent environment: its configuration, the action maps, the observation and the
//! reward (see the [module docs](super)).

use serde::{Deserialize, Serialize};

use crate::actuation::{ActuationModel, MAX_ROTORS};
use crate::controller::{Law, Overrides};
use crate::error::{check, Category, ConfigError, Loc, Termination};
use crate::estimator::Estimator;
use crate::metrics::Metrics;
use crate::scenario::{Scenario, ValidScenario};
use crate::sim::Sim;
use crate::types::{Vec8, NDOF};

/// Offset of `symlog(eps1 / EPS1_SCALE)` (8 entries) in the observation.
pub const OBS_EPS1: usize = 0;
/// Offset of `symlog(eps2 / EPS2_SCALE)` (8 entries).
pub const OBS_EPS2: usize = OBS_EPS1 + NDOF;
/// Offset of `symlog(d_hat / D_HAT_SCALE)` (8 entries).
pub const OBS_D_HAT: usize = OBS_EPS2 + NDOF;
/// Index of the time to go to `t_a`, `clip((t_a - t) / (t_a - t_0), 0, 1)`.
pub const OBS_TIME_TO_GO: usize = OBS_D_HAT + NDOF;
/// Index of the episode progress `clip(t / T, 0, 1)`.
pub const OBS_PROGRESS: usize = OBS_TIME_TO_GO + 1;
/// Reference phases in the observation: x, y, q1, q2, yaw.
pub const N_PHASES: usize = 5;
/// Offset of the `sin, cos` pairs of the reference phases (`2 N_PHASES` entries).
pub const OBS_PHASES: usize = OBS_PROGRESS + 1;
/// Length of the observation vector.
pub const OBS_DIM: usize = OBS_PHASES + 2 * N_PHASES;
/// The observation's named slices `(name, start, stop)`, in order, covering `0..OBS_DIM`.
pub const OBS_LAYOUT: [(&str, usize, usize); 6] = [
    ("eps1", OBS_EPS1, OBS_EPS2),
    ("eps2", OBS_EPS2, OBS_D_HAT),
    ("d_hat", OBS_D_HAT, OBS_TIME_TO_GO),
    ("time_to_go", OBS_TIME_TO_GO, OBS_PROGRESS),
    ("progress", OBS_PROGRESS, OBS_PHASES),
    ("phases", OBS_PHASES, OBS_DIM),
];
/// Names of the per-step info rows, in the order of [`AgentEnv::info`].
pub const INFO_KEYS: [&str; INFO_ROWS] = ["eps1", "eps2", "d", "d_hat", "tau", "tau_applied"];
/// Largest action dimension (the residual's).
pub const MAX_ACT_DIM: usize = NDOF;
/// Rows of the per-step info block: `eps1, eps2, d, d_hat, tau, tau_applied`, each of
/// [`NDOF`] values.
pub const INFO_ROWS: usize = 6;
/// Length of the per-step info block.
pub const INFO_LEN: usize = INFO_ROWS * NDOF;
/// Offset of the applied rotor thrusts ([`MAX_ROTORS`] entries, zero beyond the rotor
/// count) in the actuation info block ([`AgentEnv::actuation_info`]).
pub const ACT_ROTOR_THRUST: usize = 0;
/// Offset of the rotor thrust commands ([`MAX_ROTORS`] entries).
pub const ACT_ROTOR_COMMAND: usize = ACT_ROTOR_THRUST + MAX_ROTORS;
/// Offset of the quadrotor's commanded attitude `[phi_c, theta_c, psi_d]` (3 entries).
pub const ACT_COMMANDED_ATTITUDE: usize = ACT_ROTOR_COMMAND + MAX_ROTORS;
/// Length of the actuation info block.
pub const ACT_INFO_LEN: usize = ACT_COMMANDED_ATTITUDE + 3;
/// The actuation info block's named slices `(name, start, stop)`, in order; the info keys
/// they become (the rotor slices cut to the rotor count).
pub const ACT_INFO_LAYOUT: [(&str, usize, usize); 3] = [
    ("rotor_thrust", ACT_ROTOR_THRUST, ACT_ROTOR_COMMAND),
    ("rotor_command", ACT_ROTOR_COMMAND, ACT_COMMANDED_ATTITUDE),
    ("commanded_attitude", ACT_COMMANDED_ATTITUDE, ACT_INFO_LEN),
];
/// Entries of the actuation flags of one environment: the rotor count, whether the
/// commanded attitude exists (0/1), whether the last command saturated (0/1).
pub const ACT_FLAGS: usize = 3;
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
/// Default gain ranges `[lo, hi]` of the factors on `rho_1`, `rho_2` and the `Gamma` scale
/// (see [`AgentConfig::gain_range`] for how they were measured).
pub const DEFAULT_GAIN_RANGE: [[f64; 2]; 3] = [[0.5, 1.25], [0.5, 1.25], [0.03, 3.0]];

/// What the agent's action drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ActionMode {
    /// An additive generalised force on top of the law's control (8 components).
    Residual,
    /// A schedule of `rho_1`, `rho_2` and the `Gamma` scale (3 components); with the PD or
    /// the geometric law, of the stiffness and damping multipliers and the `Gamma` scale
    /// ([`Overrides::stiffness_scale`], [`Overrides::damping_scale`]).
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
    /// Ranges `[lo, hi]` (`0 < lo <= 1 <= hi`) of the factors the gains action applies to
    /// `rho_1`, `rho_2` and the `Gamma` scale: `factor = hi^a` for `a >= 0`, `lo^(-a)` for
    /// `a < 0`, so the zero action is the nominal gain exactly.
    ///
    /// Default [`DEFAULT_GAIN_RANGE`] `= [[0.5, 1.25], [0.5, 1.25], [0.03, 3]]`, bounded by
    /// what the controller survives (constant corner actions held for 40 s with K-FRI; the
    /// paper corners are `tests/test_boundary.py::test_the_gain_box_corners_survive_the_paper_scenario`):
    /// - the old symmetric box (`rho` factors `[1/3, 3]`, `Gamma` `[0.1, 10]`) diverged: the
    ///   corner `a = [1, 1, 1]` goes non-finite within steps of `t_a`, where `s` reaches
    ///   `t_floor` and `rho / s` peaks; raising `rho` by 2 already ends 10 of 40 corner runs
    ///   (paper + randomised core seeds 0-3), mostly at `t = t_a`;
    /// - this box: all 8 corners survive the paper scenario; on randomised core seeds 0-7, 1
    ///   of 64 corner runs ends (the all-high corner at `t_a` on seed 4). `Gamma` reaches down
    ///   to x0.03, where the survival map (`docs/survival.md`) finds the island under latency;
    ///   x0.01 with `rho` x0.5 drifts to `|theta| > 1.4` at 28-37 s on 4 of 8 seeds (9 of 72
    ///   corner runs end with the floor at 0.01);
    /// - the reference TSK (no K-FRI), already fragile at nominal gains, survives only some
    ///   of the corners on the paper scenario.
    pub gain_range: [[f64; 2]; 3],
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
        for (k, &[lo, hi]) in self.gain_range.iter().enumerate() {
            let at = |j: usize| Loc::root().key("gain_range").index(k).index(j);
            check::finite(&at(0).to_string(), lo)?;
            check::finite(&at(1).to_string(), hi)?;
            if !(lo > 0.0 && lo <= 1.0) {
                return Err(ConfigError::out_of_range(at(0), lo, "(0, 1]"));
            }
            if hi < 1.0 {
                return Err(ConfigError::out_of_range(at(1), hi, "[1, inf)"));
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

/// What the actuation info block of one environment holds ([`AgentEnv::actuation_info`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ActuationInfo {
    /// Number of rotors (0 with the ideal actuation).
    pub rotors: usize,
    /// The actuation is the quadrotor's: the block holds its commanded attitude.
    pub commanded_attitude: bool,
    /// The last control update's command hit a limit ([`AgentEnv::saturated`]).
    pub saturated: bool,
}

impl ActuationInfo {
    /// As the [`ACT_FLAGS`] integers `[rotors, commanded_attitude, saturated]`.
    pub fn flags(&self) -> [i64; ACT_FLAGS] {
        [
            self.rotors as i64,
            i64::from(self.commanded_attitude),
            i64::from(self.saturated),
        ]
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

/// What can go wrong in an agent call; the variant is the error's [`Category`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AgentError {
    /// An invalid setting (scenario, agent configuration).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// An invalid per-call input: an action, or a buffer or seed list of the wrong size.
    #[error(transparent)]
    Input(ConfigError),
    /// `step` before the first `reset`, or after the episode ended.
    #[error("{0}")]
    NeedsReset(&'static str),
}

impl AgentError {
    /// Who is at fault.
    pub fn category(&self) -> Category {
        match self {
            AgentError::Config(_) => Category::Settings,
            AgentError::Input(_) => Category::Input,
            AgentError::NeedsReset(_) => Category::State,
        }
    }

    /// The location of the offending value (the root for [`AgentError::NeedsReset`]).
    pub fn loc(&self) -> Loc {
        match self {
            AgentError::Config(e) | AgentError::Input(e) => e.loc().clone(),
            AgentError::NeedsReset(_) => Loc::root(),
        }
    }
}

/// A valid scenario checked against an agent configuration: everything a reset needs, so
/// that a reset onto a plan cannot fail.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    scenario: ValidScenario,
    n_sub: u64,
    nominal: Overrides,
}

impl Plan {
    /// The scenario.
    pub fn scenario(&self) -> &ValidScenario {
        &self.scenario
    }
}

impl AgentConfig {
    /// Checks this configuration against `scenario` ([`AgentConfig::validate`]) and keeps
    /// what a reset onto it needs.
    pub fn plan(&self, scenario: ValidScenario) -> Result<Plan, ConfigError> {
        let n_sub = self.validate(&scenario)?;
        Ok(Plan {
            nominal: Overrides::nominal(&scenario.controller),
            scenario,
            n_sub,
        })
    }
}

/// One environment: a [`Sim`] driven every `agent_period` by an action.
#[derive(Debug, Clone)]
pub struct AgentEnv {
    cfg: AgentConfig,
    base: Plan,
    /// The plan of the current episode when it is not the base's.
    other: Option<Plan>,
    sim: Sim,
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
    /// An environment over `scenario` (validated here, once) with `cfg`. It must be
    /// [`reset`](Self::reset) before the first step.
    pub fn new(cfg: AgentConfig, scenario: &Scenario) -> Result<Self, ConfigError> {
        AgentEnv::from_valid(cfg, scenario.clone().validated()?)
    }

    /// An environment over an already valid scenario; only `cfg` is checked (against it).
    pub fn from_valid(cfg: AgentConfig, scenario: ValidScenario) -> Result<Self, ConfigError> {
        Ok(AgentEnv::from_plan(cfg.plan(scenario)?, cfg))
    }

    fn from_plan(base: Plan, cfg: AgentConfig) -> Self {
        let seed = base.scenario.seed;
        AgentEnv {
            cfg,
            sim: Sim::from_valid(&base.scenario, seed),
            base,
            other: None,
            started: false,
            seed,
            log: None,
        }
    }

    /// Keep (or stop keeping) the actions of each episode, for [`AgentEnv::episode_actions`].
    pub fn set_recording(&mut self, on: bool) {
        self.log = if on { Some(Vec::new()) } else { None };
    }

    /// The configuration.
    pub fn config(&self) -> &AgentConfig {
        &self.cfg
    }

    fn plan(&self) -> &Plan {
        self.other.as_ref().unwrap_or(&self.base)
    }

    /// Physics steps per agent step.
    pub fn substeps(&self) -> u64 {
        self.plan().n_sub
    }

    /// Number of action components.
    pub fn act_dim(&self) -> usize {
        self.cfg.mode.act_dim()
    }

    /// The scenario every reset without an explicit one uses.
    pub fn base_scenario(&self) -> &ValidScenario {
        &self.base.scenario
    }

    /// Agent steps in a full episode of the current scenario.
    pub fn episode_steps(&self) -> u64 {
        self.sim.n_steps().div_ceil(self.plan().n_sub)
    }

    /// The scenario of the current episode.
    pub fn scenario(&self) -> &ValidScenario {
        &self.plan().scenario
    }

    /// True when the current episode runs on another scenario than the base.
    pub fn off_base(&self) -> bool {
        self.other.is_some()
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

    /// True once reset (the episode may be over).
    pub fn started(&self) -> bool {
        self.started
    }

    /// The clipped actions of the current episode, flattened (`act_dim` per step), if
    /// recording.
    pub fn episode_actions(&self) -> Option<&[f64]> {
        self.log.as_deref()
    }

    /// Starts an episode with seed `seed`, on `scenario` if given (validated, then checked
    /// against the agent config; the environment is unchanged on error) or else on the base
    /// scenario.
    pub fn reset(&mut self, seed: u64, scenario: Option<&Scenario>) -> Result<(), ConfigError> {
        let valid = scenario.map(|sc| sc.clone().validated()).transpose()?;
        self.reset_valid(seed, valid)
    }

    /// As [`AgentEnv::reset`] with an already valid scenario.
    pub fn reset_valid(
        &mut self,
        seed: u64,
        scenario: Option<ValidScenario>,
    ) -> Result<(), ConfigError> {
        let plan = scenario.map(|sc| self.cfg.plan(sc)).transpose()?;
        self.reset_planned(seed, plan.as_ref());
        Ok(())
    }

    /// Starts an episode with seed `seed` on `plan` (made by this environment's config) or
    /// else on the base scenario. Cannot fail.
    pub fn reset_planned(&mut self, seed: u64, plan: Option<&Plan>) {
        match plan {
            Some(p) => {
                self.sim = Sim::from_valid(&p.scenario, seed);
                self.other = Some(p.clone());
            }
            None if self.other.is_some() => {
                self.sim = Sim::from_valid(&self.base.scenario, seed);
                self.other = None;
            }
            None => self.sim.reset(seed),
        }
        self.seed = seed;
        self.started = true;
        if let Some(log) = self.log.as_mut() {
            log.clear();
        }
    }

    /// The overrides an action gives (the action already clipped and finite).
    pub fn overrides(&self, a: &[f64]) -> Overrides {
        let mut ov = self.plan().nominal;
        match self.cfg.mode {
            ActionMode::Residual => {
                ov.residual = Vec8::from_fn(|k, _| self.cfg.authority[k] * a[k]);
            }
            ActionMode::Gains => {
                let r = &self.cfg.gain_range;
                // hi^0 = 1 exactly, so the zero action is the nominal controller bit for bit.
                let f = |k: usize| {
                    let [lo, hi] = r[k];
                    if a[k] >= 0.0 {
                        hi.powf(a[k])
                    } else {
                        lo.powf(-a[k])
                    }
                };
                // The first two factors act on the selected law's own gains: `rho_1`,
                // `rho_2` for the paper's; stiffness (every `Kp`, and the integral gain)
                // and damping (every `Kd`) for the PD and the geometric cascade; the MPC's
                // weights on the position and on the rate errors (`q_xi`, `q_xi_dot`).
                match self.sim.scenario().controller.law {
                    Law::Paper => {
                        ov.rho_1 *= f(0);
                        ov.rho_2 *= f(1);
                    }
                    Law::Pd | Law::Geometric | Law::Mpc => {
                        ov.stiffness_scale = f(0);
                        ov.damping_scale = f(1);
                    }
                }
                ov.gamma_scale = f(2);
            }
        }
        ov
    }

    /// Checks and clips an action: `action.len()` must be [`AgentEnv::act_dim`] and every
    /// component finite ([`AgentError::Input`] at `loc`, e.g. `action` or `actions[k]`);
    /// components outside `[-1, 1]` are clipped.
    pub fn clip_action_at(
        &self,
        action: &[f64],
        loc: &Loc,
    ) -> Result<[f64; MAX_ACT_DIM], AgentError> {
        let n = self.act_dim();
        if action.len() != n {
            return Err(AgentError::Input(ConfigError::invalid(
                loc.clone(),
                format!("got {} components: allowed exactly {n}", action.len()),
            )));
        }
        let mut a = [0.0; MAX_ACT_DIM];
        for (k, &v) in action.iter().enumerate() {
            if !v.is_finite() {
                return Err(AgentError::Input(ConfigError::not_finite(
                    loc.clone().index(k),
                    v,
                )));
            }
            a[k] = v.clamp(-1.0, 1.0);
        }
        Ok(a)
    }

    /// [`AgentEnv::clip_action_at`] at `action`.
    pub fn clip_action(&self, action: &[f64]) -> Result<[f64; MAX_ACT_DIM], AgentError> {
        self.clip_action_at(action, &Loc::root().key("action"))
    }

    /// Why a step cannot be taken now, if it cannot.
    pub fn step_blocked(&self) -> Option<AgentError> {
        if !self.started {
            Some(AgentError::NeedsReset("call reset() before step()"))
        } else if self.sim.done() {
            Some(AgentError::NeedsReset(
                "the episode is over (terminated or truncated): call reset() before step()",
            ))
        } else {
            None
        }
    }

    /// One agent step: `agent_period` of physics with the action's overrides (fewer steps if
    /// the episode ends first).
    pub fn step(&mut self, action: &[f64]) -> Result<StepOutcome, AgentError> {
        if let Some(e) = self.step_blocked() {
            return Err(e);
        }
        let a = self.clip_action(action)?;
        Ok(self.step_clipped(&a))
    }

    /// One agent step with an action [`AgentEnv::clip_action`] returned, on an environment
    /// [`AgentEnv::step_blocked`] allows. Cannot fail: the action maps give positive finite
    /// gains and a finite residual, which is all [`Sim::step`] checks.
    pub(crate) fn step_clipped(&mut self, a: &[f64; MAX_ACT_DIM]) -> StepOutcome {
        let ov = self.overrides(a);
        let n_sub = self.plan().n_sub;
        self.sim.step_unchecked(n_sub, &ov);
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
        StepOutcome {
            reward,
            terminated,
            truncated: self.sim.truncated(),
        }
    }

    /// Replays `actions` (flattened, `act_dim` per step) from a reset with `seed` on
    /// `scenario` (or the base): the exact state the original episode reached.
    pub fn replay(
        &mut self,
        seed: u64,
        scenario: Option<ValidScenario>,
        actions: &[f64],
    ) -> Result<(), AgentError> {
        self.reset_valid(seed, scenario)?;
        for a in actions.chunks(self.act_dim()) {
            self.step(a)?;
        }
        Ok(())
    }

    /// Why the episode terminated, if it did.
    pub fn termination(&self) -> Option<Termination> {
        self.sim.terminated()
    }

    /// Writes the observation (see the module docs and [`OBS_LAYOUT`]) into `out[..OBS_DIM]`.
    pub fn observe(&self, out: &mut [f32]) {
        let sim = &self.sim;
        let sc = sim.scenario();
        let t = sim.t();
        let (e1, e2) = sim.true_errors();
        // Zero before the first control update: no estimate yet.
        let d_hat = sim.last_control().map(|r| r.d_hat).unwrap_or_default();
        for k in 0..NDOF {
            out[OBS_EPS1 + k] = symlog(e1[k] / EPS1_SCALE) as f32;
            out[OBS_EPS2 + k] = symlog(e2[k] / EPS2_SCALE) as f32;
            out[OBS_D_HAT + k] = symlog(d_hat[k] / D_HAT_SCALE) as f32;
        }
        let c = &sc.controller;
        out[OBS_TIME_TO_GO] = ((c.t_a - t) / (c.t_a - c.t_0)).clamp(0.0, 1.0) as f32;
        out[OBS_PROGRESS] = (t / sc.sim.duration).clamp(0.0, 1.0) as f32;
        let r = &sc.reference;
        let phases: [f64; N_PHASES] = [
            r.xy_omega[0] * t + r.xy_phase[0],
            r.xy_omega[1] * t + r.xy_phase[1],
            r.joint_omega[0] * t,
            r.joint_omega[1] * t,
            r.yaw_omega * t,
        ];
        for (k, p) in phases.iter().enumerate() {
            let (s, co) = p.sin_cos();
            out[OBS_PHASES + 2 * k] = s as f32;
            out[OBS_PHASES + 2 * k + 1] = co as f32;
        }
    }

    /// Writes `eps1, eps2` (true, SI, at the end of the step), `d, d_hat, tau` (of the
    /// last control update; zero before the first) and `tau_applied` (what the plant
    /// received over the last physics step: `tau` itself with the ideal actuation; zero
    /// before the first step) into `out[..INFO_LEN]`, row by row.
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
            None => out[2 * NDOF..5 * NDOF].fill(0.0),
        }
        out[5 * NDOF..INFO_LEN].copy_from_slice(self.sim.tau_applied().as_slice());
    }

    /// True when the current episode's actuation is not the ideal one (it has rotors).
    pub fn actuated(&self) -> bool {
        self.sim.actuator().is_some()
    }

    /// Whether the last control update's command hit a limit (rotor allocation, servo
    /// torque, the quadrotor's thrust or tilt); false with the ideal actuation and before
    /// the first step.
    pub fn saturated(&self) -> bool {
        self.sim.saturated()
    }

    /// Writes the actuation info block ([`ACT_INFO_LAYOUT`]) into `out[..ACT_INFO_LEN]`: the
    /// rotor thrusts applied over the last physics step and the last control update's
    /// rotor commands (N, zero beyond the rotor count and before the first step), and on
    /// the quadrotor the attitude its law tracked at the last control update (zero before
    /// the first; zero for the other models). Returns what the block holds.
    pub fn actuation_info(&self, out: &mut [f64]) -> ActuationInfo {
        let sim = &self.sim;
        let thrust = sim.rotor_thrusts();
        let n = thrust.len();
        let out = &mut out[..ACT_INFO_LEN];
        out.fill(0.0);
        out[ACT_ROTOR_THRUST..ACT_ROTOR_THRUST + n].copy_from_slice(thrust);
        out[ACT_ROTOR_COMMAND..ACT_ROTOR_COMMAND + n].copy_from_slice(sim.rotor_commands());
        if let Some(c) = sim.commanded_attitude() {
            out[ACT_COMMANDED_ATTITUDE..ACT_INFO_LEN].copy_from_slice(c.as_slice());
        }
        ActuationInfo {
            rotors: n,
            commanded_attitude: sim.scenario().actuation.model == ActuationModel::Quadrotor,
            saturated: self.saturated(),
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
