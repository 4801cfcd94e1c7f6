//! One agent environment: its configuration, the action maps, the observation and the
//! reward (see the [module docs](super)).

use serde::{Deserialize, Serialize};

use crate::actuation::{ActuationModel, RotorSet, MAX_ROTORS};
use crate::controller::DirectCommand;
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
/// Entries of the actuation observation ([`ObsLayout::actuation`]): rotor thrusts and rotor
/// commands ([`MAX_ROTORS`] each, zero beyond the rotor count), servo torques and servo
/// commands (2 each), the saturation flag.
pub const OBS_ACTUATION_LEN: usize = 2 * MAX_ROTORS + 2 + 2 + 1;
/// Entries of the attitude as a rotation matrix ([`ObsLayout::attitude_matrix`]).
pub const OBS_ATTITUDE_LEN: usize = 9;
/// Largest `action_history`.
pub const MAX_ACTION_HISTORY: usize = 64;
/// Default `action_history` where the actuation is not ideal: 4 agent periods (40 ms at the
/// default 10 ms) span the suite's 10-ms measurement latency plus the 30-ms motor time
/// constant, the commands still in the pipe when the observation is taken.
pub const DEFAULT_ACTION_HISTORY_ACTUATED: usize = 4;
/// The privileged block's named slices `(name, start, stop)` ([`AgentEnv::privileged`]):
/// the true state, the true lumped disturbance of the last control update, the motor
/// thrust states (N, [`MAX_ROTORS`] entries, zero beyond the count), the servo torque
/// states (N m) and the time (s).
pub const PRIV_LAYOUT: [(&str, usize, usize); 6] = [
    ("xi", 0, NDOF),
    ("xi_dot", NDOF, 2 * NDOF),
    ("d", 2 * NDOF, 3 * NDOF),
    ("motor_thrust", 3 * NDOF, 3 * NDOF + MAX_ROTORS),
    (
        "servo_torque",
        3 * NDOF + MAX_ROTORS,
        3 * NDOF + MAX_ROTORS + 2,
    ),
    ("t", 3 * NDOF + MAX_ROTORS + 2, PRIV_LEN),
];
/// Length of the privileged block.
pub const PRIV_LEN: usize = 3 * NDOF + MAX_ROTORS + 3;
/// Box of the direct generalised force on the ideal actuation, per unit action (N on x, y,
/// z; N m on the Euler and joint channels): forces up to twice the weight of the default
/// bodies (`2 x 2.2 kg x 9.81 = 43 N`, the default hexarotor's thrust-to-weight 2.09), the
/// Euler torques 5 N m and the joints the default servo's 4.1 N m.
pub const DIRECT_FORCE_BOX: [f64; NDOF] = [45.0, 45.0, 45.0, 5.0, 5.0, 5.0, 4.1, 4.1];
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
    /// The actuators themselves, no law's force underneath: with rotors, one thrust per rotor
    /// `(a_i + 1) / 2 thrust_max_n` and the two servo torques `a_j servo_torque_max_nm`
    /// (rotors + 2 components); with the ideal actuation, the generalised force
    /// `DIRECT_FORCE_BOX_k a_k` (8 components).
    Direct,
}

impl ActionMode {
    /// Number of action components on an actuation with `rotors` rotors (0: ideal).
    pub fn act_dim(&self, rotors: usize) -> usize {
        match self {
            ActionMode::Residual => NDOF,
            ActionMode::Gains => 3,
            ActionMode::Direct if rotors == 0 => NDOF,
            ActionMode::Direct => rotors + 2,
        }
    }

    /// The number of action components when it does not depend on the actuation.
    pub fn fixed_act_dim(&self) -> Option<usize> {
        match self {
            ActionMode::Direct => None,
            m => Some(m.act_dim(0)),
        }
    }
}

