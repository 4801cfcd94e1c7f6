//! The constrained MPC (law `mpc`): its QP against an independent finite-horizon LQR, the
//! constraints on random problems and an infeasible one, its linearisation against central
//! differences of the plant, its lag and latency prediction against the simulated
//! actuation, determinism across a batch and thread counts, bad settings, and flights.

use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uam_env::actuation::rotors::generalized_from_body_wrench;
use uam_env::actuation::{ActuationConfig, RotorSet};
use uam_env::agent::{ActionMode, AgentBatch, AgentConfig, AgentEnv, Autoreset, BatchBuffers};
use uam_env::controller::mpc::{condense, plan, LinearProblem, Mpc, MpcModel, MpcStatus};
use uam_env::controller::{Law, MpcConfig};
use uam_env::plant::Plant;
use uam_env::{EstimatorKind, Overrides, Scenario, Sim, Vec8};

fn random_matrix(rng: &mut ChaCha8Rng, r: usize, c: usize, s: f64) -> DMatrix<f64> {
    DMatrix::from_fn(r, c, |_, _| rng.gen_range(-s..s))
}

fn random_problem(rng: &mut ChaCha8Rng, n_z: usize, n_u: usize, n: usize) -> LinearProblem {
    // A near-identity transition (a sampled system), inputs of order one.
    let ad = DMatrix::identity(n_z, n_z) + random_matrix(rng, n_z, n_z, 0.2);
    LinearProblem {
        ad,
        bd: random_matrix(rng, n_z, n_u, 1.0),
        cd: DVector::zeros(n_z),
        z0: DVector::from_fn(n_z, |_, _| rng.gen_range(-1.0..1.0)),
        refs: vec![DVector::zeros(n_z); n],
        q: DVector::from_fn(n_z, |_, _| rng.gen_range(0.5..3.0)),
        terminal_weight: rng.gen_range(1.0..5.0),
        r: DVector::from_fn(n_u, |_, _| rng.gen_range(0.1..1.0)),
        r_rate: DVector::from_fn(n_u, |_, _| rng.gen_range(0.0..0.5)),
        v_trim: DVector::zeros(n_u),
        v_prev: DVector::from_fn(n_u, |_, _| rng.gen_range(-0.5..0.5)),
        lower: DVector::from_element(n_u, f64::NEG_INFINITY),
        upper: DVector::from_element(n_u, f64::INFINITY),
        moves: n,
        max_iter: 200,
    }
}

/// The first input of the finite-horizon LQR of `p` (no move blocking, zero reference,
/// trim and affine term), by the Riccati recursion on the state augmented with the previous
/// input, `w = [x; u_prev]`: stage cost `x' Q x (k >= 1) + u' R u + (u - u_prev)' Rd (u -
/// u_prev)`, terminal `x_N' Q tw x_N`, i.e. `w' Qw w + u' (R + Rd) u + 2 w' N u` with
/// `N = [0; -Rd]`.
fn lqr_first_input(p: &LinearProblem) -> DVector<f64> {
    let (n_z, n_u) = (p.ad.nrows(), p.bd.ncols());
    let n = n_z + n_u;
    let mut f = DMatrix::zeros(n, n);
    f.view_mut((0, 0), (n_z, n_z)).copy_from(&p.ad);
    let mut g = DMatrix::zeros(n, n_u);
    g.view_mut((0, 0), (n_z, n_u)).copy_from(&p.bd);
    g.view_mut((n_z, 0), (n_u, n_u))
        .copy_from(&DMatrix::identity(n_u, n_u));
    let rd = DMatrix::from_diagonal(&p.r_rate);
    let ru = DMatrix::from_diagonal(&p.r) + &rd;
    let mut nm = DMatrix::zeros(n, n_u);
    nm.view_mut((n_z, 0), (n_u, n_u)).copy_from(&(-&rd));
    let mut pk = DMatrix::zeros(n, n);
    pk.view_mut((0, 0), (n_z, n_z))
        .copy_from(&DMatrix::from_diagonal(&(&p.q * p.terminal_weight)));
    let steps = p.refs.len();
    let mut k0 = DMatrix::zeros(n_u, n);
    for k in (0..steps).rev() {
        let mut qw = DMatrix::zeros(n, n);
        if k >= 1 {
            qw.view_mut((0, 0), (n_z, n_z))
                .copy_from(&DMatrix::from_diagonal(&p.q));
        }
        qw.view_mut((n_z, n_z), (n_u, n_u)).copy_from(&rd);
        let s = &ru + g.transpose() * &pk * &g;
        let kk = s.try_inverse().unwrap() * (g.transpose() * &pk * &f + nm.transpose());
        pk = qw + f.transpose() * &pk * &f - (f.transpose() * &pk * &g + &nm) * &kk;
        k0 = kk;
    }
    let mut w = DVector::zeros(n);
    w.rows_mut(0, n_z).copy_from(&p.z0);
    w.rows_mut(n_z, n_u).copy_from(&p.v_prev);
    -k0 * w
}

