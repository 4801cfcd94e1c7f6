//! One simulation: plant, reference, disturbance, estimator and controller stepped together
//! (docs/model.md §3 for the sampling order).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::actuation::{vectoring, Actuator, AttitudeCommand, RotorFault, Vectoring, MAX_ROTORS};
use crate::controller::{
    computed_torque, AnyLaw, ControlLaw, DirectCommand, Law, LawInput, LawOutput, LawTerms,
    MpcCommand, MpcModel, MpcStats, Overrides,
};
use crate::disturbance::{EvalCache, ExternalDisturbance, PayloadStep, SineGrid};
use crate::error::{ConfigError, Loc, Termination};
use crate::estimator::{AnyEstimator, Estimator, EstimatorInput, EstimatorKind, OutputFilter};
use crate::metrics::{Metrics, MetricsAccumulator, Sample};
use crate::plant::{cholesky_in_place, cholesky_solve, Dynamics, MassFactor, Plant, Pose, State};
use crate::reference::RefSample;
use crate::scenario::{Scenario, ValidScenario};
use crate::sensing::{Sensor, SensorNoise};
use crate::types::{Vec3, Vec8};

/// RNG stream of the initial-state offsets (the disturbance families use their own streams).
const INITIAL_STREAM: u64 = 1000;

/// What the controller computed and applied at one control update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlRecord {
    /// Time of the update, s.
    pub t: f64,
    /// True state of the plant at `t`.
    pub state: State,
    /// What the controller saw at `t`: the state, delayed, biased and noisy as configured.
    pub measured: State,
    /// Reference at `t`.
    pub reference: RefSample,
    /// Errors and E14/E17 terms from the *measured* state.
    pub terms: LawTerms,
    /// True lumped disturbance at `t` (external plus model mismatch, plus, with non-ideal
    /// actuation, `tau_applied - tau`), N / N m. (The oracle estimator does not see the
    /// actuation part: it is known only after the command.)
    pub d: Vec8,
    /// The estimate.
    pub d_hat: Vec8,
    /// The generalised force commanded by the controller (with the ideal actuation, the one
    /// applied, held until the next update). Quadrotor: the vectored command, `T z_b` on
    /// `p` (E16's force is `attitude_command.force`).
    pub tau: Vec8,
    /// The generalised force the actuators applied over the physics step that follows the
    /// update (equal to `tau` with the ideal actuation).
    pub tau_applied: Vec8,
    /// Whether the actuators saturated on this command (always false when ideal).
    pub saturated: bool,
    /// Rules in the estimator's base.
    pub rule_count: usize,
    /// Quadrotor: the attitude its law tracked instead of the reference's roll and pitch,
    /// and the thrust-vectoring command of this update (`None` otherwise).
    pub attitude_command: Option<AttitudeCommand>,
}

/// One episode of the aerial manipulator under the configured control law.
#[derive(Debug, Clone)]
pub struct Sim {
    scenario: Scenario,
    seed: u64,
    /// The controller's model (the scenario's nominal bodies; never perturbed).
    nominal: Plant,
    /// The true plant (the nominal bodies perturbed by the mismatch, with the payload once
    /// attached).
    plant: Plant,
    mismatch: bool,
    dist: ExternalDisturbance,
    /// The last `d_ext` evaluated without the sines (exact memo, see
    /// `ExternalDisturbance::eval_with_sines`).
    d_cache: EvalCache,
    /// The multi-sine sum on the physics-step grid, at `step`.
    sines: SineGrid,
    /// White measurement noise (`sensing.noise`); `None` without noise.
    sensor_noise: Option<SensorNoise>,
    /// Latency and bias (`sensing.latency_s`, `sensing.bias_xi`, `sensing.bias_xi_dot`); `None` for the ideal sensor.
    sensor: Option<Sensor>,
    /// Rotors, motors and servos; `None` for the ideal actuation.
    actuator: Option<Actuator>,
    /// Quadrotor thrust vectoring for the laws that command a full generalised force
    /// (`paper`, `pd`); `None` otherwise.
    vectoring: Option<Vectoring>,
    /// The actuator already advanced over the coming physics step (at the control update).
    actuator_advanced: bool,
    /// The episode's payload step and degraded rotor (drawn at reset), if configured.
    payload: Option<PayloadStep>,
    rotor_fault: Option<RotorFault>,
    /// Physics-step indices at which they take effect (`u64::MAX`: never or done).
    payload_step: u64,
    fault_step: u64,
    estimator: AnyEstimator,
    /// The low-pass between the estimator and the law (`estimator.output_tau_s`).
    d_hat_filter: OutputFilter,
    /// The control law.
    law: AnyLaw,
    state: State,
    step: u64,
    n_steps: u64,
    terminated: Option<Termination>,
    acc: MetricsAccumulator,
    last: Option<ControlRecord>,
    /// Plant acceleration at the last control update, reusable as RK4's first stage when
    /// the controller sees the true state with the true model.
    k1: Option<Vec8>,
}

