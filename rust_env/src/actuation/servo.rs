//! The arm's joint servos: the commanded joint torque is limited to
//! `[-servo_torque_max_nm, servo_torque_max_nm]` (recorded as saturation), then the servo's
//! output torque follows it through a first-order lag of `servo_time_constant_s`, discretised
//! exactly ([`FirstOrderLag`]). Being a convex combination of limited commands, the output
//! never exceeds the limit.

use super::FirstOrderLag;

/// Both joint servos of the arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Servo {
    torque_max: f64,
    lag: FirstOrderLag,
    /// Limited commands, N m.
    cmd: [f64; 2],
    /// Output torque states, N m.
    torque: [f64; 2],
    /// Output applied over the last step (exact step mean), N m.
    applied: [f64; 2],
}

impl Servo {
    /// Servos with limit `torque_max` (N m, `> 0`) and time constant `t_const` (s, `>= 0`)
    /// stepped every `dt` s, starting at rest (zero torque).
    pub fn new(torque_max: f64, t_const: f64, dt: f64) -> Self {
        Servo {
            torque_max,
            lag: FirstOrderLag::new(t_const, dt),
            cmd: [0.0; 2],
            torque: [0.0; 2],
            applied: [0.0; 2],
        }
    }

    /// Back to rest.
    pub fn reset(&mut self) {
        self.cmd = [0.0; 2];
        self.torque = [0.0; 2];
        self.applied = [0.0; 2];
    }

    /// Sets the (limited) command; true if either joint hit the limit.
    pub fn command(&mut self, tau: [f64; 2]) -> bool {
        let mut sat = false;
        for (c, t) in self.cmd.iter_mut().zip(tau) {
            *c = t.clamp(-self.torque_max, self.torque_max);
            sat |= *c != t;
        }
        sat
    }

    /// Sets the output state to the current command (no transient at the start).
    pub fn start_at_command(&mut self) {
        self.torque = self.cmd;
    }

    /// One step: advances the lag and returns the torque applied over it (its exact mean).
    pub fn advance(&mut self) -> [f64; 2] {
        for j in 0..2 {
            self.applied[j] = self.lag.step(&mut self.torque[j], self.cmd[j]);
        }
        self.applied
    }

    /// Limited commands, N m.
    pub fn commands(&self) -> [f64; 2] {
        self.cmd
    }

    /// Output torque applied over the last step (its exact mean), N m.
    pub fn applied(&self) -> [f64; 2] {
        self.applied
    }

    /// Output torque states now, N m.
    pub fn torques(&self) -> [f64; 2] {
        self.torque
    }

    /// The torque limit, N m.
    pub fn torque_max(&self) -> f64 {
        self.torque_max
    }
}