#[test]
fn unconstrained_first_move_is_the_finite_horizon_lqr() {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    for case in 0..6 {
        let (n_z, n_u, n) = (3 + case % 3, 1 + case % 2, 5 + 3 * case);
        let mut p = random_problem(&mut rng, n_z, n_u, n);
        let lqr = lqr_first_input(&p);
        // Without bounds (no constraint rows), then with bounds far outside the solution.
        for bounded in [false, true] {
            if bounded {
                p.lower = DVector::from_element(n_u, -1e3);
                p.upper = DVector::from_element(n_u, 1e3);
            }
            let sol = plan(&p);
            assert_eq!(sol.status, MpcStatus::Solved, "case {case}");
            for c in 0..n_u {
                let (a, b) = (sol.moves[(0, c)], lqr[c]);
                assert!(
                    (a - b).abs() <= 1e-6 * (1.0 + b.abs()),
                    "case {case} bounded {bounded} input {c}: MPC {a} vs LQR {b}"
                );
            }
        }
    }
}

fn cost(h: &DMatrix<f64>, g: &DVector<f64>, v: &DVector<f64>) -> f64 {
    (v.transpose() * h * v)[0] + 2.0 * g.dot(v)
}

#[test]
fn constraints_hold_and_the_solution_is_optimal_on_random_feasible_problems() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut active = 0;
    for case in 0..20 {
        let (n_z, n_u, n) = (4, 2, 8);
        let mut p = random_problem(&mut rng, n_z, n_u, n);
        p.moves = 1 + case % 4;
        // References far from the start, bounds tight enough to bind.
        p.refs = (0..n)
            .map(|_| DVector::from_fn(n_z, |_, _| rng.gen_range(-5.0..5.0)))
            .collect();
        p.lower = DVector::from_fn(n_u, |_, _| rng.gen_range(-1.0..0.0));
        p.upper = DVector::from_fn(n_u, |i, _| p.lower[i] + rng.gen_range(0.2..1.5));
        let sol = plan(&p);
        assert_eq!(sol.status, MpcStatus::Solved, "case {case}");
        let tol = 1e-7;
        let (h, g) = condense(&p);
        let v = DVector::from_fn(p.moves * n_u, |i, _| sol.moves[(i / n_u, i % n_u)]);
        for j in 0..p.moves {
            for c in 0..n_u {
                let x = sol.moves[(j, c)];
                assert!(
                    x >= p.lower[c] - tol && x <= p.upper[c] + tol,
                    "case {case}"
                );
                active += usize::from(x < p.lower[c] + 1e-5 || x > p.upper[c] - 1e-5);
            }
        }
        // No feasible point does better: random points in the box and the unconstrained
        // optimum clamped to it.
        let best = cost(&h, &g, &v);
        let clamp = |x: &DVector<f64>| {
            DVector::from_fn(x.len(), |i, _| {
                x[i].clamp(p.lower[i % n_u], p.upper[i % n_u])
            })
        };
        let free = -h.clone().try_inverse().unwrap() * &g;
        let mut candidates = vec![clamp(&free)];
        for _ in 0..50 {
            let x = DVector::from_fn(v.len(), |i, _| {
                rng.gen_range(p.lower[i % n_u]..=p.upper[i % n_u])
            });
            candidates.push(x);
        }
        for x in candidates {
            assert!(
                best <= cost(&h, &g, &x) + 1e-6 * (1.0 + best.abs()),
                "case {case}"
            );
        }
    }
    assert!(active > 10, "the bounds bound in {active} moves only");
}

