//! Actuation between the controller and the plant: rotors, their allocation and motor lag,
//! and the arm's joint servos.
//!
//! The controller (E16) commands a generalised force `tau` in the plant's coordinates. With
//! `model = "ideal"` (the default) the plant receives exactly that `tau`, as in the paper.
//! Otherwise, once per control update,
//!
//! 1. the base channels of `tau` are turned into a body wrench with the *measured* attitude
//!    (`f_b = R' tau_p`, `tau_b = W^-T tau_eta`, see [`rotors::body_wrench_from_generalized`]),
//! 2. [`allocation`] solves for rotor thrust commands in `[0, thrust_max_n]` (saturating with
//!    a documented priority when the wrench is infeasible),
//! 3. the joint channels go to the [`servo`]s (torque limit, then lag),
//!
//! and once per physics step the motors and servos advance by their exact first-order
//! response ([`FirstOrderLag`]), and the applied rotor thrusts are mapped back into the eight
//! generalised forces at the *true* state (`R f_b` for `p`, `W' tau_b` for the Euler angles)
//! of every RK4 stage ([`Actuator::tau_at`]): the thrusts' step means are held in the body
//! frame, which turns with the body. (Holding the generalised force of the step's initial
//! attitude instead made the rotor plant first order in `dt`: 3 mm and 4 mrad from MuJoCo
//! after 1 s of open-loop tumbling at `dt = 1 ms`; per stage it is second order, 1.3e-6 m
//! and 1.5e-6 rad, `tests/test_mujoco_rotors.py`.)
//!
//! Default numbers ([`ActuationConfig::hexarotor`]) describe a ~2-kg class hexacopter
//! carrying the paper's bodies (`m_tot = 2.2 kg`, [`crate::plant::BodyParams`]):
//!
//! - `arm_length_m = 0.275`: half the 550-mm motor-to-motor diagonal of the common DJI
//!   F550 hexacopter frame (takeoff weights of about 1.2–2.4 kg);
//! - `thrust_max_n = 8`: thrust-to-weight about 2 at the default tilt
//!   (`6 * 8 * cos 20° / (2.2 * 9.8) = 2.09`), the usual margin for a multirotor that must
//!   both hover and manoeuvre (about 0.8 kgf per rotor, in the range of 10-inch propellers on
//!   4S motors of this class);
//! - `tilt_deg = 20`: alternating lateral tilt of a fixed-tilt fully actuated hexarotor, of
//!   the order of the optimum found by Rajappa, Ryll, Bülthoff and Franchi, "Modeling, control
//!   and design optimization for a fully-actuated hexarotor aerial vehicle with tilted
//!   propellers", ICRA 2015;
//! - `torque_coefficient_m = 0.016`: drag-torque to thrust ratio `c_q / c_t` of 10-inch
//!   propellers (typically 0.01–0.02 m);
//! - `motor_time_constant_s = 0.03`: the 20–50-ms first-order thrust response usually
//!   identified for small brushless propulsion units (e.g. Bangura and Mahony, "Nonlinear
//!   dynamic modeling for high performance control of a quadrotor", ACRA 2012);
//! - `servo_torque_max_nm = 4.1`, `servo_time_constant_s = 0.02`: a Dynamixel XM430-W350
//!   class joint servo (4.1 N m stall torque at 12 V), with a 20-ms current/torque loop lag.
//!
//! These are representative values of the platform class, not the identification of one
//! vehicle; every one is configurable.
//!
//! # A degraded rotor
//! `rotor_fault` ([`RotorFaultConfig`], off by default) degrades one rotor, its index drawn
//! per episode, from a drawn time on: it then produces `efficiency` times the thrust its motor
//! would (a chipped or cracked propeller, a weak ESC), at most `efficiency * thrust_max_n`.
//! The thrust drops at once; the motor still follows its command. The allocation does *not*
//! know: the controller keeps commanding the healthy rotor set, and the shortfall reaches the
//! plant as part of the lumped disturbance the estimator has to absorb. The saturation record
//! stays the allocation's (a command at a limit), which the fault does not change.

