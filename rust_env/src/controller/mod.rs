//! The controller family (docs/model.md §5): the paper's arbitrary-time backstepping law
//! ([`paper`], E13–E17), a computed-torque PD ([`computed_torque`]), a geometric SE(3)
//! cascade ([`geometric`]) and a constrained linear MPC on the rotor thrusts and servo
//! torques ([`mpc`]), selected by `controller.law`.
//!
//! Every law produces the same thing, a [`LawTerms`]: the errors, the error the disturbance
//! estimator adapts on (`delta`, the input of `minv_delta`), and the commanded generalised
//! acceleration `accel`, from which the simulation forms
//! `tau = h + G + M accel - d_hat + residual` with the nominal model at the measured state.
//! So every estimator (`kfri`, `tsk`, `none`, `oracle`) works with every law. The geometric
//! law also commands a collective thrust along body z and the attitude it tracks
//! ([`GeometricCommand`]); `paper` and `pd`, on the quadrotor, go through the thrust
//! vectoring of [`crate::actuation::vectoring`]. The MPC's `accel` is its model's
//! acceleration under its command; the simulation sends its [`MpcCommand`] (rotor thrusts,
//! servo torques) instead of that `tau`.
//!
//! # Dispatch
//! [`AnyLaw`] is an enum over the laws with a `match` in [`ControlLaw::command`], as
//! [`crate::estimator::AnyEstimator`]: the simulation is `Clone` (the batch clones it), a
//! `match` keeps the paper's path inlined on the hot path without a virtual call, and the
//! set of laws is closed (each needs its own branch in the simulation's actuation stage
//! anyway: vectored or thrust-along-z_b). [`ControlLaw`] is the interface each law
//! implements.
//!
//! # Which law on which actuation
//! Every combination runs: `paper` and `pd` on `ideal` and `hexarotor` command the full
//! generalised force, on `quadrotor` through thrust vectoring; `geometric` commands a
//! collective thrust along body z and body torques on all three (on the fully actuated
//! ones its lateral body force is zero); `mpc` commands the rotor thrusts and servo torques
//! themselves (on `ideal`, the eight generalised forces without bounds), its [`MpcCommand`]
//! sent to the actuators in place of `tau`. None is refused.

pub mod computed_torque;
pub mod geometric;
pub mod mpc;
pub mod paper;

use serde::{Deserialize, Serialize};

pub use computed_torque::{ComputedTorque, PdGains};
pub use geometric::{Geometric, GeometricCommand, GeometricGains};
pub use mpc::{Mpc, MpcCommand, MpcConfig, MpcModel, MpcStats, MpcStatus};
pub use paper::{control, law_terms, PostTa, DEFAULT_S_HOLD};

use crate::actuation::{Allocator, MAX_ROTORS};
use crate::error::{check, ConfigError};
use crate::plant::Dynamics;
use crate::reference::RefSample;
use crate::types::Vec8;

/// Which control law computes the command (`controller.law`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Law {
    /// The paper's arbitrary-time backstepping (E13–E17), gains `controller.rho_1` etc.
    #[default]
    Paper,
    /// Computed-torque PD (gains `controller.pd`).
    Pd,
    /// Lee–Leok–McClamroch geometric cascade (gains `controller.geometric`).
    Geometric,
    /// Constrained linear MPC on the rotor thrusts and servo torques (`controller.mpc`).
    Mpc,
}

impl Law {
    /// Every law, the default first.
    pub const ALL: [Law; 4] = [Law::Paper, Law::Pd, Law::Geometric, Law::Mpc];

    /// The lowercase name used in configs: `paper`, `pd`, `geometric`, `mpc`.
    pub fn as_str(&self) -> &'static str {
        match self {
            Law::Paper => "paper",
            Law::Pd => "pd",
            Law::Geometric => "geometric",
            Law::Mpc => "mpc",
        }
    }

    fn is_paper(&self) -> bool {
        *self == Law::Paper
    }
}