#[test]
fn an_infeasible_problem_is_reported_and_not_used() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut p = random_problem(&mut rng, 3, 2, 6);
    p.lower = DVector::from_vec(vec![0.0, 1.0]);
    p.upper = DVector::from_vec(vec![1.0, 0.5]);
    assert_eq!(plan(&p).status, MpcStatus::Infeasible);
    p.max_iter = 1;
    p.upper[1] = 2.0;
    assert_eq!(plan(&p).status, MpcStatus::MaxIterations);
}

fn model(level: &str) -> (Scenario, MpcModel) {
    let sc = Scenario::preset(level).unwrap();
    let h = sc.sim.control_period();
    let m = MpcModel {
        body: sc.model,
        actuation: sc.actuation,
        reference: sc.reference,
        control_period: h,
        latency: sc.sensing.delay_updates(h),
    };
    (sc, m)
}

/// The plant's acceleration under rotor thrusts `f` and servo torques `u` (applied), the
/// force mapped as the actuator maps it, computed here without the law's code.
fn plant_acceleration(
    plant: &Plant,
    act: &ActuationConfig,
    xi: &Vec8,
    xi_dot: &Vec8,
    inputs: &[f64],
    d_hat: &Vec8,
) -> Vec8 {
    let rotors = RotorSet::from_config(act);
    let n = rotors.len();
    let (f_b, tau_b) = rotors.wrench(&inputs[..n]);
    let mut tau = generalized_from_body_wrench(&f_b, &tau_b, xi);
    tau[6] = inputs[n];
    tau[7] = inputs[n + 1];
    plant.acceleration(xi, xi_dot, &(tau + d_hat)).unwrap()
}