/// The law `cfg` selects, built for `scenario`'s vehicle, sensing and reference (`actuator`:
/// the scenario's, `None` when ideal).
pub(crate) fn law_for(
    scenario: &Scenario,
    cfg: &crate::controller::ControllerConfig,
    actuator: Option<&Actuator>,
) -> AnyLaw {
    let h = scenario.sim.control_period();
    AnyLaw::new(
        cfg,
        actuator.map_or(f64::INFINITY, Actuator::collective_max),
        scenario.actuation.tilt_limit_deg.to_radians(),
        scenario.sensing.delay_updates(h),
        h,
        actuator.map(Actuator::allocation),
        &MpcModel {
            body: scenario.model,
            actuation: scenario.actuation,
            reference: scenario.reference,
            control_period: h,
            latency: scenario.sensing.delay_updates(h),
        },
    )
}

impl Sim {
    /// A validated simulation of `scenario` with its own seed.
    pub fn new(scenario: &Scenario) -> Result<Self, ConfigError> {
        Sim::with_seed(scenario, scenario.seed)
    }

    /// A simulation of `scenario` with the episode seed `seed`: validates it (once), then
    /// [`Sim::from_valid`].
    pub fn with_seed(scenario: &Scenario, seed: u64) -> Result<Self, ConfigError> {
        Ok(Sim::from_valid(&scenario.clone().validated()?, seed))
    }

    /// A simulation of an already validated scenario with the episode seed `seed`; nothing
    /// is checked again, so nothing can fail.
    pub fn from_valid(scenario: &ValidScenario, seed: u64) -> Self {
        let estimator = AnyEstimator::from_valid(&scenario.estimator);
        let nominal = Plant::new(scenario.model);
        let actuator = Actuator::new(&scenario.actuation, scenario.sim.dt);
        let law = law_for(scenario, &scenario.controller, actuator.as_ref());
        let vectoring = match law.law() {
            // The MPC commands the rotors itself; the geometric law its thrust along z_b.
            Law::Geometric | Law::Mpc => None,
            Law::Paper | Law::Pd => {
                Vectoring::from_config(&scenario.actuation, scenario.sim.control_period())
            }
        };
        let mut sim = Sim {
            scenario: (**scenario).clone(),
            seed,
            nominal,
            plant: nominal,
            mismatch: false,
            dist: scenario.disturbance.sample(seed, scenario.sim.duration),
            d_cache: EvalCache::default(),
            sines: SineGrid::default(),
            sensor_noise: None,
            sensor: Sensor::new(&scenario.sensing, scenario.sim.control_period()),
            actuator,
            vectoring,
            actuator_advanced: false,
            payload: None,
            rotor_fault: None,
            payload_step: u64::MAX,
            fault_step: u64::MAX,
            estimator,
            d_hat_filter: OutputFilter::new(
                scenario.estimator.output_tau_s,
                scenario.sim.control_period(),
            ),
            law,
            state: State::default(),
            step: 0,
            n_steps: scenario.sim.n_steps(),
            terminated: None,
            acc: MetricsAccumulator::new(0.0, 0.0, 0.0),
            last: None,
            k1: None,
        };
        sim.reset(seed);
        sim
    }

    /// Starts a new episode with seed `seed`: redraws disturbance, mismatch, sensor noise and
    /// initial offsets, and resets the estimator to its initial rule base.
    pub fn reset(&mut self, seed: u64) {
        let sc = &self.scenario;
        self.seed = seed;
        self.dist = sc.disturbance.sample(seed, sc.sim.duration);
        self.d_cache = EvalCache::default();
        self.sines = self.dist.sine_grid(sc.sim.dt);
        self.sensor_noise = sc.sensing.noise_generator(seed);
        let true_params = match &sc.disturbance.mismatch {
            Some(m) => m.perturb(&sc.model, seed),
            None => sc.model,
        };
        self.plant = Plant::new(true_params);
        self.mismatch = true_params != sc.model;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(INITIAL_STREAM);
        let ini = &sc.initial;
        let mut offset = |w: f64| if w > 0.0 { rng.gen_range(-w..=w) } else { 0.0 };
        let xi = Vec8::from_fn(|k, _| ini.xi[k] + offset(ini.xi_offset[k]));
        let xi_dot = Vec8::from_fn(|k, _| ini.xi_dot[k] + offset(ini.xi_dot_offset[k]));
        self.state = State { xi, xi_dot };
        self.estimator.reset();
        self.d_hat_filter.reset();
        self.law.reset();
        self.step = 0;
        self.terminated = None;
        self.acc = MetricsAccumulator::new(
            sc.controller.t_a,
            sc.sim.convergence_tol,
            sc.sim.dt * sc.sim.control_divisor as f64,
        );
        self.last = None;
        self.k1 = None;
        if let Some(s) = self.sensor.as_mut() {
            s.reset();
        }
        if let Some(a) = self.actuator.as_mut() {
            a.reset();
        }
        if let Some(v) = self.vectoring.as_mut() {
            v.reset();
        }
        self.actuator_advanced = false;
        // Events take effect at the first physics step at or after their time.
        let at = |t: f64| (t / sc.sim.dt - 1e-9).ceil().max(0.0) as u64;
        self.payload = sc.disturbance.payload_step(seed);
        self.payload_step = self.payload.map_or(u64::MAX, |p| at(p.time_s));
        let n_rotors = self.actuator.as_ref().map_or(0, |a| a.rotors().len());
        self.rotor_fault = match sc.actuation.rotor_fault {
            Some(c) if n_rotors > 0 => Some(c.draw(seed, n_rotors)),
            _ => None,
        };
        self.fault_step = self.rotor_fault.map_or(u64::MAX, |f| at(f.time_s));
    }