pub mod allocation;
pub mod rotors;
pub mod servo;
pub mod vectoring;

use serde::{Deserialize, Serialize};

use crate::disturbance::check_range;
use crate::disturbance::rng::{family_rng, stream, uniform, uniform01};
use crate::error::{check, ConfigError, Loc};
use crate::plant::BodyParams;
use crate::types::{Vec3, Vec8};

pub use allocation::{Allocation, Allocator};
pub use rotors::{Rotor, RotorSet, MAX_ROTORS};
pub use servo::Servo;
pub use vectoring::{AttitudeCommand, CommandFilter, Vectoring};

/// Which actuation sits between the controller and the plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ActuationModel {
    /// The paper's fully actuated model: the plant receives the commanded generalised force.
    #[default]
    Ideal,
    /// Six rotors tilted alternately by `±tilt_deg` about their arms: fully actuated (6x6).
    Hexarotor,
    /// Four coplanar rotors along body z (the paper's E1): collective thrust and three
    /// torques (rank 4). The lateral force of the command is produced by tilting the
    /// vehicle ([`vectoring`]).
    Quadrotor,
}

/// `scenario.actuation`. The `Default` is `model = "ideal"` (today's plant, bit for bit)
/// with the numbers of [`ActuationConfig::hexarotor`] in the other fields, so that setting
/// only `model` selects a realistic vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuationConfig {
    /// `ideal`, `hexarotor` or `quadrotor`.
    pub model: ActuationModel,
    /// Maximum thrust of one rotor, N (the minimum is 0: rotors do not reverse).
    pub thrust_max_n: f64,
    /// First-order motor time constant, s (0: the thrust follows its command at once).
    pub motor_time_constant_s: f64,
    /// Hexarotor: tilt of each rotor about its arm, alternating in sign, degrees.
    pub tilt_deg: f64,
    /// Distance of each rotor from the base origin, m.
    pub arm_length_m: f64,
    /// Drag torque per unit thrust about the rotor axis, m.
    pub torque_coefficient_m: f64,
    /// Joint servo torque limit (both joints), N m.
    pub servo_torque_max_nm: f64,
    /// Joint servo first-order time constant, s (0: no lag).
    pub servo_time_constant_s: f64,
    /// Quadrotor: natural frequency of the critically damped attitude command filter,
    /// rad/s ([`vectoring`]).
    pub attitude_filter_omega_rad_s: f64,
    /// Quadrotor: largest commanded tilt of body z from the vertical, degrees.
    pub tilt_limit_deg: f64,
    /// One degraded rotor (`None`: all healthy). Needs a rotor model.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rotor_fault: Option<RotorFaultConfig>,
}

/// `actuation.rotor_fault`: one rotor, drawn uniformly per episode, keeps `efficiency ~
/// U[efficiency]` of its thrust from the time `U[time_s]` on (module docs).
///
/// The `Default` (used by the `hard` level) is `efficiency = [0.5, 0.8]`, `time_s = [5, 35]`:
/// a partial loss of 20–50 % of one rotor's thrust, the range of propeller damage studied in
/// the multirotor fault-tolerance literature (e.g. Mueller and D'Andrea, "Stability and
/// control of a quadrocopter despite the complete loss of one, two, or three propellers",
/// ICRA 2014, treats the total loss; partial losses of this order are the usual test case of
/// fault-tolerant control allocation), struck mid-flight after `t_a`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RotorFaultConfig {
    /// Efficiency range `[lo, hi]`, `0 <= lo <= hi <= 1` (1: healthy, 0: the rotor is out).
    pub efficiency: [f64; 2],
    /// Onset-time range `[lo, hi]`, s, `0 <= lo <= hi` (finite).
    pub time_s: [f64; 2],
}

impl Default for RotorFaultConfig {
    fn default() -> Self {
        RotorFaultConfig {
            efficiency: [0.5, 0.8],
            time_s: [5.0, 35.0],
        }
    }
}