#[test]
fn linearisation_matches_central_differences_of_the_plant() {
    for level in ["hard", "underactuated"] {
        let (_, m) = model(level);
        let mpc = Mpc::new(&MpcConfig::default(), &m);
        let plant = Plant::new(m.body);
        let xi = Vec8::from([0.3, -0.2, 1.1, 0.12, -0.08, 0.4, 0.9, -0.6]);
        let xi_dot = Vec8::from([0.4, -0.3, 0.2, 0.5, -0.4, 0.3, 0.8, -0.7]);
        let d_hat = Vec8::from([0.3, -0.2, 0.1, 0.02, -0.01, 0.03, 0.05, -0.04]);
        let n_u = mpc.n_inputs();
        let u: Vec<f64> = (0..n_u).map(|i| 4.0 + 0.3 * i as f64).collect();
        let (a, b, c) = mpc.linearise(&xi, &xi_dot, &u, &d_hat).unwrap();
        assert_eq!(a.nrows(), 16 + n_u, "every input lagged on {level}");
        let acc = |x: &Vec8, v: &Vec8, w: &[f64]| {
            plant_acceleration(&plant, &m.actuation, x, v, w, &d_hat)
        };
        let eps = 1e-5;
        for col in 0..16 + n_u {
            let (mut xp, mut vp, mut up) = (xi, xi_dot, u.clone());
            let (mut xm, mut vm, mut um) = (xi, xi_dot, u.clone());
            match col {
                0..=7 => (xp[col], xm[col]) = (xi[col] + eps, xi[col] - eps),
                8..=15 => {
                    (vp[col - 8], vm[col - 8]) = (xi_dot[col - 8] + eps, xi_dot[col - 8] - eps)
                }
                _ => (up[col - 16], um[col - 16]) = (u[col - 16] + eps, u[col - 16] - eps),
            }
            let d = (acc(&xp, &vp, &up) - acc(&xm, &vm, &um)) / (2.0 * eps);
            for r in 0..8 {
                let got = a[(8 + r, col)];
                assert!(
                    (got - d[r]).abs() <= 1e-5 * (1.0 + d[r].abs()),
                    "{level}: d a[{r}] / d z[{col}]: law {got}, plant {}",
                    d[r]
                );
            }
        }
        // The affine term: A z0 + c is the plant's derivative at the point (no command yet).
        let z0 = mpc.state_vector(&xi, &xi_dot, &u);
        let f0 = &a * &z0 + &c;
        let a0 = acc(&xi, &xi_dot, &u);
        for r in 0..8 {
            assert!((f0[r] - xi_dot[r]).abs() < 1e-9);
            assert!(
                (f0[8 + r] - a0[r]).abs() < 1e-8 * (1.0 + a0[r].abs()),
                "{level}"
            );
        }
        // The lags: f' = (v - f) / T.
        let t_m = m.actuation.motor_time_constant_s;
        let t_s = m.actuation.servo_time_constant_s;
        for i in 0..n_u {
            let t = if i < n_u - 2 { t_m } else { t_s };
            assert!((a[(16 + i, 16 + i)] + 1.0 / t).abs() < 1e-12);
            assert!((b[(16 + i, i)] - 1.0 / t).abs() < 1e-12);
        }
    }
}

/// Open loop on a vehicle without disturbance: the motor and servo states and the motion
/// the law's discrete model predicts over 20 control periods from the start against the
/// simulated actuation (exact lags per physics step, RK4 of the plant).
#[test]
fn lag_prediction_matches_the_simulated_actuation() {
    for level in ["actuated", "underactuated"] {
        let (mut sc, m) = model(level);
        sc.disturbance = Default::default();
        sc.sensing = Default::default();
        sc.sim.control_divisor = 1;
        let mpc = Mpc::new(&MpcConfig::default(), &m);
        let mut sim = Sim::with_seed(&sc, 0).unwrap();
        let n_u = mpc.n_inputs();
        let n_r = n_u - 2;
        let start = *sim.state();
        // A hover-ish first command (the actuator starts there) with the servos holding the
        // arm against gravity and Coriolis, then a step on every input.
        let hold = Plant::new(m.body).dynamics(&start.xi, &start.xi_dot);
        let first: Vec<f64> = (0..n_u)
            .map(|i| {
                if i < n_r {
                    6.0
                } else {
                    hold.h[i - n_r + 6] + hold.g[i - n_r + 6]
                }
            })
            .collect();
        let step: Vec<f64> = (0..n_u)
            .map(|i| {
                if i < n_r {
                    5.0 + 0.4 * i as f64
                } else {
                    first[i] - 0.05
                }
            })
            .collect();
        let (a, b, c) = mpc
            .linearise(&start.xi, &start.xi_dot, &first, &Vec8::zeros())
            .unwrap();
        let (ad, bd, cd) = mpc.discretise(&a, &b, &c, 1);
        let mut z = mpc.state_vector(&start.xi, &start.xi_dot, &first);
        for k in 0..20 {
            let cmd = if k == 0 { &first } else { &step };
            sim.step_open_loop(&cmd[..n_r], [cmd[n_r], cmd[n_r + 1]], |_| {})
                .unwrap();
            z = &ad * z + &bd * DVector::from_column_slice(cmd) + &cd;
            let act = sim.actuator().unwrap();
            for i in 0..n_r {
                let got = act.thrust_states()[i];
                assert!((z[16 + i] - got).abs() < 1e-9, "{level} k {k} rotor {i}");
            }
            for j in 0..2 {
                let got = act.servo().torques()[j];
                assert!(
                    (z[16 + n_r + j] - got).abs() < 1e-9,
                    "{level} k {k} servo {j}"
                );
            }
        }
        // 20 ms of linear prediction against the nonlinear plant: every coordinate and rate
        // within 2 % of how far it moved, q1's rate within 5 % (the linearisation's error,
        // growing as t^2-t^3 from 1e-10 at the first period; measured at most 1.5 %, and
        // 4.1 % on q1's rate on `actuated`, where the arm's velocity-product terms are
        // largest).
        let s = sim.state();
        for k in 0..16 {
            let (got, was) = if k < 8 {
                (s.xi[k], start.xi[k])
            } else {
                (s.xi_dot[k - 8], start.xi_dot[k - 8])
            };
            let rel = if k == 14 { 0.05 } else { 0.02 };
            assert!(
                (z[k] - got).abs() <= rel * (got - was).abs() + 1e-7,
                "{level}: z[{k}] predicted {} simulated {got} from {was}",
                z[k]
            );
        }
        // Not trivially: the step moved the vehicle and the joints.
        assert!((s.xi[6] - start.xi[6]).abs() > 1e-3, "{level}");
    }
}

