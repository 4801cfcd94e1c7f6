//! Disturbance observer on the measured acceleration (kind `observer`, docs/model.md §6.9).
//!
//! Per control update `k`, with `v` the measured `xi_dot`, `T` the control period and
//! `tau_c` the command paired with the measurement:
//!
//! `d_meas_k = M_n(xi_k) (v_k - v_{k-1}) / T + h_n(xi_k, v_k) + G_n(xi_k) - tau_c`,
//! `d_hat_k = d_hat_{k-1} + a (d_meas_k - d_hat_{k-1})`, `a = 1 - exp(-T / observer_tau_s)`.
//!
//! A measurement `n` control periods old differences the velocities of updates `k - n - 1`
//! and `k - n`: the force over that interval is the command sent at update `k - n - 1`, i.e.
//! `n` updates before the previous one. The observer keeps the last `n + 1` commands for
//! that, and estimates 0 until it has a velocity difference and its command.

use std::collections::VecDeque;

use crate::types::Vec8;

use super::EstimatorInput;

/// The observer's state between updates.
#[derive(Debug, Clone)]
pub struct Observer {
    /// `observer_tau_s`, s (`> 0`, validated).
    tau_s: f64,
    /// The measured velocity of the previous update.
    v_prev: Option<Vec8>,
    /// The commands of the last updates, oldest first (at most `delay + 1`).
    commands: VecDeque<Vec8>,
    d_hat: Vec8,
}

impl Observer {
    /// An observer of time constant `tau_s` (s, `> 0`).
    pub fn new(tau_s: f64) -> Self {
        Observer {
            tau_s,
            v_prev: None,
            commands: VecDeque::new(),
            d_hat: Vec8::zeros(),
        }
    }

    /// Advances by one control update and returns `d_hat`.
    pub fn step(&mut self, input: &EstimatorInput) -> Vec8 {
        if let Some(tau) = input.tau_prev {
            self.commands.push_back(*tau);
        }
        let keep = input.delay + 1;
        while self.commands.len() > keep {
            self.commands.pop_front();
        }
        let v = *input.xi_dot;
        if let (Some(v_prev), true) = (self.v_prev, self.commands.len() == keep) {
            let dyn_n = input.dynamics;
            let tau_c = self.commands[0];
            let d_meas = dyn_n.m * ((v - v_prev) / input.dt) + dyn_n.h + dyn_n.g - tau_c;
            let a = -(-input.dt / self.tau_s).exp_m1();
            self.d_hat += (d_meas - self.d_hat) * a;
        }
        self.v_prev = Some(v);
        self.d_hat
    }

    /// Forgets the velocity, the commands and the estimate.
    pub fn reset(&mut self) {
        self.v_prev = None;
        self.commands.clear();
        self.d_hat = Vec8::zeros();
    }
}