/// Weights of the reward terms as given: a field left out takes the level's default
/// ([`Reward::level_default`]); all must be finite and `>= 0` (`cost_cap` `> 0`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardWeights {
    /// Weight of `|eps1|^2` (per m^2 or rad^2).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eps1: Option<f64>,
    /// Weight of `|eps2|^2` (per (m/s)^2 or (rad/s)^2).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eps2: Option<f64>,
    /// Weight of `|a|^2` (dimensionless action).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub action: Option<f64>,
    /// Weight of `|a - a_prev|^2`, the action rate (the previous action is zero at reset).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub action_rate: Option<f64>,
    /// Penalty paid once when the episode terminates (diverges).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub termination: Option<f64>,
    /// Bonus paid every step the episode is running at its end (not on the terminating step).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub alive: Option<f64>,
    /// Bound on the per-step cost (the weighted sum of the four squared terms);
    /// [`NO_COST_CAP`]: none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cost_cap: Option<f64>,
    /// How the cost approaches its bound ([`CapShape`]); `smooth` needs a finite `cost_cap`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cap_shape: Option<CapShape>,
}

/// How a step's cost `c` is bounded by `cost_cap` (`C`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CapShape {
    /// `min(c, C)`: the cost itself up to the bound, flat beyond it.
    #[default]
    Hard,
    /// `C c / (c + C)`: `c` to first order near zero, below `C` everywhere, and still
    /// decreasing with the error beyond the bound, where `min` is flat (a policy far from
    /// the reference, or with an arm that swings under gravity, still sees which way is
    /// better).
    Smooth,
}

impl CapShape {
    /// The bounded cost of `cost` under the bound `cap`.
    pub fn apply(self, cost: f64, cap: f64) -> f64 {
        match self {
            CapShape::Hard => cost.min(cap),
            CapShape::Smooth => cap * cost / (cost + cap),
        }
    }
}

/// `cost_cap` of no cap: `min(cost, NO_COST_CAP)` is `cost` for every finite cost.
pub const NO_COST_CAP: f64 = f64::MAX;

/// The reward of an environment, every weight resolved:
/// `r = alive - min(cost, cost_cap)` on a step that does not terminate, with
/// `cost = eps1 |eps1|^2 + eps2 |eps2|^2 + action |a|^2 + action_rate |a - a_prev|^2`;
/// the terminating step scores `-cost_cap - termination` with a cap (the most a running
/// step can cost, so that no termination saves cost), `-cost - termination` without.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reward {
    /// Weight of `|eps1|^2`.
    pub eps1: f64,
    /// Weight of `|eps2|^2`.
    pub eps2: f64,
    /// Weight of `|a|^2`.
    pub action: f64,
    /// Weight of `|a - a_prev|^2`.
    pub action_rate: f64,
    /// Penalty of the terminating step.
    pub termination: f64,
    /// Bonus of every other step.
    pub alive: f64,
    /// Bound on the per-step cost ([`NO_COST_CAP`]: none).
    pub cost_cap: f64,
    /// How the cost approaches the bound.
    pub cap_shape: CapShape,
}

/// The reward of the ideal-actuation levels (`paper`, `randomized`), as before the survival
/// terms: no alive bonus, no cap, no action-rate term. A hardware level reaches it with
/// `reward_weights = _core.LEGACY_REWARD_WEIGHTS` (`cost_cap` = [`NO_COST_CAP`]).
pub const LEGACY_REWARD: Reward = Reward {
    eps1: 1.0,
    eps2: 0.1,
    action: 0.01,
    action_rate: 0.0,
    termination: 100.0,
    alive: 0.0,
    cost_cap: NO_COST_CAP,
    cap_shape: CapShape::Hard,
};

/// The reward of the levels with rotors: the cost bounded by the alive bonus, so that every
/// step the vehicle stays up scores `>= 0` and lasting longer never scores worse. A bound
/// of 1 keeps the tracking gradient up to about 1 m (or 1 rad) of error, where
/// `|eps1|^2 = 1`; the action-rate weight is the action's.
pub const HARDWARE_REWARD: Reward = Reward {
    eps1: 1.0,
    eps2: 0.1,
    action: 0.01,
    action_rate: 0.01,
    termination: 100.0,
    alive: 1.0,
    cost_cap: 1.0,
    cap_shape: CapShape::Hard,
};