/// The latency prediction: on `realistic` without disturbance and noise (10 ms latency,
/// still the bias), the state the law predicts from the delayed measurement is closer to
/// the true one than the measurement.
#[test]
fn latency_prediction_recovers_the_true_state() {
    let mut sc = Scenario::preset("realistic").unwrap();
    sc.disturbance = Default::default();
    sc.sensing.noise = None;
    sc.sensing.bias_xi = [0.0; 8];
    sc.sensing.bias_xi_dot = [0.0; 8];
    sc.sim.duration = 3.0;
    sc.controller.law = Law::Mpc;
    sc.estimator.kind = EstimatorKind::None;
    assert!(sc.sensing.latency_s > 0.0);
    let mut sim = Sim::with_seed(&sc, 1).unwrap();
    let ov = Overrides::nominal(&sc.controller);
    let (mut err_meas, mut err_pred) = (0.0f64, 0.0f64);
    while !sim.done() {
        sim.step(1, &ov).unwrap();
        let rec = *sim.last_control().unwrap();
        if rec.t < 0.5 {
            continue;
        }
        let (xi_p, _) = sim.law().as_mpc().unwrap().predicted();
        err_meas = err_meas.max((rec.measured.xi - rec.state.xi).amax());
        err_pred = err_pred.max((xi_p - rec.state.xi).amax());
    }
    assert!(
        sim.terminated().is_none(),
        "{:?} at {}",
        sim.terminated(),
        sim.t()
    );
    assert!(
        err_pred < 0.2 * err_meas,
        "predicted {err_pred} vs measured {err_meas}"
    );
}

fn mpc_scenario(level: &str, duration: f64) -> Scenario {
    let mut sc = Scenario::preset(level).unwrap();
    sc.controller.law = Law::Mpc;
    sc.estimator.kind = EstimatorKind::None;
    sc.sim.duration = duration;
    sc
}