/// `scenario.controller`: the law and its gains. The paper's gains and timing sit at the
/// top of the section (`controller.rho_1`, ...) as they always have; the other laws' in
/// their own tables (`controller.pd`, `controller.geometric`). `Default` is the paper's law
/// with the departures of docs/model.md §5 (`t_floor`, `post_ta = hold`, `s_hold` chosen by
/// the sweep in the README). A table equal to its default (and `law = "paper"`) is left out
/// when the scenario is written, so a paper scenario's text is what it was before the
/// family existed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// Which law: `paper` (default), `pd`, `geometric` or `mpc`.
    #[serde(skip_serializing_if = "Law::is_paper")]
    pub law: Law,
    /// `rho_1` of E14/E17 (virtual-control gain), `> 0`. The paper's analysis takes
    /// `rho_1 >= 1`; smaller values run (the gains action reaches `0.3 rho_1` on the suite).
    pub rho_1: f64,
    /// `rho_2` of E17 (`delta` gain), `> 0`; as `rho_1`, the paper's analysis takes `>= 1`.
    pub rho_2: f64,
    /// Initial time `t_0`, s.
    pub t_0: f64,
    /// The arbitrary convergence time `t_a > t_0`, s. Also the start of the steady-state
    /// window of the metrics, whatever the law.
    pub t_a: f64,
    /// Floor on the time to go `s = max(t_a - t, t_floor)`, s. Without it the gains `rho/s`
    /// exceed what a 1-ms sampled loop can hold in the last milliseconds.
    pub t_floor: f64,
    /// Behaviour after `t_a`.
    pub post_ta: PostTa,
    /// Frozen time to go after `t_a` in `hold` mode, s (must be `>= t_floor`).
    pub s_hold: f64,
    /// Gains of the computed-torque PD (`law = "pd"`).
    #[serde(skip_serializing_if = "PdGains::is_default")]
    pub pd: PdGains,
    /// Gains of the geometric cascade (`law = "geometric"`).
    #[serde(skip_serializing_if = "GeometricGains::is_default")]
    pub geometric: GeometricGains,
    /// Horizon, weights and solver limits of the MPC (`law = "mpc"`).
    #[serde(skip_serializing_if = "MpcConfig::is_default")]
    pub mpc: MpcConfig,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            law: Law::Paper,
            rho_1: 3.5,
            rho_2: 3.0,
            t_0: 0.0,
            t_a: 3.0,
            t_floor: 0.01,
            post_ta: PostTa::Hold,
            s_hold: DEFAULT_S_HOLD,
            pd: PdGains::default(),
            geometric: GeometricGains::default(),
            mpc: MpcConfig::default(),
        }
    }
}

impl ControllerConfig {
    /// Checks ranges of every law's gains (whichever is selected, so that a scenario that
    /// switches law later is still valid); `prefix` is the dotted path in the scenario.
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        check::positive(&format!("{prefix}.rho_1"), self.rho_1)?;
        check::positive(&format!("{prefix}.rho_2"), self.rho_2)?;
        check::finite(&format!("{prefix}.t_0"), self.t_0)?;
        check::finite(&format!("{prefix}.t_a"), self.t_a)?;
        if self.t_a <= self.t_0 {
            return Err(ConfigError::out_of_range(
                format!("{prefix}.t_a"),
                self.t_a,
                format!("(t_0 = {}, inf)", self.t_0),
            ));
        }
        check::positive(&format!("{prefix}.t_floor"), self.t_floor)?;
        check::finite(&format!("{prefix}.s_hold"), self.s_hold)?;
        if self.s_hold < self.t_floor {
            return Err(ConfigError::out_of_range(
                format!("{prefix}.s_hold"),
                self.s_hold,
                format!("[t_floor = {}, inf)", self.t_floor),
            ));
        }
        self.pd.validate(&format!("{prefix}.pd"))?;
        self.geometric.validate(&format!("{prefix}.geometric"))?;
        self.mpc.validate(&format!("{prefix}.mpc"))
    }

    /// The time to go `s` used at time `t`, or `None` for the literal law after `t_a`.
    pub fn time_to_go(&self, t: f64) -> Option<f64> {
        if t < self.t_a {
            Some((self.t_a - t).max(self.t_floor))
        } else {
            match self.post_ta {
                PostTa::Literal => None,
                PostTa::Hold => Some(self.s_hold),
            }
        }
    }
}