impl Reward {
    /// The default of a level: [`HARDWARE_REWARD`] where the actuation has rotors,
    /// [`LEGACY_REWARD`] on the ideal actuation.
    pub fn level_default(scenario: &Scenario) -> Reward {
        if scenario.actuation.model == ActuationModel::Ideal {
            LEGACY_REWARD
        } else {
            HARDWARE_REWARD
        }
    }

    /// The largest per-step cost before the cap for an action of `act_dim` components in
    /// `[-1, 1]`: every error component at `ERR_CLIP`, every action component at 1 and every
    /// action change 2.
    pub fn worst_cost(&self, act_dim: usize) -> f64 {
        let n = NDOF as f64;
        let e = ERR_CLIP * ERR_CLIP;
        let m = act_dim as f64;
        self.eps1 * n * e + self.eps2 * n * e + self.action * m + self.action_rate * 4.0 * m
    }

    /// The worst reward of a step that does not terminate: `alive` less the worst cost
    /// bounded by the cap. When it is `>= 0` (the hardware default: 0), lasting longer never
    /// scores worse.
    pub fn worst_running_reward(&self, act_dim: usize) -> f64 {
        self.alive
            - self
                .cap_shape
                .apply(self.worst_cost(act_dim), self.cost_cap)
    }

    /// `given` over this reward: the fields it sets replace these.
    pub fn with(&self, given: &RewardWeights) -> Reward {
        Reward {
            eps1: given.eps1.unwrap_or(self.eps1),
            eps2: given.eps2.unwrap_or(self.eps2),
            action: given.action.unwrap_or(self.action),
            action_rate: given.action_rate.unwrap_or(self.action_rate),
            termination: given.termination.unwrap_or(self.termination),
            alive: given.alive.unwrap_or(self.alive),
            cost_cap: given.cost_cap.unwrap_or(self.cost_cap),
            cap_shape: given.cap_shape.unwrap_or(self.cap_shape),
        }
    }