    /// The episode's payload step (drawn at reset), if `disturbance.payload` is configured.
    pub fn payload(&self) -> Option<PayloadStep> {
        self.payload
    }

    /// The episode's degraded rotor (drawn at reset), if `actuation.rotor_fault` is
    /// configured.
    pub fn rotor_fault(&self) -> Option<RotorFault> {
        self.rotor_fault
    }

    /// Applies the events due at this physics step: the payload attaches to the plant (the
    /// controller's model stays nominal), the faulted rotor degrades.
    fn apply_events(&mut self) {
        if self.step >= self.payload_step {
            self.payload_step = u64::MAX;
            if let Some(p) = self.payload {
                let params = p.attached(&self.plant.params);
                self.plant = Plant::new(params);
                self.mismatch = params != self.scenario.model;
            }
        }
        if self.step >= self.fault_step {
            self.fault_step = u64::MAX;
            if let (Some(f), Some(a)) = (self.rotor_fault, self.actuator.as_mut()) {
                a.degrade(f.rotor, f.efficiency);
            }
        }
    }

    /// The scenario this simulation runs.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The current episode's seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Simulated time, s.
    pub fn t(&self) -> f64 {
        self.step as f64 * self.scenario.sim.dt
    }

    /// Physics steps taken this episode.
    pub fn steps_taken(&self) -> u64 {
        self.step
    }

    /// The plant's true state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// The true (possibly perturbed) plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The external disturbance of this episode.
    pub fn disturbance(&self) -> &ExternalDisturbance {
        &self.dist
    }

    /// The actuator (rotors, motors, servos); `None` with the ideal actuation.
    pub fn actuator(&self) -> Option<&Actuator> {
        self.actuator.as_ref()
    }

    /// Rotor thrusts applied over the last physics step (exact step means of the motor
    /// response), N; empty with the ideal actuation.
    pub fn rotor_thrusts(&self) -> &[f64] {
        self.actuator.as_ref().map_or(&[], |a| a.applied_thrusts())
    }

    /// Rotor thrust commands of the last control update, N; empty with the ideal actuation.
    pub fn rotor_commands(&self) -> &[f64] {
        self.actuator.as_ref().map_or(&[], |a| a.commands())
    }

    /// The generalised force applied over the last physics step (the held `tau` with the
    /// ideal actuation; zero before the first step).
    pub fn tau_applied(&self) -> Vec8 {
        match &self.actuator {
            Some(a) => a.tau_applied(),
            None => self.last.as_ref().map(|r| r.tau).unwrap_or_default(),
        }
    }

    /// Whether the last control update's command saturated the actuators (the rotor
    /// allocation, a servo's torque limit, or the quadrotor's collective thrust or tilt
    /// limit, as [`ControlRecord::saturated`]); false with the ideal actuation.
    pub fn saturated(&self) -> bool {
        self.last.as_ref().is_some_and(|r| r.saturated)
    }

    /// Quadrotor: `[phi_c, theta_c, psi_d]` that the last control update's law tracked (the
    /// filtered thrust-vectoring command; attitude errors can be reported against it).
    /// `None` for the other actuation models and before the first step.
    pub fn commanded_attitude(&self) -> Option<Vec3> {
        self.last
            .as_ref()
            .and_then(|r| r.attitude_command)
            .map(|c| c.attitude)
    }

    /// The control law.
    pub fn law(&self) -> &AnyLaw {
        &self.law
    }

    /// The MPC's solve counters this episode (`None` for the other laws).
    pub fn mpc_stats(&self) -> Option<MpcStats> {
        self.law.mpc_stats()
    }