/// Errors and the commanded acceleration of one control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawTerms {
    /// `eps1 = xi_d - xi` against the reference the law tracked (on the quadrotor, roll and
    /// pitch against the attitude command), m / rad.
    pub eps1: Vec8,
    /// `eps2 = xi_d_dot - xi_dot`, m/s / rad/s.
    pub eps2: Vec8,
    /// The error the estimator adapts on (`minv_delta = M^-1 delta`), m/s / rad/s. Paper:
    /// `delta = eps2 - eps2d` (E17); PD and geometric: the filtered error
    /// `s = eps2 + Lambda eps1`, `Lambda = Kp / Kd` per channel.
    pub delta: Vec8,
    /// `Xi` of E17 (paper; zero for the other laws), m/s^2 / rad/s^2.
    pub xi_term: Vec8,
    /// The commanded generalised acceleration `a` of `tau = h + G + M a - d_hat`,
    /// m/s^2 / rad/s^2. Paper: `xi_d_ddot + eps1 + Xi` (E16).
    pub accel: Vec8,
}

/// Per-step overrides: the hooks the Gymnasium environments drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Overrides {
    /// `rho_1` used this step (paper law).
    pub rho_1: f64,
    /// `rho_2` used this step (paper law).
    pub rho_2: f64,
    /// Multiplies every adaptive gain `Gamma_i` this step (every law).
    pub gamma_scale: f64,
    /// Multiplies every stiffness `Kp` (and the integral gain) of the PD and geometric
    /// laws this step, dimensionless, `> 0` (the paper's law ignores it).
    pub stiffness_scale: f64,
    /// Multiplies every damping `Kd` of the PD and geometric laws this step,
    /// dimensionless, `> 0` (the paper's law ignores it).
    pub damping_scale: f64,
    /// Additive generalised force on top of the law's (N, and N m for the angular channels).
    pub residual: Vec8,
    /// The actuators commanded directly instead of the law's force (`UAMDirect-v0`): the
    /// law still runs, for the estimator's input, but its force is not applied.
    pub direct: Option<DirectCommand>,
}

/// A command that bypasses the control law (and, with rotors, the allocation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DirectCommand {
    /// The generalised force itself (the ideal actuation), N / N m.
    Force(Vec8),
    /// Rotor thrust commands (N; the first `rotors` entries are used) and joint servo torque
    /// commands (N m), clamped to their limits before the motor and servo lags.
    Actuators {
        /// Thrust command per rotor, N.
        thrust: [f64; MAX_ROTORS],
        /// Number of rotors commanded.
        rotors: usize,
        /// Joint servo torque commands, N m.
        servo: [f64; 2],
    },
}

impl Overrides {
    /// The scenario's nominal gains and no residual: the configured controller.
    pub fn nominal(cfg: &ControllerConfig) -> Self {
        Overrides {
            rho_1: cfg.rho_1,
            rho_2: cfg.rho_2,
            gamma_scale: 1.0,
            stiffness_scale: 1.0,
            damping_scale: 1.0,
            residual: Vec8::zeros(),
            direct: None,
        }
    }

    /// Checks the overrides (they come from an agent): positive finite gains, finite residual.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check::positive("overrides.rho_1", self.rho_1)?;
        check::positive("overrides.rho_2", self.rho_2)?;
        check::positive("overrides.gamma_scale", self.gamma_scale)?;
        check::positive("overrides.stiffness_scale", self.stiffness_scale)?;
        check::positive("overrides.damping_scale", self.damping_scale)?;
        for (k, v) in self.residual.iter().enumerate() {
            check::finite(&format!("overrides.residual[{k}]"), *v)?;
        }
        match &self.direct {
            None => {}
            Some(DirectCommand::Force(tau)) => {
                for (k, v) in tau.iter().enumerate() {
                    check::finite(&format!("overrides.direct.force[{k}]"), *v)?;
                }
            }
            Some(DirectCommand::Actuators {
                thrust,
                rotors,
                servo,
            }) => {
                if *rotors > MAX_ROTORS {
                    return Err(ConfigError::out_of_range(
                        "overrides.direct.rotors",
                        *rotors as f64,
                        format!("[0, {MAX_ROTORS}]"),
                    ));
                }
                for (k, v) in thrust[..*rotors].iter().enumerate() {
                    check::finite(&format!("overrides.direct.thrust[{k}]"), *v)?;
                }
                for (k, v) in servo.iter().enumerate() {
                    check::finite(&format!("overrides.direct.servo[{k}]"), *v)?;
                }
            }
        }
        Ok(())
    }
}