/// The drawn fault of one episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotorFault {
    /// Index of the degraded rotor (`0..n_rotors`).
    pub rotor: usize,
    /// Its thrust factor.
    pub efficiency: f64,
    /// Onset time, s.
    pub time_s: f64,
}

impl RotorFaultConfig {
    /// Checks ranges; `prefix` is the dotted path (`actuation.rotor_fault`).
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        check_range(&format!("{prefix}.efficiency"), self.efficiency, 0.0, 1.0)?;
        check_range(&format!("{prefix}.time_s"), self.time_s, 0.0, f64::INFINITY)
    }

    /// The fault of the episode `seed` on a set of `n_rotors >= 1` (its own stream: rotor,
    /// efficiency, time, one word each).
    pub fn draw(&self, seed: u64, n_rotors: usize) -> RotorFault {
        let mut rng = family_rng(seed, stream::ROTOR_FAULT);
        let rotor = ((uniform01(&mut rng) * n_rotors as f64) as usize).min(n_rotors - 1);
        let efficiency = uniform(&mut rng, self.efficiency[0], self.efficiency[1]);
        let time_s = uniform(&mut rng, self.time_s[0], self.time_s[1]);
        RotorFault {
            rotor,
            efficiency,
            time_s,
        }
    }
}

impl Default for ActuationConfig {
    fn default() -> Self {
        ActuationConfig {
            model: ActuationModel::Ideal,
            ..ActuationConfig::hexarotor()
        }
    }
}

/// Upper bound of both time constants, s.
pub const MAX_TIME_CONSTANT_S: f64 = 1.0;
/// Upper bound of `tilt_deg`.
pub const MAX_TILT_DEG: f64 = 45.0;
/// Upper bound of `tilt_limit_deg` (the Euler angles stay away from `theta = 90°`).
pub const MAX_TILT_LIMIT_DEG: f64 = 75.0;
/// Upper bound of `attitude_filter_omega_rad_s`.
pub const MAX_ATTITUDE_FILTER_OMEGA: f64 = 1000.0;
/// Default `attitude_filter_omega_rad_s`: chosen by measurement ([`vectoring`] docs).
pub const DEFAULT_ATTITUDE_FILTER_OMEGA: f64 = 20.0;

impl ActuationConfig {
    /// A ~2-kg class fully actuated hexarotor (the numbers and their sources: module docs).
    pub fn hexarotor() -> Self {
        ActuationConfig {
            model: ActuationModel::Hexarotor,
            thrust_max_n: 8.0,
            motor_time_constant_s: 0.03,
            tilt_deg: 20.0,
            arm_length_m: 0.275,
            torque_coefficient_m: 0.016,
            servo_torque_max_nm: 4.1,
            servo_time_constant_s: 0.02,
            attitude_filter_omega_rad_s: DEFAULT_ATTITUDE_FILTER_OMEGA,
            tilt_limit_deg: 45.0,
            rotor_fault: None,
        }
    }

    /// The same vehicle class as a quadrotor (four untilted rotors, X layout). Its rotors
    /// are larger (12 N each) so that the thrust-to-weight stays about 2.
    pub fn quadrotor() -> Self {
        ActuationConfig {
            model: ActuationModel::Quadrotor,
            thrust_max_n: 12.0,
            tilt_deg: 0.0,
            ..ActuationConfig::hexarotor()
        }
    }