    /// The estimator.
    pub fn estimator(&self) -> &AnyEstimator {
        &self.estimator
    }

    /// Why the episode ended early, if it did.
    pub fn terminated(&self) -> Option<Termination> {
        self.terminated
    }

    /// True when the episode reached its duration.
    pub fn truncated(&self) -> bool {
        self.terminated.is_none() && self.step >= self.n_steps
    }

    /// True when the episode is over either way.
    pub fn done(&self) -> bool {
        self.terminated.is_some() || self.step >= self.n_steps
    }

    /// The last control update (None before the first step).
    pub fn last_control(&self) -> Option<&ControlRecord> {
        self.last.as_ref()
    }

    /// True tracking errors `(eps1, eps2)` of the current state against the reference now.
    pub fn true_errors(&self) -> (Vec8, Vec8) {
        let r = self.scenario.reference.eval(self.t());
        (r.xi - self.state.xi, r.xi_dot - self.state.xi_dot)
    }

    /// The §7 figures so far.
    pub fn metrics(&self) -> Metrics {
        self.acc.finish(
            self.t(),
            self.estimator.rules_added(),
            self.estimator.rule_count(),
            self.terminated,
        )
    }

    /// Advances up to `n` physics steps with the given overrides; stops early when the
    /// episode ends. Returns the number of steps taken.
    pub fn step(&mut self, n: u64, ov: &Overrides) -> Result<u64, ConfigError> {
        self.step_with(n, ov, |_| {})
    }

    /// As [`Sim::step`], calling `on_control` after every control update.
    pub fn step_with(
        &mut self,
        n: u64,
        ov: &Overrides,
        on_control: impl FnMut(&ControlRecord),
    ) -> Result<u64, ConfigError> {
        ov.validate()?;
        Ok(self.advance(n, ov, on_control))
    }

    /// As [`Sim::step`] without checking `ov`: for overrides valid by construction (the
    /// agent's action maps).
    pub(crate) fn step_unchecked(&mut self, n: u64, ov: &Overrides) -> u64 {
        self.advance(n, ov, |_| {})
    }

    /// Physics steps per episode.
    pub fn n_steps(&self) -> u64 {
        self.n_steps
    }

    fn advance(
        &mut self,
        n: u64,
        ov: &Overrides,
        mut on_control: impl FnMut(&ControlRecord),
    ) -> u64 {
        let mut taken = 0;
        while taken < n && !self.done() {
            if self.step >= self.payload_step.min(self.fault_step) {
                self.apply_events();
            }
            let divisor = self.scenario.sim.control_divisor as u64;
            if self.step.is_multiple_of(divisor) || self.last.is_none() {
                match self.control_update(ov) {
                    Some(rec) => {
                        on_control(&rec);
                        self.last = Some(rec);
                    }
                    None => break,
                }
            }
            self.physics_step();
            taken += 1;
        }
        taken
    }

    fn terminate(&mut self, why: Termination) -> Option<ControlRecord> {
        self.terminated = Some(why);
        None
    }