/// What a law sees at one control update.
#[derive(Debug, Clone, Copy)]
pub struct LawInput<'a> {
    /// Time, s.
    pub t: f64,
    /// The reference the law tracks (on the quadrotor for `paper` and `pd`, roll and pitch
    /// replaced by the thrust-vectoring command).
    pub reference: &'a RefSample,
    /// Measured coordinates and rates.
    pub xi: &'a Vec8,
    /// Measured rates.
    pub xi_dot: &'a Vec8,
    /// The nominal model at the measured state.
    pub dynamics: &'a Dynamics,
    /// This step's overrides (gains and their scales).
    pub overrides: &'a Overrides,
    /// The estimate of the previous update (zero at the first), N / N m: the geometric law's
    /// force direction uses it (the estimate of this update depends on errors that depend on
    /// the direction).
    pub d_hat_prev: &'a Vec8,
    /// Control period, s.
    pub dt: f64,
}

/// What a law commands at one control update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LawOutput {
    /// Errors, adaptation error and commanded acceleration.
    pub terms: LawTerms,
    /// The geometric law's thrust and attitude command (`None` for the others).
    pub geometric: Option<GeometricCommand>,
    /// The MPC's rotor thrust and servo torque commands (`None` for the others): sent to
    /// the actuators as they are, instead of `tau = h + G + M a - d_hat`.
    pub mpc: Option<MpcCommand>,
}

/// One control law.
pub trait ControlLaw {
    /// The command of one control update. Never panics; non-finite inputs give non-finite
    /// outputs, which the simulation turns into a termination.
    fn command(&mut self, input: &LawInput) -> LawOutput;
    /// Back to the start of an episode (integrators cleared).
    fn reset(&mut self);
}

/// The paper's law (stateless: the time to go comes from `t`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Paper {
    cfg: ControllerConfig,
}

impl Paper {
    /// The law of `cfg`'s timing (gains come per step from the overrides).
    pub fn new(cfg: &ControllerConfig) -> Self {
        Paper { cfg: *cfg }
    }
}

impl ControlLaw for Paper {
    #[inline]
    fn command(&mut self, i: &LawInput) -> LawOutput {
        let ov = i.overrides;
        LawOutput {
            terms: law_terms(
                &self.cfg,
                i.t,
                ov.rho_1,
                ov.rho_2,
                i.reference,
                i.xi,
                i.xi_dot,
            ),
            geometric: None,
            mpc: None,
        }
    }

    fn reset(&mut self) {}
}

/// Any of the laws, dispatched by `match` (module docs).
// The paper's variant holds its `ControllerConfig` by value on the hot path; boxing it would
// add an indirection per step to save a few hundred bytes per simulation.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum AnyLaw {
    /// `law = "paper"`.
    Paper(Paper),
    /// `law = "pd"`.
    Pd(ComputedTorque),
    /// `law = "geometric"`.
    Geometric(Geometric),
    /// `law = "mpc"` (boxed: its matrices and ring are much larger than the others).
    Mpc(Box<Mpc>),
}

impl AnyLaw {
    /// The law a validated scenario selects; `thrust_max` is the largest collective thrust
    /// the actuation gives (N, `inf` when ideal) and `tilt_limit` the largest commanded
    /// tilt (rad), both used by the geometric law only, as is `allocation` (the rotors'
    /// allocation and per-rotor limit, `None` when ideal: its yaw limit); the PD and geometric
    /// laws predict over `latency` control periods of `h` s when their `predict_latency` is on;
    /// the MPC takes its model of the vehicle from `mpc`.
    pub fn new(
        cfg: &ControllerConfig,
        thrust_max: f64,
        tilt_limit: f64,
        latency: usize,
        h: f64,
        allocation: Option<(Allocator, f64)>,
        mpc: &MpcModel,
    ) -> Self {
        let predictor = |on: bool| LatencyPredictor::new(if on { latency } else { 0 }, h);
        match cfg.law {
            Law::Paper => AnyLaw::Paper(Paper::new(cfg)),
            Law::Pd => AnyLaw::Pd(
                ComputedTorque::new(&cfg.pd).with_predictor(predictor(cfg.pd.predict_latency)),
            ),
            Law::Geometric => AnyLaw::Geometric(
                Geometric::new(&cfg.geometric, thrust_max, tilt_limit)
                    .with_predictor(predictor(cfg.geometric.predict_latency))
                    .with_yaw_limit(allocation),
            ),
            Law::Mpc => AnyLaw::Mpc(Box::new(Mpc::new(&cfg.mpc, mpc))),
        }
    }

