//! Constrained linear MPC (law `mpc`, docs/model.md §5.2): the law that knows the rotor
//! limits, the motor and servo lags and the measurement latency.
//!
//! Every `step_s` (a whole number `k` of control periods) the law
//!
//! 1. **linearises** the nominal model about the *measured* state and its own estimate of
//!    the actuator states: `z = [xi, xi_dot, f_lag]`, `z' = A z + B v + c` with `v` the
//!    commands (the rotor thrusts and the two servo torques; on `ideal` actuation the eight
//!    generalised forces). The acceleration rows `xi_ddot = M^-1 (F(xi) f + S u + d_hat - h -
//!    G)` are differentiated in `xi`, `xi_dot` by central differences of the plant's own
//!    model ([`Plant::dynamics`]) and exactly in the inputs; a lagged input's state obeys
//!    `f' = (v - f) / T`. About the measured state rather than the reference: on the
//!    quadrotor the thrust-direction sensitivity (`d(R f_b)/d eta`, how tilting moves the
//!    vehicle) must be that of the attitude the vehicle has, and the reference's level
//!    attitude with its hover thrust is not it whenever a disturbance is pushed back;
//! 2. **discretises** it exactly for a command held over one control period (`exp` of the
//!    augmented `[[A, B, c], [0, 0, 0]]`), and over a prediction step by powers of that;
//! 3. **predicts over the latency**: the measurement is `n = latency_s / h` periods old, so
//!    the state is propagated over those periods with the commands the law sent in them
//!    (it keeps them, and the lag states it modelled, in a ring);
//! 4. **solves** the condensed QP over `horizon` steps with `moves` free moves (move
//!    blocking: move `j` is held over steps `[j N / N_c, (j+1) N / N_c)`),
//!    `min sum_k |[xi, xi_dot]_k - r_k|^2_Q + sum_k |v_k - v_trim|^2_R + sum_j |V_j -
//!    V_{j-1}|^2_Rd` (the terminal step's `Q` times `terminal_weight`, `V_{-1}` the command
//!    sent last, `v_trim` the unconstrained hover allocation of `h + G - d_hat`), subject to
//!    `0 <= f_i <= thrust_max_n` and `|u_j| <= servo_torque_max_nm` (no bound on `ideal`),
//!    with Clarabel (an interior-point solver; it has no warm start, so every solve starts
//!    cold and the law is deterministic whatever the thread count);
//! 5. sends the first move, held until the next solve.
//!
//! `d_hat` (from any estimator, the previous update's, as the geometric law's) enters the
//! prediction as a known constant generalised force.
//!
//! **Fallback.** A solve that does not end `Solved` or `AlmostSolved` (iteration limit,
//! numerical error, infeasibility), or returns a non-finite move, is not used: the law sends
//! the previous plan's move for this time if that plan still covers it, else the trim
//! clamped to the limits, and counts the fallback ([`MpcStats`]). It never panics.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use super::{ControlLaw, LawInput, LawOutput, LawTerms};
use crate::actuation::rotors::{body_wrench_from_generalized, generalized_from_body_wrench};
use crate::actuation::{ActuationConfig, ActuationModel, Allocator, RotorSet, MAX_ROTORS};
use crate::error::{check, ConfigError};
use crate::plant::{BodyParams, MassFactor, Plant};
use crate::reference::ReferenceConfig;
use crate::types::Vec8;

/// Most commands of any vehicle: six rotors and two servos (eight generalised forces when
/// ideal).
pub const MAX_INPUTS: usize = MAX_ROTORS + 2;

/// Largest `horizon` and `moves`.
pub const MAX_HORIZON: usize = 200;

/// `controller.mpc`: horizon, weights and solver limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcConfig {
    /// Prediction step and solve period, s, in `(0, 1]`; rounded to a whole number of
    /// control periods (at least one).
    pub step_s: f64,
    /// Prediction steps, `[1, 200]`.
    pub horizon: usize,
    /// Free moves (move blocking), `[1, horizon]`.
    pub moves: usize,
    /// Weight on `xi - xi_d` per channel (`x, y, z, phi, theta, psi, q1, q2`), 1/m^2 and
    /// 1/rad^2, `>= 0`.
    pub q_xi: [f64; 8],
    /// Weight on `xi_dot - xi_d_dot` per channel, s^2/m^2 and s^2/rad^2, `>= 0`.
    pub q_xi_dot: [f64; 8],
    /// Multiplies `q_xi` and `q_xi_dot` at the last prediction step, `>= 0`.
    pub terminal_weight: f64,
    /// Weight on a rotor thrust's distance from the trim, 1/N^2 (on `ideal`: the six base
    /// forces), `>= 0`.
    pub r_thrust: f64,
    /// Weight on a servo torque's distance from the trim, 1/(N m)^2, `>= 0`.
    pub r_servo: f64,
    /// Weight on a rotor thrust's change between moves, 1/N^2, `>= 0`.
    pub r_rate_thrust: f64,
    /// Weight on a servo torque's change between moves, 1/(N m)^2, `>= 0`.
    pub r_rate_servo: f64,
    /// Slope `Lambda` of the estimator's error `s = eps2 + Lambda eps1` per channel, 1/s,
    /// `> 0`. Default the PD's `Kp / Kd = omega / 2`.
    pub estimator_lambda: [f64; 8],
    /// Clarabel's iteration limit, `[1, 1000]`.
    pub max_iter: u32,
    /// Predict the measurement over the sensor latency (step 3 of the module docs).
    #[serde(deserialize_with = "crate::error::strict_bool")]
    pub predict_latency: bool,
}