    /// One control update (docs/model.md §3 order), stage by stage: measure, check the
    /// error bound, command (the law), estimate, form the torque, shape it for the vehicle
    /// (thrust vectoring or thrust along body z), actuate, the true disturbance, record.
    fn control_update(&mut self, ov: &Overrides) -> Option<ControlRecord> {
        let t = self.t();
        let r = self.scenario.reference.eval(t);
        let measured = self.measure();
        let (xi, xi_dot) = (measured.xi, measured.xi_dot);
        // The controller sees the true state: its model evaluations are the plant's.
        let measured_true = self.sensor_noise.is_none() && self.sensor.is_none();
        let eps1_true = r.xi - self.state.xi;
        if let Some(why) = error_bound(&eps1_true, self.scenario.sim.max_abs_error) {
            return self.terminate(why);
        }
        // A direct command skips the thrust vectoring: the law tracks the reference itself.
        let r_law = if ov.direct.is_some() {
            r
        } else {
            self.law_reference(&r, &xi)
        };
        let pose_measured = Pose::new(&xi, &xi_dot);
        let dyn_n = self.nominal.dynamics_at(&pose_measured);
        let out = self.command(t, &r_law, &measured, &dyn_n, ov);
        let terms = out.terms;
        let Some(chol_n) = MassFactor::new(&dyn_n.m) else {
            return self.terminate(Termination::NonFinite);
        };
        let minv_delta = chol_n.solve(&terms.delta);
        // The MPC's commands as a generalised force (d_hat is already in its prediction).
        let tau_mpc = out.mpc.as_ref().map(|c| c.tau + ov.residual);
        let (d_hat, d_ext) = self.estimate(
            t,
            &terms,
            &minv_delta,
            &dyn_n,
            &pose_measured,
            &xi_dot,
            tau_mpc.as_ref(),
            ov,
        );
        let tau = match tau_mpc {
            Some(tau) => tau,
            None => computed_torque(&dyn_n, &terms.accel, &d_hat, &ov.residual),
        };
        if !tau.iter().all(|v| v.is_finite()) || !minv_delta.iter().all(|v| v.is_finite()) {
            return self.terminate(Termination::NonFinite);
        }
        let (tau, tau_app, saturated, attitude_command) = match &ov.direct {
            Some(cmd) => {
                let (tau, tau_app, saturated) = self.actuate_direct(cmd, &xi);
                (tau, tau_app, saturated, None)
            }
            None => {
                let (tau, thrust, attitude_command) =
                    self.shape(&tau, &out, &r, &r_law, &dyn_n, &xi);
                let (tau_app, saturated) =
                    self.actuate(&tau, thrust, out.mpc.as_ref(), &ov.residual, &xi);
                (tau, tau_app, saturated, attitude_command)
            }
        };
        let exact = !self.mismatch && measured_true;
        let Some((d, k1)) = self.true_disturbance(
            &tau,
            &tau_app,
            &d_ext,
            &dyn_n,
            &chol_n,
            &pose_measured,
            exact,
            measured_true,
        ) else {
            return self.terminate(Termination::NonFinite);
        };
        self.k1 = k1;
        self.record_metrics(
            t,
            &eps1_true,
            &attitude_command,
            &d,
            &d_hat,
            &tau,
            saturated,
        );
        Some(ControlRecord {
            t,
            state: self.state,
            measured,
            reference: r,
            terms,
            d,
            d_hat,
            tau,
            tau_applied: tau_app,
            saturated,
            rule_count: self.estimator.rule_count(),
            attitude_command,
        })
    }

    /// Measure: the true state plus white noise, then delayed and biased (`sensing`).
    fn measure(&mut self) -> State {
        let (mut xi, mut xi_dot) = (self.state.xi, self.state.xi_dot);
        if let Some(noise) = self.sensor_noise.as_mut() {
            let (n_xi, n_xi_dot) = noise.sample();
            xi += n_xi;
            xi_dot += n_xi_dot;
        }
        if let Some(sensor) = self.sensor.as_mut() {
            let m = sensor.measure(State { xi, xi_dot });
            (xi, xi_dot) = (m.xi, m.xi_dot);
        }
        State { xi, xi_dot }
    }

    /// The reference the law tracks: on the quadrotor (laws `paper` and `pd`), roll and
    /// pitch follow the filtered thrust-vectoring command of the previous updates instead of
    /// the reference's (actuation::vectoring).
    fn law_reference(&mut self, r: &RefSample, xi: &Vec8) -> RefSample {
        let mut r_law = *r;
        if let Some(v) = self.vectoring.as_mut() {
            let (ph, th) = v.tracked(xi);
            for (k, c) in [(3, ph), (4, th)] {
                (r_law.xi[k], r_law.xi_dot[k], r_law.xi_ddot[k]) = (c[0], c[1], c[2]);
            }
        }
        r_law
    }

    /// Command: the law's errors, adaptation error and commanded acceleration (and the
    /// geometric law's thrust and attitude) from the measured state.
    fn command(
        &mut self,
        t: f64,
        r_law: &RefSample,
        measured: &State,
        dyn_n: &Dynamics,
        ov: &Overrides,
    ) -> LawOutput {
        let d_hat_prev = self.last.as_ref().map_or_else(Vec8::zeros, |r| r.d_hat);
        self.law.command(&LawInput {
            t,
            reference: r_law,
            xi: &measured.xi,
            xi_dot: &measured.xi_dot,
            dynamics: dyn_n,
            overrides: ov,
            d_hat_prev: &d_hat_prev,
            dt: self.scenario.sim.control_period(),
        })
    }