#[test]
fn a_batch_of_mpc_members_is_its_members_alone_on_any_thread_count() {
    let sc = mpc_scenario("realistic", 0.3);
    let n = 3;
    let seeds: Vec<u64> = (0..n as u64).map(|k| 40 + k).collect();
    let cfg = AgentConfig {
        mode: ActionMode::Residual,
        ..AgentConfig::default()
    };
    let run_batch = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut batch = AgentBatch::new(cfg, &sc, n).unwrap();
            let mut b = BatchBuffers::with_obs_dim(n, batch.obs_dim());
            batch.reset(&seeds, None, None, b.out(false)).unwrap();
            let mut obs = Vec::new();
            for step in 0..10 {
                let acts: Vec<f64> = (0..n * 8)
                    .map(|i| 0.1 * ((i + step) as f64).sin())
                    .collect();
                batch
                    .step(&acts, Autoreset::SameStep { seeds: &seeds }, b.out(true))
                    .unwrap();
                obs.extend_from_slice(&b.obs);
            }
            obs
        })
    };
    let one = run_batch(1);
    assert_eq!(one, run_batch(2));
    let mut singles = Vec::new();
    let mut envs: Vec<AgentEnv> = (0..n)
        .map(|k| {
            let mut e = AgentEnv::new(cfg, &sc).unwrap();
            e.reset(seeds[k], None).unwrap();
            e
        })
        .collect();
    for step in 0..10 {
        for (k, env) in envs.iter_mut().enumerate() {
            let a: Vec<f64> = (0..8)
                .map(|i| 0.1 * ((k * 8 + i + step) as f64).sin())
                .collect();
            env.step(&a).unwrap();
        }
        for env in &envs {
            let mut o = vec![0f32; env.obs_dim()];
            env.observe(&mut o);
            singles.extend(o);
        }
    }
    assert_eq!(one, singles);
    // A reset episode replays bit for bit (the law's state is per member and cleared).
    let mut sim = Sim::with_seed(&sc, 7).unwrap();
    let ov = Overrides::nominal(&sc.controller);
    let first = format!("{:?}", sim.run(&ov, |_| {}).unwrap());
    sim.reset(7);
    assert_eq!(first, format!("{:?}", sim.run(&ov, |_| {}).unwrap()));
}

#[test]
fn bad_mpc_settings_name_the_field() {
    let cases = [
        ("{\"horizon\": 0}", "controller.mpc.horizon", "[1, 200]"),
        (
            "{\"moves\": 30}",
            "controller.mpc.moves",
            "[1, horizon = 20]",
        ),
        (
            "{\"moves\": 0}",
            "controller.mpc.moves",
            "[1, horizon = 20]",
        ),
        ("{\"step_s\": 0}", "controller.mpc.step_s", "(0, 1]"),
        ("{\"r_thrust\": -1}", "controller.mpc.r_thrust", "[0, inf)"),
        (
            "{\"q_xi\": [1, 1, 1, 1, 1, -1, 1, 1]}",
            "controller.mpc.q_xi[5]",
            "[0, inf)",
        ),
        (
            "{\"estimator_lambda\": [1, 1, 1, 1, 1, 1, 1, 0]}",
            "controller.mpc.estimator_lambda[7]",
            "(0, inf)",
        ),
        ("{\"max_iter\": 0}", "controller.mpc.max_iter", "[1, 1000]"),
        (
            "{\"terminal_weight\": -2}",
            "controller.mpc.terminal_weight",
            "[0, inf)",
        ),
    ];
    for (table, field, allowed) in cases {
        let text = format!("{{\"controller\": {{\"law\": \"mpc\", \"mpc\": {table}}}}}");
        let err = Scenario::from_json_str(&text).unwrap_err();
        assert_eq!(err.field(), field, "{text}: {err}");
        assert!(err.to_string().contains(allowed), "{err}");
    }
    let err =
        Scenario::from_json_str("{\"controller\": {\"mpc\": {\"horizon\": -3}}}").unwrap_err();
    assert_eq!(err.field(), "controller.mpc.horizon", "{err}");
    let err = Scenario::from_json_str("{\"controller\": {\"law\": \"lqr\"}}").unwrap_err();
    assert!(err.to_string().contains("mpc"), "{err}");
}