    /// Checks ranges; `prefix` is the dotted path (`actuation`), `body` the nominal bodies
    /// (the thrust limit must hold the total mass in a level hover).
    pub fn validate(&self, prefix: &str, body: &BodyParams) -> Result<(), ConfigError> {
        let f = |name: &str| format!("{prefix}.{name}");
        check::positive(&f("thrust_max_n"), self.thrust_max_n)?;
        check::in_closed(
            &f("motor_time_constant_s"),
            self.motor_time_constant_s,
            0.0,
            MAX_TIME_CONSTANT_S,
        )?;
        check::in_closed(&f("tilt_deg"), self.tilt_deg, 0.0, MAX_TILT_DEG)?;
        check::in_closed(&f("arm_length_m"), self.arm_length_m, 1e-3, 2.0)?;
        check::in_closed(
            &f("torque_coefficient_m"),
            self.torque_coefficient_m,
            0.0,
            0.1,
        )?;
        check::positive(&f("servo_torque_max_nm"), self.servo_torque_max_nm)?;
        check::in_closed(
            &f("servo_time_constant_s"),
            self.servo_time_constant_s,
            0.0,
            MAX_TIME_CONSTANT_S,
        )?;
        check::in_closed(
            &f("attitude_filter_omega_rad_s"),
            self.attitude_filter_omega_rad_s,
            0.1,
            MAX_ATTITUDE_FILTER_OMEGA,
        )?;
        check::in_closed(
            &f("tilt_limit_deg"),
            self.tilt_limit_deg,
            1.0,
            MAX_TILT_LIMIT_DEG,
        )?;
        if let Some(c) = &self.rotor_fault {
            c.validate(&f("rotor_fault"))?;
            if self.model == ActuationModel::Ideal {
                return Err(ConfigError::invalid(
                    f("rotor_fault"),
                    "needs rotors: allowed with model = \"hexarotor\" or \"quadrotor\"",
                ));
            }
        }
        if self.model == ActuationModel::Ideal {
            return Ok(());
        }
        if self.model == ActuationModel::Hexarotor && self.tilt_deg == 0.0 {
            return Err(ConfigError::out_of_range(
                f("tilt_deg"),
                self.tilt_deg,
                format!(
                    "(0, {MAX_TILT_DEG}] for a hexarotor (untilted rotors cannot push sideways)"
                ),
            ));
        }
        if self.model == ActuationModel::Quadrotor && self.torque_coefficient_m == 0.0 {
            return Err(ConfigError::out_of_range(
                f("torque_coefficient_m"),
                0.0,
                "(0, 0.1] for a quadrotor (its yaw torque is the rotors' drag torque)",
            ));
        }
        let rotors = RotorSet::from_config(self);
        let Some(alloc) = Allocator::new(&rotors) else {
            return Err(ConfigError::invalid(
                prefix,
                "the rotor geometry gives a singular allocation (check tilt_deg, arm_length_m, torque_coefficient_m)",
            ));
        };
        // Level hover with the arm hanging straight down: a pure vertical force m_tot g.
        let m_tot = body.m_u + body.m_1 + body.m_2;
        let hover = alloc.solve(&Vec3::new(0.0, 0.0, m_tot * body.g), &Vec3::zeros());
        let need = hover[..rotors.len()].iter().fold(0.0f64, |a, &u| a.max(u));
        if self.thrust_max_n < need {
            return Err(ConfigError::out_of_range(
                f("thrust_max_n"),
                self.thrust_max_n,
                format!("[{need}, inf): hovering m_tot = {m_tot} kg needs {need} N per rotor"),
            ));
        }
        Ok(())
    }
}

/// A first-order lag `x' = (x_cmd - x) / T` discretised **exactly** for a command held over
/// a step of length `dt`: `x(t + dt) = x_cmd + (x - x_cmd) exp(-dt/T)`. What the plant
/// receives over the step is the exact step mean
/// `x_cmd + (x - x_cmd) (T/dt) (1 - exp(-dt/T))`, so the impulse delivered over every step is
/// exact and `T -> 0` recovers the ideal, instantaneous actuator (no extra delay of a step).
/// The motor and servo states are therefore *not* RK4 states.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstOrderLag {
    /// `exp(-dt/T)` (0 for `T = 0`).
    pub decay: f64,
    /// `(T/dt) (1 - exp(-dt/T))` (0 for `T = 0`).
    pub mean_gain: f64,
}

impl FirstOrderLag {
    /// The lag of time constant `t_const` (s, `>= 0`) over steps of `dt` (s, `> 0`).
    pub fn new(t_const: f64, dt: f64) -> Self {
        if t_const <= 0.0 {
            return FirstOrderLag {
                decay: 0.0,
                mean_gain: 0.0,
            };
        }
        let r = dt / t_const;
        FirstOrderLag {
            decay: (-r).exp(),
            // -expm1 keeps precision when dt << T.
            mean_gain: -(-r).exp_m1() / r,
        }
    }