    /// Which law.
    pub fn law(&self) -> Law {
        match self {
            AnyLaw::Paper(_) => Law::Paper,
            AnyLaw::Pd(_) => Law::Pd,
            AnyLaw::Geometric(_) => Law::Geometric,
            AnyLaw::Mpc(_) => Law::Mpc,
        }
    }

    /// The MPC (`None` for the other laws).
    pub fn as_mpc(&self) -> Option<&Mpc> {
        match self {
            AnyLaw::Mpc(l) => Some(l),
            _ => None,
        }
    }

    /// The MPC's solve counters (`None` for the other laws).
    pub fn mpc_stats(&self) -> Option<MpcStats> {
        match self {
            AnyLaw::Mpc(l) => Some(l.stats()),
            _ => None,
        }
    }
}

impl ControlLaw for AnyLaw {
    #[inline]
    fn command(&mut self, input: &LawInput) -> LawOutput {
        match self {
            AnyLaw::Paper(l) => l.command(input),
            AnyLaw::Pd(l) => l.command(input),
            AnyLaw::Geometric(l) => l.command(input),
            AnyLaw::Mpc(l) => l.command(input),
        }
    }

    fn reset(&mut self) {
        match self {
            AnyLaw::Paper(l) => l.reset(),
            AnyLaw::Pd(l) => l.reset(),
            AnyLaw::Geometric(l) => l.reset(),
            AnyLaw::Mpc(l) => l.reset(),
        }
    }
}

/// The computed torque of a commanded acceleration: `tau = h + G + M a - d_hat + residual`
/// (E16 with `a = xi_d_ddot + eps1 + Xi`).
#[inline]
pub fn computed_torque(dynamics: &Dynamics, accel: &Vec8, d_hat: &Vec8, residual: &Vec8) -> Vec8 {
    dynamics.h + dynamics.g + dynamics.m * accel - d_hat + residual
}

/// Per-channel gains from natural frequencies `omega` (rad/s) and damping ratios `zeta`:
/// `Kp = omega^2` (1/s^2), `Kd = 2 zeta omega` (1/s).
pub fn gains_from_frequency(omega: &[f64; 8], zeta: &[f64; 8]) -> ([f64; 8], [f64; 8]) {
    (
        std::array::from_fn(|k| omega[k] * omega[k]),
        std::array::from_fn(|k| 2.0 * zeta[k] * omega[k]),
    )
}

/// Latency compensation for the PD and geometric laws: the measured state is the true one
/// `n` control periods old (`sensing.latency_s`), so the law predicts it forward over those
/// periods with the accelerations it commanded in them, each held over its period
/// (`x += v h + a h^2 / 2`, `v += a h`). Under feedback linearisation the plant's
/// acceleration is the commanded one up to the disturbance, the estimate's error and the
/// actuators' lag, which the prediction leaves to the feedback. Without it the 10-ms latency
/// of the `realistic` level costs the loops about 0.15-0.2 rad of phase at their crossover,
/// and the PD's attitude loop loses the level (docs/model.md §5).
#[derive(Debug, Clone, PartialEq)]
pub struct LatencyPredictor {
    h: f64,
    /// The last `n` commanded accelerations, a ring with `head` the oldest.
    ring: Vec<Vec8>,
    head: usize,
}

impl LatencyPredictor {
    /// A predictor over `n` control periods of `h` s (`n = 0`: the identity).
    pub fn new(n: usize, h: f64) -> Self {
        LatencyPredictor {
            h,
            ring: vec![Vec8::zeros(); n],
            head: 0,
        }
    }

    /// The state `n` periods after the measured `(xi, xi_dot)`.
    pub fn predict(&self, xi: &Vec8, xi_dot: &Vec8) -> (Vec8, Vec8) {
        let (mut x, mut v) = (*xi, *xi_dot);
        let n = self.ring.len();
        let h = self.h;
        for j in 0..n {
            let a = &self.ring[(self.head + j) % n];
            x += v * h + a * (0.5 * h * h);
            v += a * h;
        }
        (x, v)
    }

    /// Records this update's commanded acceleration (drops the oldest).
    pub fn push(&mut self, a: &Vec8) {
        let n = self.ring.len();
        if n > 0 {
            self.ring[self.head] = *a;
            self.head = (self.head + 1) % n;
        }
    }

    /// Clears the history (an episode starts at rest relative to its commands).
    pub fn reset(&mut self) {
        self.ring.iter_mut().for_each(|a| *a = Vec8::zeros());
        self.head = 0;
    }
}