    /// Estimate: `d_hat` from the errors and `M^-1 delta` (the oracle: from the external
    /// disturbance now and, under mismatch, what the nominal model misses for the law's
    /// acceleration; `tau_cmd` is the command when it does not depend on this estimate, the
    /// MPC's; the observer: from the measured `xi_dot`, the nominal model there and the
    /// previous command). Returns `d_hat` and the external disturbance now.
    #[allow(clippy::too_many_arguments)]
    fn estimate(
        &mut self,
        t: f64,
        terms: &LawTerms,
        minv_delta: &Vec8,
        dyn_n: &Dynamics,
        pose_measured: &Pose,
        xi_dot: &Vec8,
        tau_cmd: Option<&Vec8>,
        ov: &Overrides,
    ) -> (Vec8, Vec8) {
        let d_ext = self.dist.eval_with_sines(t, &self.sines, &mut self.d_cache);
        // The oracle knows the lumped disturbance, model mismatch included: with it the law
        // becomes exact feedback linearisation on the true model (see README).
        let oracle = self.estimator.kind() == EstimatorKind::Oracle;
        let d_oracle = if oracle && self.mismatch {
            let dyn_t = self.plant.dynamics_at(pose_measured);
            // A computed-torque law's acceleration is its command, met exactly when `d_hat`
            // is this. The MPC's is its prediction, which holds `d_hat` of the last update:
            // from it the estimate would feed back with gain `(M_n - M_t) M_n^-1`, above 1 on
            // the joints once `hard`'s payload attaches. For a command, the acceleration it
            // gives on the true model instead: the lumped disturbance of that command, exact.
            let a = match tau_cmd.zip(MassFactor::new(&dyn_t.m)) {
                Some((tau, chol_t)) => chol_t.solve(&(tau + d_ext - dyn_t.h - dyn_t.g)),
                None => terms.accel,
            };
            d_ext + (dyn_n.m - dyn_t.m) * a + (dyn_n.h - dyn_t.h) + (dyn_n.g - dyn_t.g)
        } else {
            d_ext
        };
        let sim = &self.scenario.sim;
        let dt = sim.dt * sim.control_divisor as f64;
        // The observer pairs the measured acceleration with what the law sent, not with
        // what the actuators applied: a controller does not know the latter.
        let tau_prev = self.last.as_ref().map(|r| r.tau);
        let d_hat = self.estimator.step(&EstimatorInput {
            eps1: &terms.eps1,
            eps2: &terms.eps2,
            minv_delta,
            gamma_scale: ov.gamma_scale,
            dt,
            d_true: &d_oracle,
            xi_dot,
            dynamics: dyn_n,
            tau_prev: tau_prev.as_ref(),
            delay: self.sensor.as_ref().map_or(0, Sensor::delay_updates),
        });
        (self.d_hat_filter.apply(&d_hat), d_ext)
    }

    /// Shape the law's generalised force for the vehicle. Quadrotor with `paper` or `pd`:
    /// the force on `p` becomes a thrust and an attitude command, and the command sent
    /// carries `T z_b` on `p` (actuation::vectoring). `geometric`, any vehicle: its thrust
    /// along body z, the other rows corrected for that force. Otherwise `tau` unchanged.
    /// Returns the command, the thrust (and whether it saturated) if any, and the attitude
    /// the law tracked.
    fn shape(
        &mut self,
        tau: &Vec8,
        out: &LawOutput,
        r: &RefSample,
        r_law: &RefSample,
        dyn_n: &Dynamics,
        xi: &Vec8,
    ) -> (Vec8, Option<(f64, bool)>, Option<AttitudeCommand>) {
        if let Some(g) = &out.geometric {
            let command = AttitudeCommand {
                attitude: g.attitude,
                rate: Vec3::new(0.0, 0.0, r.xi_dot[5]),
                acceleration: Vec3::new(0.0, 0.0, r.xi_ddot[5]),
                raw: g.attitude,
                force: g.force,
                thrust: g.thrust,
                saturated: g.saturated,
            };
            return (
                vectoring::vectored_command(tau, &dyn_n.m, g.thrust, xi),
                Some((g.thrust, g.saturated)),
                Some(command),
            );
        }
        let Some(v) = self.vectoring.as_mut() else {
            return (*tau, None, None);
        };
        let a = out.terms.accel;
        let f = vectoring::desired_force(tau, &dyn_n.m, &a);
        let (thrust, dec, clipped) = v.command(&f, r.xi[5], xi);
        let command = AttitudeCommand {
            attitude: Vec3::new(r_law.xi[3], r_law.xi[4], r_law.xi[5]),
            rate: Vec3::new(r_law.xi_dot[3], r_law.xi_dot[4], r_law.xi_dot[5]),
            acceleration: Vec3::new(r_law.xi_ddot[3], r_law.xi_ddot[4], r_law.xi_ddot[5]),
            raw: Vec3::new(dec.phi, dec.theta, r.xi[5]),
            force: f,
            thrust,
            saturated: clipped,
        };
        (
            vectoring::vectored_command(tau, &dyn_n.m, thrust, xi),
            Some((thrust, clipped)),
            Some(command),
        )
    }