    /// Advances `x` by one step towards `cmd`; returns the step mean.
    #[inline]
    pub fn step(&self, x: &mut f64, cmd: f64) -> f64 {
        let e = *x - cmd;
        let mean = cmd + e * self.mean_gain;
        *x = cmd + e * self.decay;
        mean
    }
}

/// The run-time actuator of one episode: rotors, allocation, motor states and servos.
#[derive(Debug, Clone)]
pub struct Actuator {
    rotors: RotorSet,
    alloc: Allocator,
    thrust_max: f64,
    motor: FirstOrderLag,
    servo: Servo,
    /// Commanded thrusts (held over the control period), N.
    cmd: [f64; MAX_ROTORS],
    /// Motor thrust states at the current time, N.
    thrust: [f64; MAX_ROTORS],
    /// Thrusts applied over the last physics step (its exact mean), N.
    applied: [f64; MAX_ROTORS],
    /// Thrust factor of each rotor (1: healthy; [`Actuator::degrade`]).
    efficiency: [f64; MAX_ROTORS],
    tau_applied: Vec8,
    /// Body force and torque of the applied thrusts over the current physics step, and the
    /// servo torques: held in the body (and joint) frame while RK4 moves the state.
    wrench: (Vec3, Vec3, [f64; 2]),
    saturated: bool,
    started: bool,
}

impl Actuator {
    /// The allocation and the per-rotor thrust limit, N (what a law needs to know the
    /// authority the allocation leaves it).
    pub fn allocation(&self) -> (Allocator, f64) {
        (self.alloc.clone(), self.thrust_max)
    }

    /// The actuator of `cfg` for physics steps of `dt`; `None` for `model = "ideal"`.
    /// `cfg` must have passed [`ActuationConfig::validate`].
    pub fn new(cfg: &ActuationConfig, dt: f64) -> Option<Self> {
        if cfg.model == ActuationModel::Ideal {
            return None;
        }
        let rotors = RotorSet::from_config(cfg);
        let alloc = Allocator::new(&rotors)?;
        Some(Actuator {
            rotors,
            alloc,
            thrust_max: cfg.thrust_max_n,
            motor: FirstOrderLag::new(cfg.motor_time_constant_s, dt),
            servo: Servo::new(cfg.servo_torque_max_nm, cfg.servo_time_constant_s, dt),
            cmd: [0.0; MAX_ROTORS],
            thrust: [0.0; MAX_ROTORS],
            applied: [0.0; MAX_ROTORS],
            efficiency: [1.0; MAX_ROTORS],
            tau_applied: Vec8::zeros(),
            wrench: (Vec3::zeros(), Vec3::zeros(), [0.0; 2]),
            saturated: false,
            started: false,
        })
    }

    /// Back to the start of an episode: the motor and servo states are set from the first
    /// command (the vehicle is already flying at `t = 0`).
    pub fn reset(&mut self) {
        self.started = false;
        self.cmd = [0.0; MAX_ROTORS];
        self.thrust = [0.0; MAX_ROTORS];
        self.applied = [0.0; MAX_ROTORS];
        self.efficiency = [1.0; MAX_ROTORS];
        self.tau_applied = Vec8::zeros();
        self.wrench = (Vec3::zeros(), Vec3::zeros(), [0.0; 2]);
        self.saturated = false;
        self.servo.reset();
    }

    /// From now on rotor `rotor` produces `efficiency` times its motor's thrust (a fault the
    /// allocation does not know about; until [`Actuator::reset`]).
    pub fn degrade(&mut self, rotor: usize, efficiency: f64) {
        if let Some(e) = self.efficiency[..self.rotors.len()].get_mut(rotor) {
            *e = efficiency;
        }
    }

    /// Thrust factor of each rotor (1 when healthy).
    pub fn efficiencies(&self) -> &[f64] {
        &self.efficiency[..self.rotors.len()]
    }