impl Default for MpcConfig {
    fn default() -> Self {
        MpcConfig {
            step_s: 0.01,
            horizon: 20,
            moves: 5,
            q_xi: [400.0, 400.0, 400.0, 100.0, 100.0, 100.0, 100.0, 100.0],
            q_xi_dot: [40.0, 40.0, 40.0, 2.0, 2.0, 2.0, 1.0, 1.0],
            terminal_weight: 10.0,
            r_thrust: 0.01,
            r_servo: 0.1,
            r_rate_thrust: 0.01,
            r_rate_servo: 0.1,
            estimator_lambda: [2.0, 2.0, 2.0, 10.0, 10.0, 10.0, 6.0, 6.0],
            max_iter: 50,
            predict_latency: true,
        }
    }
}

impl MpcConfig {
    /// Checks ranges; `prefix` is the dotted path (`controller.mpc`).
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        let f = |name: &str| format!("{prefix}.{name}");
        check::finite(&f("step_s"), self.step_s)?;
        if !(self.step_s > 0.0 && self.step_s <= 1.0) {
            return Err(ConfigError::out_of_range(
                f("step_s"),
                self.step_s,
                "(0, 1]",
            ));
        }
        if !(1..=MAX_HORIZON).contains(&self.horizon) {
            return Err(ConfigError::out_of_range(
                f("horizon"),
                self.horizon as f64,
                format!("[1, {MAX_HORIZON}] (an integer)"),
            ));
        }
        if !(1..=self.horizon).contains(&self.moves) {
            return Err(ConfigError::out_of_range(
                f("moves"),
                self.moves as f64,
                format!("[1, horizon = {}] (an integer)", self.horizon),
            ));
        }
        for k in 0..8 {
            check::non_negative(&format!("{prefix}.q_xi[{k}]"), self.q_xi[k])?;
            check::non_negative(&format!("{prefix}.q_xi_dot[{k}]"), self.q_xi_dot[k])?;
            check::positive(
                &format!("{prefix}.estimator_lambda[{k}]"),
                self.estimator_lambda[k],
            )?;
        }
        for (name, v) in [
            ("terminal_weight", self.terminal_weight),
            ("r_thrust", self.r_thrust),
            ("r_servo", self.r_servo),
            ("r_rate_thrust", self.r_rate_thrust),
            ("r_rate_servo", self.r_rate_servo),
        ] {
            check::non_negative(&f(name), v)?;
        }
        if !(1..=1000).contains(&self.max_iter) {
            return Err(ConfigError::out_of_range(
                f("max_iter"),
                self.max_iter as f64,
                "[1, 1000] (an integer)",
            ));
        }
        Ok(())
    }

    pub(crate) fn is_default(&self) -> bool {
        *self == MpcConfig::default()
    }

    /// Control periods per prediction step for a control period `h` (s): `step_s / h`
    /// rounded, at least 1.
    pub fn periods_per_step(&self, h: f64) -> usize {
        ((self.step_s / h).round() as usize).max(1)
    }
}

/// How one solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MpcStatus {
    /// No solve yet this episode.
    #[default]
    None,
    /// Solved to Clarabel's tolerances (or its reduced ones, `AlmostSolved`).
    Solved,
    /// The iteration limit `max_iter` was reached (fallback).
    MaxIterations,
    /// The constraints admit no solution (fallback).
    Infeasible,
    /// A numerical error, no progress, or a non-finite solution (fallback).
    Failed,
}

impl MpcStatus {
    /// The snake_case name (`info["mpc_status"]`).
    pub fn as_str(&self) -> &'static str {
        match self {
            MpcStatus::None => "none",
            MpcStatus::Solved => "solved",
            MpcStatus::MaxIterations => "max_iterations",
            MpcStatus::Infeasible => "infeasible",
            MpcStatus::Failed => "failed",
        }
    }

    /// True when the solution is used (no fallback).
    pub fn is_ok(&self) -> bool {
        *self == MpcStatus::Solved
    }

    fn from_clarabel(s: SolverStatus) -> Self {
        match s {
            SolverStatus::Solved | SolverStatus::AlmostSolved => MpcStatus::Solved,
            SolverStatus::MaxIterations | SolverStatus::MaxTime => MpcStatus::MaxIterations,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                MpcStatus::Infeasible
            }
            _ => MpcStatus::Failed,
        }
    }
}

/// Counters of one episode's solves.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MpcStats {
    /// QPs solved (attempted).
    pub solves: u64,
    /// Of them, how many fell back (status not `Solved`).
    pub fallbacks: u64,
    /// Clarabel iterations, summed over the solves.
    pub iterations: u64,
    /// Iterations of the last solve.
    pub last_iterations: u32,
    /// Status of the last solve.
    pub last_status: MpcStatus,
}