/// The MPC flies the hexarotor levels with latency and the quadrotor without an estimator,
/// its commands within the limits, every solve used (10-s episodes, 2 seeds).
#[test]
fn mpc_flies_within_the_limits_on_the_hardware_levels() {
    for level in ["realistic", "underactuated"] {
        let sc = mpc_scenario(level, 10.0);
        for seed in 1..3 {
            let mut sim = Sim::with_seed(&sc, seed).unwrap();
            let ov = Overrides::nominal(&sc.controller);
            let (t_max, s_max) = (sc.actuation.thrust_max_n, sc.actuation.servo_torque_max_nm);
            let m = sim.run(&ov, |_| {}).unwrap();
            assert!(m.terminated.is_none(), "{level} seed {seed}: {m:?}");
            let act = sim.actuator().unwrap();
            assert!(act.commands().iter().all(|&f| (0.0..=t_max).contains(&f)));
            assert!(act.servo().commands().iter().all(|u| u.abs() <= s_max));
            let st = sim.mpc_stats().unwrap();
            assert!(st.solves >= 990, "{st:?}");
            assert_eq!(st.fallbacks, 0, "{level} seed {seed}: {st:?}");
            let pos = ["x", "y", "z"]
                .iter()
                .map(|k| m.steady_state_rmse[*k].powi(2))
                .sum::<f64>()
                .sqrt();
            assert!(pos < 40.0, "{level} seed {seed}: position RMSE {pos} cm");
        }
    }
}

/// A residual at the level's authority that drives the MPC's state far off (realistic, seed
/// 5) made nalgebra's matrix exponential loop without end on the huge linearisation; the law
/// must fall back and the steps return.
#[test]
fn a_diverging_state_falls_back_instead_of_hanging() {
    use uam_env::agent::{ActionMode, AgentConfig, AgentEnv};
    // The level's own estimator (K-FRI), as the Python test that found it.
    let mut sc = Scenario::preset("realistic").unwrap();
    sc.controller.law = Law::Mpc;
    sc.sim.duration = 0.05;
    let cfg = AgentConfig {
        mode: ActionMode::Residual,
        authority: Some([17.0, 16.0, 15.0, 2.4, 2.4, 2.3, 1.8, 0.56]),
        ..AgentConfig::default()
    };
    let mut env = AgentEnv::new(cfg, &sc).unwrap();
    env.reset(5, None).unwrap();
    for _ in 0..5 {
        let _ = env.step(&[0.1; 8]);
    }
}

/// The oracle under the MPC is the exact lumped disturbance of its command: on `randomized`
/// (±10 % mismatch, ideal actuation) with the sensor noise off, `d_hat` equals the `d` the
/// simulation reports from the plant's true acceleration (`M_n a + h_n + G_n - tau`). Taken
/// from the MPC's predicted acceleration instead (which holds the last `d_hat`), it misses
/// by the mismatch times that prediction's error, and after `hard`'s payload it diverges.
#[test]
fn mpc_oracle_is_the_lumped_disturbance_of_its_command() {
    let mut sc = Scenario::preset("randomized").unwrap();
    sc.sensing.noise = None;
    sc.controller.law = Law::Mpc;
    sc.estimator.kind = EstimatorKind::Oracle;
    sc.sim.duration = 1.0;
    let mut sim = Sim::with_seed(&sc, 3).unwrap();
    let ov = Overrides::nominal(&sc.controller);
    let mut worst = 0.0f64;
    let mut scale = 0.0f64;
    let mut updates = 0;
    while !sim.done() {
        sim.step(1, &ov).unwrap();
        let rec = *sim.last_control().unwrap();
        worst = worst.max((rec.d_hat - rec.d).amax());
        scale = scale.max(rec.d.amax());
        updates += 1;
    }
    assert!(sim.terminated().is_none() && updates > 100);
    assert!(scale > 1.0, "a disturbance to estimate: {scale}");
    assert!(worst < 1e-9 * scale, "|d_hat - d| = {worst} of {scale}");
}