    /// The rotor geometry.
    pub fn rotors(&self) -> &RotorSet {
        &self.rotors
    }

    /// Sets the commands from the commanded generalised force `tau` at the measured
    /// coordinates `xi` (once per control update). Returns whether anything saturated.
    pub fn command(&mut self, tau: &Vec8, xi: &Vec8) -> bool {
        let (f_b, tau_b) = rotors::body_wrench_from_generalized(tau, xi);
        let a = self.alloc.allocate(&f_b, &tau_b, self.thrust_max);
        self.finish_command(a, tau)
    }

    /// Open loop, bypassing allocation: sets the rotor thrust commands `thrust` (N, one per
    /// rotor) and the joint servo torque commands `servo` (N m) directly, once per control
    /// update. As for an allocated command, the limits act on the *command*, before the lag:
    /// each thrust is clamped to `[0, thrust_max_n]` and each servo torque to
    /// `±servo_torque_max_nm`; returns whether any was clamped. A wrong length or a
    /// non-finite value is an error naming `rotor_commands[i]` / `servo_commands[j]`.
    pub fn command_rotors(&mut self, thrust: &[f64], servo: [f64; 2]) -> Result<bool, ConfigError> {
        let n = self.rotors.len();
        if thrust.len() != n {
            return Err(ConfigError::invalid(
                "rotor_commands",
                format!(
                    "has {} values: allowed exactly {n} (one per rotor)",
                    thrust.len()
                ),
            ));
        }
        let bad = |name: &str, i: usize, x: f64| {
            Err(ConfigError::not_finite(Loc::root().key(name).index(i), x))
        };
        if let Some((i, &x)) = thrust.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return bad("rotor_commands", i, x);
        }
        if let Some((j, &x)) = servo.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return bad("servo_commands", j, x);
        }
        let mut a = Allocation {
            thrust: [0.0; MAX_ROTORS],
            saturated: false,
            torque_scale: 1.0,
            force_scale: 1.0,
            lateral_scale: 1.0,
            yaw_scale: 1.0,
        };
        for (c, &f) in a.thrust.iter_mut().zip(thrust) {
            *c = f.clamp(0.0, self.thrust_max);
            a.saturated |= *c != f;
        }
        // The servos read the joint channels of a generalised force.
        let mut tau = Vec8::zeros();
        (tau[6], tau[7]) = (servo[0], servo[1]);
        Ok(self.finish_command(a, &tau))
    }

    /// The MPC's commands (law `mpc`): rotor thrusts `thrust` (N, one per rotor) and servo
    /// torques `servo` (N m), already within the limits, plus the residual generalised
    /// force `residual` (an agent's, zero otherwise) turned into rotor thrusts by the
    /// unconstrained allocation at the measured `xi` and into servo torques on the joint
    /// rows; the sum is clamped to the limits. Returns whether the sum was clamped.
    pub fn command_mpc(
        &mut self,
        thrust: &[f64],
        servo: [f64; 2],
        residual: &Vec8,
        xi: &Vec8,
    ) -> bool {
        let n = self.rotors.len();
        let (f_b, tau_b) = rotors::body_wrench_from_generalized(residual, xi);
        let extra = self.alloc.solve(&f_b, &tau_b);
        let mut a = Allocation {
            thrust: [0.0; MAX_ROTORS],
            saturated: false,
            torque_scale: 1.0,
            force_scale: 1.0,
            lateral_scale: 1.0,
            yaw_scale: 1.0,
        };
        for i in 0..n {
            let f = thrust[i] + extra[i];
            a.thrust[i] = f.clamp(0.0, self.thrust_max);
            a.saturated |= a.thrust[i] != f;
        }
        let mut tau = Vec8::zeros();
        (tau[6], tau[7]) = (servo[0] + residual[6], servo[1] + residual[7]);
        self.finish_command(a, &tau)
    }

    fn finish_command(&mut self, a: Allocation, tau: &Vec8) -> bool {
        self.cmd = a.thrust;
        let servo_sat = self.servo.command([tau[6], tau[7]]);
        if !self.started {
            self.thrust = self.cmd;
            self.servo.start_at_command();
            self.started = true;
        }
        self.saturated = a.saturated || servo_sat;
        self.saturated
    }

    /// As [`Actuator::command`] with the body force replaced by the collective thrust
    /// `[0, 0, thrust]` (the quadrotor's thrust vectoring chose it): torques from the Euler
    /// channels of `tau` at the measured `xi`, joints to the servos.
    pub fn command_thrust(&mut self, thrust: f64, tau: &Vec8, xi: &Vec8) -> bool {
        let (_, tau_b) = rotors::body_wrench_from_generalized(tau, xi);
        let a = self
            .alloc
            .allocate(&Vec3::new(0.0, 0.0, thrust), &tau_b, self.thrust_max);
        self.finish_command(a, tau)
    }

    /// The rotor thrust limit times the number of rotors: the largest collective thrust, N.
    pub fn collective_max(&self) -> f64 {
        self.thrust_max * self.rotors.len() as f64
    }

    /// One physics step: advances motors and servos exactly (their step means are held
    /// over the step, as body wrench and joint torques) and returns the generalised force
    /// they apply at the true coordinates `xi` of the step's start.
    pub fn advance(&mut self, xi: &Vec8) -> Vec8 {
        let n = self.rotors.len();
        for i in 0..n {
            // A degraded rotor loses thrust at once; its motor still follows the command.
            self.applied[i] =
                self.motor.step(&mut self.thrust[i], self.cmd[i]) * self.efficiency[i];
        }
        let (f_b, tau_b) = self.rotors.wrench(&self.applied[..n]);
        self.wrench = (f_b, tau_b, self.servo.advance());
        self.tau_applied = self.tau_at(xi);
        self.tau_applied
    }

    /// The generalised force of this physics step's held body wrench and joint torques at
    /// coordinates `xi` (`R f_b` for `p`, `W' tau_b` for the Euler angles): the rotors turn
    /// with the body, so every RK4 stage maps the wrench at its own attitude (holding the
    /// generalised force instead would make the rotor plant first order in `dt`).
    pub fn tau_at(&self, xi: &Vec8) -> Vec8 {
        let (f_b, tau_b, q) = &self.wrench;
        let mut tau = rotors::generalized_from_body_wrench(f_b, tau_b, xi);
        tau[6] = q[0];
        tau[7] = q[1];
        tau
    }

    /// The generalised force the current commands ask for at coordinates `xi` (the rotor
    /// thrust commands' body wrench mapped at `xi`, the servo commands on the joints): what a
    /// direct command requests before the lags.
    pub fn commanded_tau(&self, xi: &Vec8) -> Vec8 {
        let n = self.rotors.len();
        let (f_b, tau_b) = self.rotors.wrench(&self.cmd[..n]);
        let mut tau = rotors::generalized_from_body_wrench(&f_b, &tau_b, xi);
        let q = self.servo.commands();
        tau[6] = q[0];
        tau[7] = q[1];
        tau
    }

    /// The rotor thrust limit, N.
    pub fn thrust_max(&self) -> f64 {
        self.thrust_max
    }

    /// Rotor thrust commands of the last control update, N.
    pub fn commands(&self) -> &[f64] {
        &self.cmd[..self.rotors.len()]
    }

    /// Thrusts applied over the last physics step (exact step means), N.
    pub fn applied_thrusts(&self) -> &[f64] {
        &self.applied[..self.rotors.len()]
    }

    /// Motor thrust states now, N.
    pub fn thrust_states(&self) -> &[f64] {
        &self.thrust[..self.rotors.len()]
    }

    /// The generalised force applied over the last physics step.
    pub fn tau_applied(&self) -> Vec8 {
        self.tau_applied
    }

    /// Whether the last command saturated (rotor allocation or servo torque limit).
    pub fn saturated(&self) -> bool {
        self.saturated
    }

    /// The joint servos.
    pub fn servo(&self) -> &Servo {
        &self.servo
    }
}