/// A linear, discrete-time tracking problem: `z_{k+1} = Ad z_k + Bd v_k + cd`, outputs the
/// first `n_y` entries of `z`; what [`plan`] solves.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearProblem {
    /// State transition over one prediction step (`n_z x n_z`).
    pub ad: DMatrix<f64>,
    /// Input matrix over one step (`n_z x n_u`).
    pub bd: DMatrix<f64>,
    /// Affine term over one step (`n_z`).
    pub cd: DVector<f64>,
    /// State now.
    pub z0: DVector<f64>,
    /// Output references `r_1 .. r_N` (`n_y` each).
    pub refs: Vec<DVector<f64>>,
    /// Output weight (diagonal, `n_y`), steps `1 .. N-1`; step `N` is `q * terminal_weight`.
    pub q: DVector<f64>,
    /// Terminal multiplier of `q`.
    pub terminal_weight: f64,
    /// Input weight (diagonal, `n_u`) on `v - v_trim`, every step.
    pub r: DVector<f64>,
    /// Input-change weight (diagonal, `n_u`) between moves (the first against `v_prev`).
    pub r_rate: DVector<f64>,
    /// Trim input.
    pub v_trim: DVector<f64>,
    /// The input sent last.
    pub v_prev: DVector<f64>,
    /// Bounds per input (`-inf` / `inf`: none).
    pub lower: DVector<f64>,
    /// Upper bounds per input.
    pub upper: DVector<f64>,
    /// Free moves `N_c`.
    pub moves: usize,
    /// Clarabel's iteration limit.
    pub max_iter: u32,
}

/// The solution of a [`LinearProblem`].
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The moves, `moves x n_u` (move `j` is row `j`).
    pub moves: DMatrix<f64>,
    /// How the solve ended.
    pub status: MpcStatus,
    /// Clarabel's iterations.
    pub iterations: u32,
}

/// Which move is applied over prediction step `k` (of `n`) with `m` moves.
pub fn move_of_step(k: usize, n: usize, m: usize) -> usize {
    (k * m) / n
}

/// Condenses and solves a [`LinearProblem`] over `refs.len()` steps with Clarabel. Never
/// panics: a bad status is returned in [`Plan::status`] (the moves are then whatever the
/// solver left, possibly non-finite).
pub fn plan(p: &LinearProblem) -> Plan {
    let (h, g) = condense(p);
    let m = p.moves.clamp(1, p.refs.len().max(1));
    solve_box_qp(&h, &g, p, m, p.bd.ncols())
}

/// The condensed cost: the problem's cost is `V' H V + 2 g' V + const` in the stacked
/// moves `V` (move `j`, input `c` at `j n_u + c`).
pub fn condense(p: &LinearProblem) -> (DMatrix<f64>, DVector<f64>) {
    let n_steps = p.refs.len();
    let n_u = p.bd.ncols();
    let n_z = p.ad.nrows();
    let n_y = p.q.len();
    let m = p.moves.clamp(1, n_steps.max(1));
    let n_v = n_u * m;
    // x_k = x_free_k + S_k V, S_k of size n_z x n_v.
    let mut h = DMatrix::<f64>::zeros(n_v, n_v);
    let mut g = DVector::<f64>::zeros(n_v);
    let mut s = DMatrix::<f64>::zeros(n_z, n_v);
    let mut x_free = p.z0.clone();
    for k in 0..n_steps {
        let j = move_of_step(k, n_steps, m);
        s = &p.ad * &s;
        for c in 0..n_u {
            for r in 0..n_z {
                s[(r, j * n_u + c)] += p.bd[(r, c)];
            }
        }
        x_free = &p.ad * &x_free + &p.cd;
        let w = if k + 1 == n_steps {
            p.terminal_weight
        } else {
            1.0
        };
        // sqrt(Q) S_k and sqrt(Q) (x_free - r): the Gram product keeps H symmetric.
        let mut ws = DMatrix::<f64>::zeros(n_y, n_v);
        let mut we = DVector::<f64>::zeros(n_y);
        for r in 0..n_y {
            let sq = (p.q[r] * w).sqrt();
            for c in 0..n_v {
                ws[(r, c)] = sq * s[(r, c)];
            }
            we[r] = sq * (x_free[r] - p.refs[k][r]);
        }
        h += ws.transpose() * &ws;
        g += ws.transpose() * we;
    }
    // Input weights: move j is held over `len_j` steps.
    for j in 0..m {
        let len = (0..n_steps)
            .filter(|&k| move_of_step(k, n_steps, m) == j)
            .count() as f64;
        for c in 0..n_u {
            let i = j * n_u + c;
            h[(i, i)] += len * p.r[c];
            g[i] -= len * p.r[c] * p.v_trim[c];
            // (V_j - V_{j-1})' Rd (V_j - V_{j-1})
            h[(i, i)] += p.r_rate[c];
            if j == 0 {
                g[i] -= p.r_rate[c] * p.v_prev[c];
            } else {
                let i0 = (j - 1) * n_u + c;
                h[(i0, i0)] += p.r_rate[c];
                h[(i, i0)] -= p.r_rate[c];
                h[(i0, i)] -= p.r_rate[c];
            }
        }
    }
    (h, g)
}