    /// As the [`RewardWeights`] that give it on any level.
    pub fn as_weights(&self) -> RewardWeights {
        RewardWeights {
            eps1: Some(self.eps1),
            eps2: Some(self.eps2),
            action: Some(self.action),
            action_rate: Some(self.action_rate),
            termination: Some(self.termination),
            alive: Some(self.alive),
            cost_cap: Some(self.cost_cap),
            cap_shape: Some(self.cap_shape),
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
    /// Residual authority per channel (N or N m per unit action), `> 0`; `None`: the level's
    /// ([`level_authority`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub authority: Option<[f64; NDOF]>,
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
    /// Reward weights (those left out: the level's, [`Reward::level_default`]).
    pub reward_weights: RewardWeights,
    /// Observe the actuation ([`ObsLayout::actuation`]); `None`: where the base scenario has
    /// rotors.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub observe_actuation: Option<bool>,
    /// Observe the last `k` actions, most recent first (`0..=MAX_ACTION_HISTORY`); `None`:
    /// [`DEFAULT_ACTION_HISTORY_ACTUATED`] where the base scenario has rotors, else 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub action_history: Option<usize>,
    /// Observe the attitude as the rotation matrix `R = Rz(psi) Ry(theta) Rx(phi)` (9
    /// entries, row-major).
    pub attitude_matrix: bool,
    /// Write the privileged block ([`PRIV_LAYOUT`]) for an asymmetric critic: training only,
    /// a deployed policy cannot know it.
    pub privileged: bool,
}

impl Default for AgentConfig {
    fn default() -> Self {
        AgentConfig {
            mode: ActionMode::Residual,
            agent_period: 0.01,
            authority: None,
            gain_range: DEFAULT_GAIN_RANGE,
            reward_weights: RewardWeights::default(),
            observe_actuation: None,
            action_history: None,
            attitude_matrix: false,
            privileged: false,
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
        for (k, &a) in self.authority.iter().flatten().enumerate() {
            check::positive(&format!("authority[{k}]"), a)?;
        }
        if let Some(k) = self.action_history {
            if k > MAX_ACTION_HISTORY {
                return Err(ConfigError::out_of_range(
                    "action_history",
                    k as f64,
                    format!("[0, {MAX_ACTION_HISTORY}]"),
                ));
            }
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
        for (name, v) in [
            ("eps1", w.eps1),
            ("eps2", w.eps2),
            ("action", w.action),
            ("action_rate", w.action_rate),
            ("termination", w.termination),
            ("alive", w.alive),
        ] {
            if let Some(v) = v {
                check::non_negative(&format!("reward_weights.{name}"), v)?;
            }
        }
        if let Some(c) = w.cost_cap {
            check::positive("reward_weights.cost_cap", c)?;
        }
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

/// The observation's layout: the 36 entries of [`OBS_LAYOUT`], then the optional blocks in
/// this order (each present or absent as a whole).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ObsLayout {
    /// The actuation block ([`OBS_ACTUATION_LEN`] entries): rotor thrusts applied over the
    /// last physics step and rotor commands of the last control update, each
    /// `/ thrust_max_n` in `[0, 1]` ([`MAX_ROTORS`] slots, zero beyond the rotor count);
    /// servo output torques and commands `/ servo_torque_max_nm` in `[-1, 1]`; the
    /// saturation flag (0/1). All zero with the ideal actuation.
    pub actuation: bool,
    /// Actions kept, most recent first (the clipped actions; zero at reset).
    pub history: usize,
    /// Components of one action.
    pub act_dim: usize,
    /// The rotation matrix ([`OBS_ATTITUDE_LEN`] entries) of the true attitude.
    pub attitude_matrix: bool,
}

impl ObsLayout {
    /// Offset of the actuation block.
    pub fn actuation_start(&self) -> usize {
        OBS_DIM
    }

    /// Offset of the action history.
    pub fn history_start(&self) -> usize {
        OBS_DIM + if self.actuation { OBS_ACTUATION_LEN } else { 0 }
    }

    /// Offset of the rotation matrix.
    pub fn attitude_start(&self) -> usize {
        self.history_start() + self.history * self.act_dim
    }

    /// Length of the observation.
    pub fn dim(&self) -> usize {
        self.attitude_start()
            + if self.attitude_matrix {
                OBS_ATTITUDE_LEN
            } else {
                0
            }
    }

    /// The named slices `(name, start, stop)`, in order, covering `0..dim()`.
    pub fn slices(&self) -> Vec<(&'static str, usize, usize)> {
        let mut out = OBS_LAYOUT.to_vec();
        if self.actuation {
            let a = self.actuation_start();
            let r = MAX_ROTORS;
            out.extend([
                ("rotor_thrust", a, a + r),
                ("rotor_command", a + r, a + 2 * r),
                ("servo_torque", a + 2 * r, a + 2 * r + 2),
                ("servo_command", a + 2 * r + 2, a + 2 * r + 4),
                ("saturated", a + 2 * r + 4, a + OBS_ACTUATION_LEN),
            ]);
        }
        if self.history > 0 {
            out.push((
                "action_history",
                self.history_start(),
                self.attitude_start(),
            ));
        }
        if self.attitude_matrix {
            out.push(("attitude_matrix", self.attitude_start(), self.dim()));
        }
        out
    }
}

/// An agent configuration resolved against its base scenario: what the environment's
/// spaces and reward are, fixed for its life (a reset onto another scenario keeps them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interface {
    /// Rotors the direct action commands (0: ideal, or not the direct mode).
    pub rotors: usize,
    /// Number of action components.
    pub act_dim: usize,
    /// The residual authority per channel.
    pub authority: [f64; NDOF],
    /// The reward.
    pub reward: Reward,
    /// The observation's layout.
    pub layout: ObsLayout,
}

/// The residual authority of the hardware levels where the gap between the flying law and
/// the paper's is finite, N on x, y, z and N m on the other channels: the 95th percentile
/// of `|tau_pd - tau_paper|` over `[t_a, T]` along the tuned PD's episodes (seeds
/// 1000-1009, `scripts/law_gap.py`; docs/environments.md, "Residual authority"), rounded
/// up. On `actuated`, `underactuated` and `hard` the same measurement is unbounded (p95 of
/// 1e4 to 1e73 N: E14/E17 are exponential in the errors, and off the paper's own
/// trajectory they grow without bound), so no authority expresses it; they take these.
pub const LEVEL_AUTHORITY: [(&str, [f64; NDOF]); 1] =
    [("realistic", [17.0, 16.0, 15.0, 2.4, 2.4, 2.3, 1.8, 0.56])];

/// The default residual authority on `scenario`: [`DEFAULT_AUTHORITY`] on the ideal
/// actuation; with rotors the level's [`LEVEL_AUTHORITY`] (by preset name), or, for the
/// other scenarios with rotors, the largest of them per channel (and at least the default).
pub fn level_authority(scenario: &Scenario) -> [f64; NDOF] {
    if scenario.actuation.model == ActuationModel::Ideal {
        return DEFAULT_AUTHORITY;
    }
    if let Some((_, a)) = LEVEL_AUTHORITY.iter().find(|(n, _)| *n == scenario.name) {
        return *a;
    }
    let mut out = DEFAULT_AUTHORITY;
    for (_, a) in &LEVEL_AUTHORITY {
        for k in 0..NDOF {
            out[k] = out[k].max(a[k]);
        }
    }
    out
}

impl AgentConfig {
    /// This configuration resolved against its base scenario (validated first).
    pub fn interface(&self, scenario: &Scenario) -> Result<Interface, ConfigError> {
        self.validate(scenario)?;
        let actuated = scenario.actuation.model != ActuationModel::Ideal;
        let rotors = match (self.mode, actuated) {
            (ActionMode::Direct, true) => rotor_count(scenario),
            _ => 0,
        };
        let act_dim = self.mode.act_dim(rotors);
        let reward = Reward::level_default(scenario).with(&self.reward_weights);
        if reward.cap_shape == CapShape::Smooth && reward.cost_cap == NO_COST_CAP {
            return Err(ConfigError::invalid(
                "reward_weights.cap_shape",
                "\"smooth\" needs a finite reward_weights.cost_cap (this level has no cap)",
            ));
        }
        Ok(Interface {
            rotors,
            act_dim,
            authority: self.authority.unwrap_or_else(|| level_authority(scenario)),
            reward,
            layout: ObsLayout {
                actuation: self.observe_actuation.unwrap_or(actuated),
                history: self.action_history.unwrap_or(if actuated {
                    DEFAULT_ACTION_HISTORY_ACTUATED
                } else {
                    0
                }),
                act_dim,
                attitude_matrix: self.attitude_matrix,
            },
        })
    }
}

/// Rotors of a scenario's actuation (0: ideal).
fn rotor_count(scenario: &Scenario) -> usize {
    match scenario.actuation.model {
        ActuationModel::Ideal => 0,
        _ => RotorSet::from_config(&scenario.actuation).len(),
    }
}

impl Interface {
    /// Checks that `scenario` (a reset's) fits this interface: the direct action commands a
    /// fixed actuation (ideal or that many rotors).
    pub fn fits(&self, scenario: &Scenario, mode: ActionMode) -> Result<(), ConfigError> {
        if mode != ActionMode::Direct {
            return Ok(());
        }
        let rotors = rotor_count(scenario);
        if rotors != self.rotors {
            return Err(ConfigError::invalid(
                Loc::root().key("actuation").key("model"),
                format!(
                    "has {rotors} rotors: the direct environment was built for {} (a reset \
                     scenario must have the base scenario's actuation)",
                    self.rotors
                ),
            ));
        }
        Ok(())
    }
}

/// One environment: a [`Sim`] driven every `agent_period` by an action.
#[derive(Debug, Clone)]
pub struct AgentEnv {
    cfg: AgentConfig,
    iface: Interface,
    base: Plan,
    /// The plan of the current episode when it is not the base's.
    other: Option<Plan>,
    sim: Sim,
    started: bool,
    seed: u64,
    /// Actions of the current episode (clipped), kept only when recording; with the seed and
    /// the scenario they reproduce the episode exactly (used to pickle).
    log: Option<Vec<f64>>,
    /// The last `max(history, 1)` clipped actions, most recent first (zero at reset): the
    /// observed history and the action rate's previous action.
    recent: Vec<f64>,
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
        let iface = cfg.interface(&scenario)?;
        Ok(AgentEnv::from_plan(cfg.plan(scenario)?, cfg, iface))
    }

    fn from_plan(base: Plan, cfg: AgentConfig, iface: Interface) -> Self {
        let seed = base.scenario.seed;
        AgentEnv {
            cfg,
            iface,
            sim: Sim::from_valid(&base.scenario, seed),
            base,
            other: None,
            started: false,
            seed,
            log: None,
            recent: vec![0.0; iface.layout.history.max(1) * iface.act_dim],
        }
    }

    /// The configuration resolved against the base scenario: spaces, authority, reward.
    pub fn interface(&self) -> &Interface {
        &self.iface
    }

    /// Length of the observation.
    pub fn obs_dim(&self) -> usize {
        self.iface.layout.dim()
    }

    /// A plan of `scenario` for this environment: the configuration checked against it, and
    /// the scenario against the interface ([`Interface::fits`]).
    pub fn plan_for(&self, scenario: ValidScenario) -> Result<Plan, ConfigError> {
        self.iface.fits(&scenario, self.cfg.mode)?;
        self.cfg.plan(scenario)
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
        self.iface.act_dim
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
        let plan = scenario.map(|sc| self.plan_for(sc)).transpose()?;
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
        self.recent.fill(0.0);
        if let Some(log) = self.log.as_mut() {
            log.clear();
        }
    }

    /// The overrides an action gives (the action already clipped and finite).
    pub fn overrides(&self, a: &[f64]) -> Overrides {
        let mut ov = self.plan().nominal;
        match self.cfg.mode {
            ActionMode::Residual => {
                ov.residual = Vec8::from_fn(|k, _| self.iface.authority[k] * a[k]);
            }
            ActionMode::Direct => {
                let act = &self.sim.scenario().actuation;
                ov.direct = Some(if self.iface.rotors == 0 {
                    DirectCommand::Force(Vec8::from_fn(|k, _| DIRECT_FORCE_BOX[k] * a[k]))
                } else {
                    let n = self.iface.rotors;
                    let mut thrust = [0.0; MAX_ROTORS];
                    for (f, &x) in thrust.iter_mut().zip(&a[..n]) {
                        *f = 0.5 * (x + 1.0) * act.thrust_max_n;
                    }
                    DirectCommand::Actuators {
                        thrust,
                        rotors: n,
                        servo: [
                            a[n] * act.servo_torque_max_nm,
                            a[n + 1] * act.servo_torque_max_nm,
                        ],
                    }
                });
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
        let w = &self.iface.reward;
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
        let mut cost = w.eps1 * sq(&e1) + w.eps2 * sq(&e2) + w.action * effort;
        // Skipped at weight 0 so that the legacy reward is bit for bit the old one.
        if w.action_rate != 0.0 {
            let rate: f64 = a[..n]
                .iter()
                .zip(&self.recent[..n])
                .map(|(x, p)| (x - p) * (x - p))
                .sum();
            cost += w.action_rate * rate;
        }
        let capped = w.cost_cap < NO_COST_CAP;
        let reward = if !terminated {
            // Added only when set so that the legacy reward is bit for bit the old one.
            let r = -w.cap_shape.apply(cost, w.cost_cap);
            if w.alive != 0.0 {
                r + w.alive
            } else {
                r
            }
        } else if capped {
            -w.cost_cap - w.termination
        } else {
            -cost - w.termination
        };
        // Most recent first: shift the older actions back by one.
        let kept = self.recent.len() - n;
        self.recent.copy_within(..kept, n);
        self.recent[..n].copy_from_slice(&a[..n]);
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

    /// Writes the observation (see the module docs and [`ObsLayout`]) into
    /// `out[..obs_dim()]`.
    pub fn observe(&self, out: &mut [f32]) {
        self.observe_base(out);
        let layout = &self.iface.layout;
        if layout.actuation {
            self.observe_actuation(&mut out[layout.actuation_start()..layout.history_start()]);
        }
        if layout.history > 0 {
            let h = &mut out[layout.history_start()..layout.attitude_start()];
            for (o, &a) in h.iter_mut().zip(&self.recent) {
                *o = a as f32;
            }
        }
        if layout.attitude_matrix {
            let xi = &self.sim.state().xi;
            let r = crate::plant::rotation(xi[3], xi[4], xi[5]);
            let m = &mut out[layout.attitude_start()..layout.dim()];
            for i in 0..3 {
                for j in 0..3 {
                    // Non-finite only on a diverged state: 0 keeps the observation finite.
                    let v = r[(i, j)];
                    m[3 * i + j] = if v.is_finite() { v as f32 } else { 0.0 };
                }
            }
        }
    }

    /// The actuation block of the observation ([`ObsLayout::actuation`]).
    fn observe_actuation(&self, out: &mut [f32]) {
        out.fill(0.0);
        let Some(act) = self.sim.actuator() else {
            return;
        };
        let cfg = &self.sim.scenario().actuation;
        let unit = |x: f64, max: f64, lo: f64| -> f32 {
            let v = x / max;
            if v.is_finite() {
                v.clamp(lo, 1.0) as f32
            } else {
                0.0
            }
        };
        let r = MAX_ROTORS;
        let tm = cfg.thrust_max_n;
        for (o, &f) in out[..r].iter_mut().zip(act.applied_thrusts()) {
            *o = unit(f, tm, 0.0);
        }
        for (o, &f) in out[r..2 * r].iter_mut().zip(act.commands()) {
            *o = unit(f, tm, 0.0);
        }
        let sm = cfg.servo_torque_max_nm;
        let servo = act.servo();
        let (applied, commands) = (servo.applied(), servo.commands());
        for j in 0..2 {
            out[2 * r + j] = unit(applied[j], sm, -1.0);
            out[2 * r + 2 + j] = unit(commands[j], sm, -1.0);
        }
        out[2 * r + 4] = if self.saturated() { 1.0 } else { 0.0 };
    }

    /// Writes the privileged block ([`PRIV_LAYOUT`]) into `out[..PRIV_LEN]`: the true
    /// state now, the true lumped disturbance `d` of the last control update (zero before
    /// the first), the motor thrust states and servo torque states now (zero when ideal),
    /// and the time. Training only: a deployed policy cannot know these.
    pub fn privileged(&self, out: &mut [f64]) {
        let out = &mut out[..PRIV_LEN];
        out.fill(0.0);
        let sim = &self.sim;
        let st = sim.state();
        out[..NDOF].copy_from_slice(st.xi.as_slice());
        out[NDOF..2 * NDOF].copy_from_slice(st.xi_dot.as_slice());
        if let Some(r) = sim.last_control() {
            out[2 * NDOF..3 * NDOF].copy_from_slice(r.d.as_slice());
        }
        if let Some(act) = sim.actuator() {
            let m = 3 * NDOF;
            let th = act.thrust_states();
            out[m..m + th.len()].copy_from_slice(th);
            let q = act.servo().torques();
            out[m + MAX_ROTORS..m + MAX_ROTORS + 2].copy_from_slice(&q);
        }
        out[PRIV_LEN - 1] = sim.t();
    }

    /// The 36 entries of [`OBS_LAYOUT`].
    fn observe_base(&self, out: &mut [f32]) {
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