    /// Actuate: allocate at the measured attitude, then advance over the coming physics
    /// step at the true one (physics_step applies the result). Returns the generalised force
    /// applied and whether the command saturated.
    /// The MPC's rotor and servo commands go to the actuators as they are (with the
    /// residual added); its saturation is a command at a limit (a constraint active).
    fn actuate(
        &mut self,
        tau: &Vec8,
        thrust: Option<(f64, bool)>,
        mpc: Option<&MpcCommand>,
        residual: &Vec8,
        xi: &Vec8,
    ) -> (Vec8, bool) {
        match self.actuator.as_mut() {
            None => (*tau, mpc.is_some_and(|c| c.at_limit)),
            Some(act) => {
                let sat = match (mpc, thrust) {
                    (Some(c), _) => {
                        act.command_mpc(&c.thrust[..c.n_rotors], c.servo, residual, xi)
                            || c.at_limit
                    }
                    (None, None) => act.command(tau, xi),
                    (None, Some((th, clipped))) => act.command_thrust(th, tau, xi) || clipped,
                };
                self.actuator_advanced = true;
                (act.advance(&self.state.xi), sat)
            }
        }
    }

    /// Actuate a direct command: the agent's generalised force on the ideal actuation, or its
    /// rotor and servo commands (clamped to their limits, then lagged as any command). A
    /// command that does not match the actuation (a force with rotors, rotor commands
    /// without) acts as zero thrust and torque. Returns the command as a generalised force
    /// (for rotors: the commanded thrusts' wrench at the measured `xi`), the force applied
    /// and whether a command was clamped.
    fn actuate_direct(&mut self, cmd: &DirectCommand, xi: &Vec8) -> (Vec8, Vec8, bool) {
        match (self.actuator.as_mut(), cmd) {
            (None, DirectCommand::Force(tau)) => (*tau, *tau, false),
            (None, DirectCommand::Actuators { .. }) => (Vec8::zeros(), Vec8::zeros(), false),
            (Some(act), _) => {
                let n = act.rotors().len();
                let (thrust, servo) = match cmd {
                    DirectCommand::Actuators {
                        thrust,
                        rotors,
                        servo,
                    } if *rotors == n => (*thrust, *servo),
                    _ => ([0.0; MAX_ROTORS], [0.0; 2]),
                };
                // Finite and of the rotor count by construction (validated overrides).
                let saturated = act.command_rotors(&thrust[..n], servo).unwrap_or(true);
                let tau = act.commanded_tau(xi);
                self.actuator_advanced = true;
                (tau, act.advance(&self.state.xi), saturated)
            }
        }
    }

    /// The true lumped disturbance, what the nominal model misses (`M_n a + h_n + G_n -
    /// tau` with the plant's true acceleration `a`), and that acceleration when it was
    /// computed (reused as RK4's first stage). `None` when the true mass matrix does not
    /// factor.
    #[allow(clippy::too_many_arguments)]
    fn true_disturbance(
        &self,
        tau: &Vec8,
        tau_app: &Vec8,
        d_ext: &Vec8,
        dyn_n: &Dynamics,
        chol_n: &MassFactor,
        pose_measured: &Pose,
        exact: bool,
        measured_true: bool,
    ) -> Option<(Vec8, Option<Vec8>)> {
        let actuated = self.actuator.is_some();
        let (tau, tau_app, d_ext) = (*tau, *tau_app, *d_ext);
        Some(if exact {
            (
                if actuated {
                    d_ext + (tau_app - tau)
                } else {
                    d_ext
                },
                Some(chol_n.solve(&(tau_app + d_ext - dyn_n.h - dyn_n.g))),
            )
        } else if self.mismatch {
            // Both models at the true state share its kinematics (the measured one's when
            // the controller sees the true state).
            let pose_true = if measured_true {
                *pose_measured
            } else {
                Pose::new(&self.state.xi, &self.state.xi_dot)
            };
            let dyn_t = self.plant.dynamics_at(&pose_true);
            // The dense Cholesky of `dyn_t.m`, as nalgebra's (`cholesky_in_place`).
            let mut chol_t = dyn_t.m;
            if !cholesky_in_place(&mut chol_t) {
                return None;
            }
            let acc = cholesky_solve(&chol_t, &(tau_app + d_ext - dyn_t.h - dyn_t.g));
            // Without sensor noise the controller already evaluated the model here.
            let dn = if measured_true {
                *dyn_n
            } else {
                self.nominal.dynamics_at(&pose_true)
            };
            (dn.m * acc + dn.h + dn.g - tau, Some(acc))
        } else if actuated {
            (d_ext + (tau_app - tau), None)
        } else {
            (d_ext, None)
        })
    }

    /// Record: the §7 metrics' sample of this update. On the quadrotor (and with the
    /// geometric law) roll and pitch are reported against the attitude the law tracked (the
    /// reference's level attitude cannot be held while the vehicle tilts to push sideways);
    /// docs/model.md §7.
    #[allow(clippy::too_many_arguments)]
    fn record_metrics(
        &mut self,
        t: f64,
        eps1_true: &Vec8,
        attitude_command: &Option<AttitudeCommand>,
        d: &Vec8,
        d_hat: &Vec8,
        tau: &Vec8,
        saturated: bool,
    ) {
        let mut eps1_report = *eps1_true;
        if let Some(c) = attitude_command {
            eps1_report[3] = c.attitude.x - self.state.xi[3];
            eps1_report[4] = c.attitude.y - self.state.xi[4];
        }
        self.acc.push(&Sample {
            t,
            eps1: &eps1_report,
            d,
            d_hat,
            tau,
        });
        if let Some(act) = &self.actuator {
            self.acc.push_actuation(saturated, act.applied_thrusts());
        }
    }