/// `min V' H V / 2 + g' V` (the cost above is `V' H V + 2 g' V`) subject to the per-input
/// bounds on every move, by Clarabel (sparse upper triangle of `H`, `[I; -I] V <= [u; -l]`
/// for the finite bounds).
fn solve_box_qp(
    h: &DMatrix<f64>,
    g: &DVector<f64>,
    p: &LinearProblem,
    m: usize,
    n_u: usize,
) -> Plan {
    let n_v = h.nrows();
    let mut colptr = Vec::with_capacity(n_v + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for c in 0..n_v {
        for r in 0..=c {
            let v = 2.0 * h[(r, c)];
            if v != 0.0 {
                rowval.push(r);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    let p_mat = CscMatrix::new(n_v, n_v, colptr, rowval, nzval);
    let q: Vec<f64> = g.iter().map(|x| 2.0 * x).collect();
    // One row per finite bound; column i has its upper and lower rows.
    let mut rows: Vec<(usize, f64, f64)> = Vec::new(); // (variable, sign, rhs)
    for j in 0..m {
        for c in 0..n_u {
            let i = j * n_u + c;
            if p.upper[c].is_finite() {
                rows.push((i, 1.0, p.upper[c]));
            }
            if p.lower[c].is_finite() {
                rows.push((i, -1.0, -p.lower[c]));
            }
        }
    }
    let n_rows = rows.len();
    let mut a_col = vec![Vec::new(); n_v];
    for (row, &(i, sign, _)) in rows.iter().enumerate() {
        a_col[i].push((row, sign));
    }
    let mut colptr = vec![0];
    let (mut rowval, mut nzval) = (Vec::new(), Vec::new());
    for col in &a_col {
        for &(row, v) in col {
            rowval.push(row);
            nzval.push(v);
        }
        colptr.push(rowval.len());
    }
    let a_mat = CscMatrix::new(n_rows, n_v, colptr, rowval, nzval);
    let b: Vec<f64> = rows.iter().map(|r| r.2).collect();
    let cones = if n_rows > 0 {
        vec![SupportedConeT::NonnegativeConeT(n_rows)]
    } else {
        Vec::new()
    };
    let failed = |status| Plan {
        moves: DMatrix::from_element(m, n_u, f64::NAN),
        status,
        iterations: 0,
    };
    let Ok(settings) = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(p.max_iter)
        .direct_solve_method("qdldl".to_string())
        .build()
    else {
        return failed(MpcStatus::Failed);
    };
    let Ok(mut solver) = DefaultSolver::new(&p_mat, &q, &a_mat, &b, &cones, settings) else {
        return failed(MpcStatus::Failed);
    };
    solver.solve();
    let sol = &solver.solution;
    let mut status = MpcStatus::from_clarabel(sol.status);
    if status.is_ok() && !sol.x.iter().all(|x| x.is_finite()) {
        status = MpcStatus::Failed;
    }
    Plan {
        moves: DMatrix::from_fn(m, n_u, |j, c| sol.x[j * n_u + c]),
        status,
        iterations: sol.iterations,
    }
}

/// What the law knows of the vehicle: the nominal bodies, the actuation, the reference it
/// previews, the control period and the latency.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MpcModel {
    /// The nominal bodies (the controller's model).
    pub body: BodyParams,
    /// The actuation (rotor geometry, limits, time constants).
    pub actuation: ActuationConfig,
    /// The desired trajectory, previewed over the horizon.
    pub reference: ReferenceConfig,
    /// Control period `h`, s.
    pub control_period: f64,
    /// The measurement latency in control periods.
    pub latency: usize,
}

/// The MPC's command of one update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MpcCommand {
    /// Rotor thrust commands, N (the first `n_rotors`; empty on `ideal`).
    pub thrust: [f64; MAX_ROTORS],
    /// Number of rotors.
    pub n_rotors: usize,
    /// Servo torque commands, N m.
    pub servo: [f64; 2],
    /// The generalised force of the commands at the measured coordinates, N / N m (on
    /// `ideal`, the command itself).
    pub tau: Vec8,
    /// Whether a constraint is active (a command at its limit, within 1e-6 of the range).
    pub at_limit: bool,
}

/// The linearised, discretised model of one solve.
#[derive(Debug, Clone)]
struct Discrete {
    /// Over one control period.
    ad_h: DMatrix<f64>,
    bd_h: DMatrix<f64>,
    cd_h: DVector<f64>,
    /// Over one prediction step.
    ad: DMatrix<f64>,
    bd: DMatrix<f64>,
    cd: DVector<f64>,
    /// Continuous acceleration rows at the linearisation point (for `accel`).
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    c: DVector<f64>,
}

/// The constrained MPC of one episode.
#[derive(Debug, Clone)]
pub struct Mpc {
    cfg: MpcConfig,
    model: MpcModel,
    plant: Plant,
    rotors: RotorSet,
    alloc: Option<Allocator>,
    /// Commands: `n_rotors` thrusts then 2 servo torques, or 8 generalised forces.
    n_u: usize,
    /// Time constant per input, s (0: no lag state).
    t_const: [f64; MAX_INPUTS],
    /// Exact per-period decay `exp(-h / T)` per input.
    decay: [f64; MAX_INPUTS],
    /// Indices of the lagged inputs, in state order.
    lagged: Vec<usize>,
    lower: [f64; MAX_INPUTS],
    upper: [f64; MAX_INPUTS],
    periods_per_step: usize,
    // --- episode state ---
    /// The command held now.
    v: [f64; MAX_INPUTS],
    /// Modelled actuator output per input now (the lag states; equal to `v` when unlagged).
    lag: [f64; MAX_INPUTS],
    /// Last `latency` updates: (command sent, lag state at that update), oldest at `head`.
    ring: Vec<([f64; MAX_INPUTS], [f64; MAX_INPUTS])>,
    head: usize,
    started: bool,
    /// Control updates since the last solve.
    since_solve: usize,
    /// The last good plan and the updates since it was made.
    plan: Option<DMatrix<f64>>,
    plan_age: usize,
    stats: MpcStats,
    /// The state of the last update, predicted over the latency (`[xi, xi_dot]`).
    predicted: (Vec8, Vec8),
}

/// Equal settings and model (the episode's state, plans and counters are not compared: the
/// law is compared as a configuration, as the other laws' gains are).
impl PartialEq for Mpc {
    fn eq(&self, other: &Self) -> bool {
        self.cfg == other.cfg && self.model == other.model
    }
}

impl Mpc {
    /// The law of `cfg` (validated) for `model` (from a validated scenario).
    pub fn new(cfg: &MpcConfig, model: &MpcModel) -> Self {
        let act = &model.actuation;
        let rotors = RotorSet::from_config(act);
        let alloc = Allocator::new(&rotors);
        let h = model.control_period;
        let n_r = rotors.len();
        let ideal = act.model == ActuationModel::Ideal;
        let n_u = if ideal { 8 } else { n_r + 2 };
        let mut t_const = [0.0; MAX_INPUTS];
        let mut lower = [f64::NEG_INFINITY; MAX_INPUTS];
        let mut upper = [f64::INFINITY; MAX_INPUTS];
        if !ideal {
            for i in 0..n_r {
                t_const[i] = act.motor_time_constant_s;
                (lower[i], upper[i]) = (0.0, act.thrust_max_n);
            }
            for i in n_r..n_u {
                t_const[i] = act.servo_time_constant_s;
                (lower[i], upper[i]) = (-act.servo_torque_max_nm, act.servo_torque_max_nm);
            }
        }
        let decay = std::array::from_fn(|i| {
            if t_const[i] > 0.0 {
                (-h / t_const[i]).exp()
            } else {
                0.0
            }
        });
        let lagged = (0..n_u).filter(|&i| t_const[i] > 0.0).collect();
        let latency = if cfg.predict_latency {
            model.latency
        } else {
            0
        };
        Mpc {
            cfg: *cfg,
            model: *model,
            plant: Plant::new(model.body),
            rotors,
            alloc,
            n_u,
            t_const,
            decay,
            lagged,
            lower,
            upper,
            periods_per_step: cfg.periods_per_step(h),

            v: [0.0; MAX_INPUTS],
            lag: [0.0; MAX_INPUTS],
            ring: vec![([0.0; MAX_INPUTS], [0.0; MAX_INPUTS]); latency],
            head: 0,
            started: false,
            since_solve: 0,
            plan: None,
            plan_age: 0,
            stats: MpcStats::default(),
            predicted: (Vec8::zeros(), Vec8::zeros()),
        }
    }

    /// `(xi, xi_dot)` of the last update: the measurement predicted over the latency.
    pub fn predicted(&self) -> (Vec8, Vec8) {
        self.predicted
    }

    /// The solve counters of this episode.
    pub fn stats(&self) -> MpcStats {
        self.stats
    }

    /// Number of commands (rotors + 2 servos, or 8 when ideal).
    pub fn n_inputs(&self) -> usize {
        self.n_u
    }

    /// Number of state entries: 16 plus one per lagged input.
    pub fn n_states(&self) -> usize {
        16 + self.lagged.len()
    }

    /// Control periods per prediction step.
    pub fn periods_per_step(&self) -> usize {
        self.periods_per_step
    }

    /// The generalised force of inputs `u` (the actuators' outputs) at coordinates `xi`.
    pub fn input_force(&self, xi: &Vec8, u: &[f64]) -> Vec8 {
        if self.model.actuation.model == ActuationModel::Ideal {
            return Vec8::from_fn(|k, _| u[k]);
        }
        let n = self.rotors.len();
        let (f_b, tau_b) = self.rotors.wrench(&u[..n]);
        let mut tau = generalized_from_body_wrench(&f_b, &tau_b, xi);
        tau[6] = u[n];
        tau[7] = u[n + 1];
        tau
    }

    /// The model's acceleration `M^-1 (F(xi) u + d_hat - h - G)` (`None` if `M` does not
    /// factor).
    pub fn acceleration(&self, xi: &Vec8, xi_dot: &Vec8, u: &[f64], d_hat: &Vec8) -> Option<Vec8> {
        let d = self.plant.dynamics(xi, xi_dot);
        let f = MassFactor::new(&d.m)?;
        Some(f.solve(&(self.input_force(xi, u) + d_hat - d.h - d.g)))
    }

    /// The continuous linearisation `z' = A z + B v + c` about `(xi, xi_dot)` with the
    /// actuators' outputs `u` (lag states for the lagged inputs; the unlagged entries are
    /// ignored): `z = [xi, xi_dot, lag states]`. `None` if `M` does not factor there.
    pub fn linearise(
        &self,
        xi: &Vec8,
        xi_dot: &Vec8,
        u: &[f64],
        d_hat: &Vec8,
    ) -> Option<(DMatrix<f64>, DMatrix<f64>, DVector<f64>)> {
        let n_z = self.n_states();
        let n_u = self.n_u;
        let mut u0 = [0.0; MAX_INPUTS];
        for &i in &self.lagged {
            u0[i] = u[i];
        }
        let mut a = DMatrix::<f64>::zeros(n_z, n_z);
        let mut b = DMatrix::<f64>::zeros(n_z, n_u);
        for k in 0..8 {
            a[(k, 8 + k)] = 1.0;
        }
        let a0 = self.acceleration(xi, xi_dot, &u0[..n_u], d_hat)?;
        for col in 0..16 {
            let (mut xp, mut vp) = (*xi, *xi_dot);
            let (mut xm, mut vm) = (*xi, *xi_dot);
            let base = if col < 8 { xi[col] } else { xi_dot[col - 8] };
            // Central differences: error O(eps^2), rounding O(1e-16 / eps).
            let eps = 1e-6 * (1.0 + base.abs());
            if col < 8 {
                xp[col] += eps;
                xm[col] -= eps;
            } else {
                vp[col - 8] += eps;
                vm[col - 8] -= eps;
            }
            let ap = self.acceleration(&xp, &vp, &u0[..n_u], d_hat)?;
            let am = self.acceleration(&xm, &vm, &u0[..n_u], d_hat)?;
            for r in 0..8 {
                a[(8 + r, col)] = (ap[r] - am[r]) / (2.0 * eps);
            }
        }
        // Inputs enter linearly: M^-1 times the force per unit input, exact.
        let dy = self.plant.dynamics(xi, xi_dot);
        let fac = MassFactor::new(&dy.m)?;
        let mut lag_row = 16;
        for i in 0..n_u {
            let mut e = [0.0; MAX_INPUTS];
            e[i] = 1.0;
            let col = fac.solve(&self.input_force(xi, &e[..n_u]));
            if self.t_const[i] > 0.0 {
                for r in 0..8 {
                    a[(8 + r, lag_row)] = col[r];
                }
                a[(lag_row, lag_row)] = -1.0 / self.t_const[i];
                b[(lag_row, i)] = 1.0 / self.t_const[i];
                lag_row += 1;
            } else {
                for r in 0..8 {
                    b[(8 + r, i)] = col[r];
                }
            }
        }
        let z0 = self.state_vector(xi, xi_dot, u);
        let mut f0 = DVector::<f64>::zeros(n_z);
        for k in 0..8 {
            f0[k] = xi_dot[k];
            f0[8 + k] = a0[k];
        }
        for (l, &i) in self.lagged.iter().enumerate() {
            f0[16 + l] = -u[i] / self.t_const[i];
        }
        // f(z0, v = 0) = A z0 + c.
        let c = f0 - &a * z0;
        Some((a, b, c))
    }

    /// `z = [xi, xi_dot, lag states]`.
    pub fn state_vector(&self, xi: &Vec8, xi_dot: &Vec8, u: &[f64]) -> DVector<f64> {
        let mut z = DVector::<f64>::zeros(self.n_states());
        for k in 0..8 {
            z[k] = xi[k];
            z[8 + k] = xi_dot[k];
        }
        for (l, &i) in self.lagged.iter().enumerate() {
            z[16 + l] = u[i];
        }
        z
    }

    /// Exact zero-order-hold discretisation over `periods` control periods:
    /// `(Ad, Bd, cd)` from `exp([[A, B, c], [0, 0, 0]] h)` raised to `periods`.
    pub fn discretise(
        &self,
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        c: &DVector<f64>,
        periods: usize,
    ) -> (DMatrix<f64>, DMatrix<f64>, DVector<f64>) {
        let e = self.augmented_exp(a, b, c);
        split(&matrix_power(&e, periods), a.nrows(), b.ncols())
    }

    fn augmented_exp(&self, a: &DMatrix<f64>, b: &DMatrix<f64>, c: &DVector<f64>) -> DMatrix<f64> {
        let (n_z, n_u) = (a.nrows(), b.ncols());
        let n = n_z + n_u + 1;
        let h = self.model.control_period;
        let mut m = DMatrix::<f64>::zeros(n, n);
        m.view_mut((0, 0), (n_z, n_z)).copy_from(&(a * h));
        m.view_mut((0, n_z), (n_z, n_u)).copy_from(&(b * h));
        m.view_mut((0, n_z + n_u), (n_z, 1)).copy_from(&(c * h));
        // nalgebra's `exp` squares about `log2 |m|` times, and its norm estimates overflow
        // to an endless loop for a non-finite or huge `m` (a diverged state: a sound
        // linearisation over one period is of order 1). The NaN result makes `discrete` fall
        // back instead.
        if !m.iter().all(|x| x.is_finite()) || m.amax() > MAX_EXP_NORM {
            return DMatrix::from_element(n, n, f64::NAN);
        }
        m.exp()
    }

    fn discrete(&self, xi: &Vec8, xi_dot: &Vec8, d_hat: &Vec8) -> Option<Discrete> {
        let (a, b, c) = self.linearise(xi, xi_dot, &self.lag_at_measurement(), d_hat)?;
        let e = self.augmented_exp(&a, &b, &c);
        let (n_z, n_u) = (a.nrows(), b.ncols());
        let (ad_h, bd_h, cd_h) = split(&e, n_z, n_u);
        let (ad, bd, cd) = split(&matrix_power(&e, self.periods_per_step), n_z, n_u);
        let ok = ad
            .iter()
            .chain(bd.iter())
            .chain(cd.iter())
            .all(|x| x.is_finite());
        ok.then_some(Discrete {
            ad_h,
            bd_h,
            cd_h,
            ad,
            bd,
            cd,
            a,
            b,
            c,
        })
    }

    /// The lag states at the measurement's time (the oldest ring entry, or now).
    fn lag_at_measurement(&self) -> [f64; MAX_INPUTS] {
        if self.ring.is_empty() {
            self.lag
        } else {
            self.ring[self.head].1
        }
    }

    /// The trim: the unconstrained allocation of `h + G - d_hat` at `xi`, clamped.
    fn trim(&self, xi: &Vec8, xi_dot: &Vec8, d_hat: &Vec8) -> [f64; MAX_INPUTS] {
        let d = self.plant.dynamics(xi, xi_dot);
        let tau = d.h + d.g - d_hat;
        let mut v = [0.0; MAX_INPUTS];
        match &self.alloc {
            None => v[..8].copy_from_slice(tau.as_slice()),
            Some(al) => {
                let (f_b, tau_b) = body_wrench_from_generalized(&tau, xi);
                let n = self.rotors.len();
                v[..n].copy_from_slice(&al.solve(&f_b, &tau_b)[..n]);
                (v[n], v[n + 1]) = (tau[6], tau[7]);
            }
        }
        let n_u = self.n_u;
        for ((x, lo), hi) in v[..n_u].iter_mut().zip(&self.lower).zip(&self.upper) {
            *x = if x.is_finite() {
                x.clamp(*lo, *hi)
            } else {
                0.0
            };
        }
        v
    }

    fn weights(&self) -> (DVector<f64>, DVector<f64>) {
        let n_u = self.n_u;
        let ideal = self.alloc.is_none();
        let c = &self.cfg;
        let r = DVector::from_fn(n_u, |i, _| {
            let servo = if ideal { i >= 6 } else { i >= n_u - 2 };
            if servo {
                c.r_servo
            } else {
                c.r_thrust
            }
        });
        let rr = DVector::from_fn(n_u, |i, _| {
            let servo = if ideal { i >= 6 } else { i >= n_u - 2 };
            if servo {
                c.r_rate_servo
            } else {
                c.r_rate_thrust
            }
        });
        (r, rr)
    }

    /// Solves at the predicted state `z` and sets the command (the first move, or the
    /// fallback).
    fn solve(&mut self, i: &LawInput, z: &DVector<f64>, dsc: &Discrete, trim: &[f64; MAX_INPUTS]) {
        let t = i.t;
        let (ks, kd) = (i.overrides.stiffness_scale, i.overrides.damping_scale);
        let n_u = self.n_u;
        let step = self.periods_per_step as f64 * self.model.control_period;
        let refs = (1..=self.cfg.horizon)
            .map(|k| {
                let r = self.model.reference.eval(t + k as f64 * step);
                DVector::from_fn(16, |i, _| if i < 8 { r.xi[i] } else { r.xi_dot[i - 8] })
            })
            .collect();
        let (r, r_rate) = self.weights();
        let q = DVector::from_fn(16, |i, _| {
            if i < 8 {
                self.cfg.q_xi[i] * ks
            } else {
                self.cfg.q_xi_dot[i - 8] * kd
            }
        });
        let problem = LinearProblem {
            ad: dsc.ad.clone(),
            bd: dsc.bd.clone(),
            cd: dsc.cd.clone(),
            z0: z.clone(),
            refs,
            q,
            terminal_weight: self.cfg.terminal_weight,
            r,
            r_rate,
            v_trim: DVector::from_column_slice(&trim[..n_u]),
            v_prev: DVector::from_column_slice(&self.v[..n_u]),
            lower: DVector::from_column_slice(&self.lower[..n_u]),
            upper: DVector::from_column_slice(&self.upper[..n_u]),
            moves: self.cfg.moves,
            max_iter: self.cfg.max_iter,
        };
        let sol = plan(&problem);
        self.stats.solves += 1;
        self.stats.iterations += u64::from(sol.iterations);
        self.stats.last_iterations = sol.iterations;
        self.stats.last_status = sol.status;
        if sol.status.is_ok() {
            for i in 0..n_u {
                self.v[i] = sol.moves[(0, i)].clamp(self.lower[i], self.upper[i]);
            }
            self.plan = Some(sol.moves);
            self.plan_age = 0;
        } else {
            self.stats.fallbacks += 1;
            self.fallback(trim);
        }
    }

    /// The previous plan's move for now if it covers it, else the clamped trim.
    fn fallback(&mut self, trim: &[f64; MAX_INPUTS]) {
        let n = self.cfg.horizon;
        let step = self.plan_age / self.periods_per_step;
        match &self.plan {
            Some(p) if step < n => {
                let j = move_of_step(step, n, p.nrows());
                for i in 0..self.n_u {
                    self.v[i] = p[(j, i)].clamp(self.lower[i], self.upper[i]);
                }
            }
            _ => self.v[..self.n_u].copy_from_slice(&trim[..self.n_u]),
        }
    }

    /// Advances the modelled lag states over one control period under the command `v`.
    fn advance_lags(&mut self) {
        for i in 0..self.n_u {
            self.lag[i] = if self.t_const[i] > 0.0 {
                self.v[i] + (self.lag[i] - self.v[i]) * self.decay[i]
            } else {
                self.v[i]
            };
        }
    }
}

fn split(e: &DMatrix<f64>, n_z: usize, n_u: usize) -> (DMatrix<f64>, DMatrix<f64>, DVector<f64>) {
    (
        e.view((0, 0), (n_z, n_z)).into_owned(),
        e.view((0, n_z), (n_z, n_u)).into_owned(),
        e.view((0, n_z + n_u), (n_z, 1)).column(0).into_owned(),
    )
}

/// The largest entry of `[A, B, c] h` the discretisation exponentiates (module docs of
/// `augmented_exp`): 1e6, far beyond any flying state's (of order 1), far below where
/// nalgebra's norm estimates of its powers overflow.
const MAX_EXP_NORM: f64 = 1e6;

/// `e^k` by repeated squaring.
fn matrix_power(e: &DMatrix<f64>, mut k: usize) -> DMatrix<f64> {
    let mut out = DMatrix::<f64>::identity(e.nrows(), e.ncols());
    let mut base = e.clone();
    while k > 0 {
        if k & 1 == 1 {
            out = &out * &base;
        }
        k >>= 1;
        if k > 0 {
            base = &base * &base;
        }
    }
    out
}

impl ControlLaw for Mpc {
    fn command(&mut self, i: &LawInput) -> LawOutput {
        let n_u = self.n_u;
        let d_hat = *i.d_hat_prev;
        if !self.started {
            // The actuator starts at the first command: model the lags as already there.
            let trim = self.trim(i.xi, i.xi_dot, &d_hat);
            self.v = trim;
            self.lag = trim;
            let entry = (self.v, self.lag);
            self.ring.iter_mut().for_each(|e| *e = entry);
        }
        let dsc = self.discrete(i.xi, i.xi_dot, &d_hat);
        // The state now: the measurement propagated over the latency with the commands sent.
        let mut z = self.state_vector(i.xi, i.xi_dot, &self.lag_at_measurement());
        if let Some(d) = &dsc {
            let n = self.ring.len();
            for j in 0..n {
                let v = &self.ring[(self.head + j) % n].0;
                z = &d.ad_h * z + &d.bd_h * DVector::from_column_slice(&v[..n_u]) + &d.cd_h;
            }
        }
        let xi = Vec8::from_fn(|k, _| z[k]);
        let xi_dot = Vec8::from_fn(|k, _| z[8 + k]);
        self.predicted = (xi, xi_dot);
        let trim = self.trim(&xi, &xi_dot, &d_hat);
        let due = !self.started || self.since_solve >= self.periods_per_step;
        if due {
            self.since_solve = 0;
            match &dsc {
                Some(d) => {
                    // The modelled lag states now, exactly (the prediction agrees to rounding).
                    for (l, &k) in self.lagged.iter().enumerate() {
                        z[16 + l] = self.lag[k];
                    }
                    self.solve(i, &z, d, &trim);
                }
                None => {
                    self.stats.solves += 1;
                    self.stats.fallbacks += 1;
                    self.stats.last_status = MpcStatus::Failed;
                    self.fallback(&trim);
                }
            }
        }
        if !self.started {
            self.lag = self.v;
            self.started = true;
        }
        self.since_solve += 1;
        self.plan_age += 1;
        // Record what is sent now with the lag state it starts from, then advance the lags.
        if !self.ring.is_empty() {
            self.ring[self.head] = (self.v, self.lag);
            self.head = (self.head + 1) % self.ring.len();
        }
        self.advance_lags();

        let tau = self.input_force(i.xi, &self.v[..n_u]);
        let accel = match &dsc {
            Some(d) => {
                let v = DVector::from_column_slice(&self.v[..n_u]);
                let zd = &d.a * &z + &d.b * v + &d.c;
                Vec8::from_fn(|k, _| zd[8 + k])
            }
            None => Vec8::from_element(f64::NAN),
        };
        let r = i.reference;
        let eps1 = r.xi - xi;
        let eps2 = r.xi_dot - xi_dot;
        let lam = &self.cfg.estimator_lambda;
        let delta = Vec8::from_fn(|k, _| eps2[k] + lam[k] * eps1[k]);
        let tol = 1e-6;
        let at_limit = (0..n_u).any(|k| {
            self.v[k] <= self.lower[k] + tol * (1.0 + self.lower[k].abs())
                || self.v[k] >= self.upper[k] - tol * (1.0 + self.upper[k].abs())
        });
        let n_rotors = if self.alloc.is_some() {
            self.rotors.len()
        } else {
            0
        };
        let mut thrust = [0.0; MAX_ROTORS];
        thrust[..n_rotors].copy_from_slice(&self.v[..n_rotors]);
        let servo = if n_rotors > 0 {
            [self.v[n_rotors], self.v[n_rotors + 1]]
        } else {
            [self.v[6], self.v[7]]
        };
        LawOutput {
            terms: LawTerms {
                eps1,
                eps2,
                delta,
                xi_term: Vec8::zeros(),
                accel,
            },
            geometric: None,
            mpc: Some(MpcCommand {
                thrust,
                n_rotors,
                servo,
                tau,
                at_limit,
            }),
        }
    }

    fn reset(&mut self) {
        self.v = [0.0; MAX_INPUTS];
        self.lag = [0.0; MAX_INPUTS];
        self.ring
            .iter_mut()
            .for_each(|e| *e = ([0.0; MAX_INPUTS], [0.0; MAX_INPUTS]));
        self.head = 0;
        self.started = false;
        self.since_solve = 0;
        self.plan = None;
        self.plan_age = 0;
        self.stats = MpcStats::default();
    }
}