    fn physics_step(&mut self) {
        let sc = &self.scenario;
        let dt = sc.sim.dt;
        let t = self.t();
        if let Some(act) = self.actuator.as_mut() {
            if !std::mem::take(&mut self.actuator_advanced) {
                act.advance(&self.state.xi);
            }
        }
        let (dist, sines, cache) = (&self.dist, &self.sines, &mut self.d_cache);
        let d_ext = |s: f64| dist.eval_with_sines(s, sines, cache);
        let k1 = self.k1.take();
        let next = match self.actuator.as_ref() {
            None => {
                let tau = self.last.as_ref().map(|r| r.tau).unwrap_or_default();
                self.plant
                    .rk4_step_from(&self.state, t, dt, &tau, d_ext, k1)
            }
            // The held body wrench at each stage's attitude; at the first stage this is
            // `tau_applied`, with which the control update computed `k1`.
            Some(act) => {
                let mut d_ext = d_ext;
                self.plant
                    .rk4_step_with(&self.state, t, dt, |s, xi| act.tau_at(xi) + d_ext(s), k1)
            }
        };
        self.step += 1;
        self.sines.advance();
        match next {
            Some(s) if s.is_finite() => {
                self.state = s;
                let xi = &self.state.xi;
                if xi[4].abs() > sc.sim.max_abs_theta {
                    self.terminated = Some(Termination::AttitudeSingularity);
                } else if (sc.sim.tilt_bound(sc.actuation.model))
                    .is_some_and(|b| crate::scenario::tilt(xi[3], xi[4]) > b)
                {
                    self.terminated = Some(Termination::Tilt);
                }
            }
            _ => self.terminated = Some(Termination::NonFinite),
        }
    }

    /// Open loop, for checking the rotor model against an independent engine: one control
    /// period with the rotor thrust and servo torque commands given directly
    /// ([`Actuator::command_rotors`]: clamped to their limits before the lag) instead of
    /// the controller's allocated ones, then the same physics steps as a closed-loop run
    /// (motors and servos advanced exactly, their step-mean body wrench mapped at each RK4
    /// stage's true state, the external disturbance at the stage times). `on_step` runs
    /// after every physics step that produced a state. No controller, estimator, sensor or
    /// metrics are involved and the error bound is not checked; the episode still ends at
    /// its duration or on a non-finite state or `|theta| > max_abs_theta`. Returns whether a
    /// command was clamped; an error for the ideal actuation or a bad command (nothing is
    /// stepped then).
    pub fn step_open_loop(
        &mut self,
        rotor_commands: &[f64],
        servo_commands: [f64; 2],
        mut on_step: impl FnMut(&Sim),
    ) -> Result<bool, ConfigError> {
        let Some(act) = self.actuator.as_mut() else {
            return Err(ConfigError::invalid(
                Loc::root().key("actuation").key("model"),
                "is 'ideal': open-loop rotor commands need a rotor model ('hexarotor' or 'quadrotor')",
            ));
        };
        let saturated = act.command_rotors(rotor_commands, servo_commands)?;
        self.actuator_advanced = false;
        self.k1 = None;
        for _ in 0..self.scenario.sim.control_divisor {
            if self.done() {
                break;
            }
            self.physics_step();
            // A failed step keeps the last finite state: nothing new to report.
            if self.terminated != Some(Termination::NonFinite) {
                on_step(self);
            }
        }
        Ok(saturated)
    }

    /// Runs to the end of the episode with fixed overrides, calling `on_control` at every
    /// control update. Returns the metrics.
    pub fn run(
        &mut self,
        ov: &Overrides,
        on_control: impl FnMut(&ControlRecord),
    ) -> Result<Metrics, ConfigError> {
        let remaining = self.n_steps.saturating_sub(self.step);
        self.step_with(remaining, ov, on_control)?;
        Ok(self.metrics())
    }
}

/// Check termination: the true error beyond `bound` (m or rad) ends the episode, as
/// non-finite if it is not a number.
fn error_bound(eps1_true: &Vec8, bound: f64) -> Option<Termination> {
    if eps1_true.iter().all(|e| e.abs() <= bound) {
        None
    } else if eps1_true.iter().all(|e| e.is_finite()) {
        Some(Termination::ErrorBound)
    } else {
        Some(Termination::NonFinite)
    }
}
