//! The agent interface: the zero action is the paper's controller, a batch is its members
//! stepped alone, both autoreset semantics, replay, and the checks on actions and config.

use uam_env::actuation::{ActuationConfig, MAX_ROTORS};
use uam_env::agent::{
    ActionMode, AgentBatch, AgentConfig, AgentEnv, AgentError, Autoreset, BatchBuffers,
    ACT_COMMANDED_ATTITUDE, ACT_FLAGS, ACT_INFO_LEN, ACT_ROTOR_COMMAND, INFO_LEN, OBS_CLIP,
    OBS_DIM,
};
use uam_env::error::{Category, Loc};
use uam_env::{ConfigError, Overrides, Scenario, Sim, NDOF};

fn short(mut sc: Scenario, duration: f64) -> Scenario {
    sc.sim.duration = duration;
    sc
}

fn run_agent(env: &mut AgentEnv, seed: u64, action: &[f64]) -> (Vec<f64>, u64) {
    env.reset(seed, None).unwrap();
    let mut rewards = Vec::new();
    loop {
        let o = env.step(action).unwrap();
        rewards.push(o.reward);
        if o.terminated || o.truncated {
            return (rewards, env.sim().steps_taken());
        }
    }
}

#[test]
fn zero_residual_and_nominal_gains_are_the_papers_controller() {
    let sc = short(Scenario::paper(), 4.0);
    let mut reference = Sim::new(&sc).unwrap();
    let m_ref = reference
        .run(&Overrides::nominal(&sc.controller), |_| {})
        .unwrap();
    for mode in [ActionMode::Residual, ActionMode::Gains] {
        let cfg = AgentConfig {
            mode,
            ..AgentConfig::default()
        };
        let mut env = AgentEnv::new(cfg, &sc).unwrap();
        let zero = vec![0.0; mode.act_dim(0)];
        let (rewards, steps) = run_agent(&mut env, 99, &zero);
        assert_eq!(steps, 4000);
        assert_eq!(rewards.len(), 400, "10 physics steps per agent step");
        assert_eq!(env.metrics(), m_ref, "{mode:?}");
        assert_eq!(env.sim().state(), reference.state(), "{mode:?}");
    }
}

#[test]
fn a_residual_moves_the_plant_and_is_clipped_to_its_authority() {
    let sc = short(Scenario::paper(), 0.5);
    let mut env = AgentEnv::new(AgentConfig::default(), &sc).unwrap();
    run_agent(&mut env, 0, &[0.0; 8]);
    let base = *env.sim().state();
    run_agent(&mut env, 0, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let pushed = *env.sim().state();
    assert!(pushed.xi[0] != base.xi[0]);
    // 5 is clipped to 1: the same run.
    run_agent(&mut env, 0, &[5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(*env.sim().state(), pushed);
    let ov = env.overrides(&[1.0, -1.0, 0.5, 0.0, 0.0, 0.0, 0.0, 1.0]);
    assert_eq!(ov.residual[0], 2.0);
    assert_eq!(ov.residual[1], -2.0);
    assert_eq!(ov.residual[2], 1.0);
    assert_eq!(ov.residual[7], 0.4);
}

#[test]
fn gain_actions_map_log_linearly_onto_their_ranges() {
    // Each half of [-1, 1] maps log-linearly onto [lo, 1] or [1, hi].
    let cfg = AgentConfig {
        mode: ActionMode::Gains,
        gain_range: [[0.5, 3.0], [0.25, 2.0], [0.01, 4.0]],
        ..AgentConfig::default()
    };
    let env = AgentEnv::new(cfg, &Scenario::paper()).unwrap();
    let ov = env.overrides(&[1.0, -1.0, 0.5]);
    assert!((ov.rho_1 - 3.5 * 3.0).abs() < 1e-12);
    assert!((ov.rho_2 - 3.0 * 0.25).abs() < 1e-12);
    assert!((ov.gamma_scale - 2.0).abs() < 1e-12);
    let ov = env.overrides(&[-0.5, 0.5, -0.5]);
    assert!((ov.rho_1 - 3.5 * 0.5f64.sqrt()).abs() < 1e-12);
    assert!((ov.rho_2 - 3.0 * 2f64.sqrt()).abs() < 1e-12);
    assert!((ov.gamma_scale - 0.1).abs() < 1e-12);
    let nominal = env.overrides(&[0.0, 0.0, 0.0]);
    assert_eq!(nominal, Overrides::nominal(&Scenario::paper().controller));
}

#[test]
fn observations_are_finite_bounded_and_start_with_the_initial_errors() {
    let sc = short(Scenario::randomized(), 1.0);
    let mut env = AgentEnv::new(AgentConfig::default(), &sc).unwrap();
    env.reset(3, None).unwrap();
    let mut obs = [0f32; OBS_DIM];
    env.observe(&mut obs);
    // q1 starts 1 rad from its reference: symlog(1 / 0.01) = ln(101).
    let (e1, _) = env.sim().true_errors();
    assert!((obs[6] as f64 - (1.0 + e1[6].abs() / 0.01).ln()).abs() < 1e-5);
    assert_eq!(obs[24], 1.0, "full time to go at t = 0");
    assert_eq!(obs[25], 0.0);
    assert_eq!(&obs[16..24], &[0.0; 8], "no estimate before the first step");
    while env.running() {
        env.step(&[0.3, -0.2, 0.1, 0.0, 0.0, 0.0, 0.1, -0.1])
            .unwrap();
        env.observe(&mut obs);
        assert!(obs
            .iter()
            .all(|x| x.is_finite() && x.abs() <= OBS_CLIP as f32));
    }
    assert!(
        (obs[24] - 2.0 / 3.0).abs() < 1e-6,
        "1 s of the 3 s to t_a gone"
    );
    assert_eq!(obs[25], 1.0);
}

#[test]
fn divergence_terminates_with_a_penalty_and_a_finite_observation() {
    let mut sc = short(Scenario::paper(), 2.0);
    sc.sim.max_abs_error = 0.5; // q1 starts 1 rad off: the first control update ends it
    let mut env = AgentEnv::new(AgentConfig::default(), &sc).unwrap();
    env.reset(0, None).unwrap();
    let o = env.step(&[0.0; 8]).unwrap();
    assert!(o.terminated && !o.truncated);
    assert!(o.reward < -100.0 && o.reward.is_finite());
    assert_eq!(
        env.termination(),
        Some(uam_env::Termination::ErrorBound),
        "error bound"
    );
    let mut obs = [0f32; OBS_DIM];
    env.observe(&mut obs);
    assert!(obs.iter().all(|x| x.is_finite()));
    assert!(matches!(
        env.step(&[0.0; 8]),
        Err(AgentError::NeedsReset(_))
    ));
}

#[test]
fn bad_actions_and_configs_name_the_field() {
    let sc = short(Scenario::paper(), 1.0);
    let mut env = AgentEnv::new(AgentConfig::default(), &sc).unwrap();
    assert!(matches!(
        env.step(&[0.0; 8]),
        Err(AgentError::NeedsReset(_))
    ));
    env.reset(0, None).unwrap();
    let mut a = [0.0; 8];
    a[3] = f64::NAN;
    match env.step(&a) {
        Err(AgentError::Input(e)) => assert_eq!(e.field(), "action[3]"),
        other => panic!("{other:?}"),
    }
    match env.step(&[0.0; 3]) {
        Err(AgentError::Input(e)) => assert_eq!(e.field(), "action"),
        other => panic!("{other:?}"),
    }
    for (cfg, field) in [
        (
            AgentConfig {
                agent_period: 0.0105,
                ..AgentConfig::default()
            },
            "agent_period",
        ),
        (
            AgentConfig {
                agent_period: -1.0,
                ..AgentConfig::default()
            },
            "agent_period",
        ),
        (
            AgentConfig {
                gain_range: [[0.5, 3.0], [1.5, 3.0], [0.1, 10.0]],
                ..AgentConfig::default()
            },
            "gain_range[1, 0]",
        ),
        (
            AgentConfig {
                gain_range: [[0.5, 3.0], [0.5, 3.0], [0.1, 0.9]],
                ..AgentConfig::default()
            },
            "gain_range[2, 1]",
        ),
        (
            AgentConfig {
                authority: Some([2.0, 2.0, 2.0, 0.4, 0.0, 0.4, 0.4, 0.4]),
                ..AgentConfig::default()
            },
            "authority[4]",
        ),
    ] {
        let err: ConfigError = AgentEnv::new(cfg, &sc).unwrap_err();
        assert_eq!(err.field(), field, "{err}");
    }
    let mut cfg = AgentConfig::default();
    cfg.reward_weights.eps2 = Some(f64::NAN);
    let err = AgentEnv::new(cfg, &sc).unwrap_err();
    assert_eq!(err.field(), "reward_weights.eps2");
}

fn action(k: usize, step: usize) -> [f64; 8] {
    let s = (k as f64 + 1.0) * 0.1 + step as f64 * 0.01;
    [s.sin(), s.cos(), 0.0, 0.1, -0.1, 0.0, 0.2 * s.sin(), 0.0]
}

#[test]
fn a_batch_is_its_members_stepped_alone_across_resets() {
    let sc = short(Scenario::randomized(), 0.25);
    let n = 5;
    let seeds: Vec<u64> = (0..n as u64).map(|k| 100 + k).collect();
    let next: Vec<u64> = (0..n as u64).map(|k| 200 + k).collect();
    // Same-step (SB3): 30 steps cross one episode end (25 steps) for every member.
    let mut batch = AgentBatch::new(AgentConfig::default(), &sc, n).unwrap();
    let mut b = BatchBuffers::new(n);
    batch.reset(&seeds, None, None, b.out(false)).unwrap();
    let mut singles: Vec<AgentEnv> = (0..n)
        .map(|k| {
            let mut e = AgentEnv::new(AgentConfig::default(), &sc).unwrap();
            e.reset(seeds[k], None).unwrap();
            e
        })
        .collect();
    for step in 0..30 {
        let acts: Vec<f64> = (0..n).flat_map(|k| action(k, step)).collect();
        let ended = batch
            .step(&acts, Autoreset::SameStep { seeds: &next }, b.out(true))
            .unwrap();
        assert_eq!(ended, if step == 24 { n } else { 0 }, "episodes ended");
        for (k, env) in singles.iter_mut().enumerate() {
            let o = env.step(&action(k, step)).unwrap();
            assert_eq!(b.reward[k], o.reward);
            assert_eq!(b.terminated[k], o.terminated);
            assert_eq!(b.truncated[k], o.truncated);
            let mut obs = [0f32; OBS_DIM];
            env.observe(&mut obs);
            let mut info = [0f64; INFO_LEN];
            env.info(&mut info);
            assert_eq!(&b.info[k * INFO_LEN..(k + 1) * INFO_LEN], &info[..]);
            if o.truncated {
                assert_eq!(step, 24);
                assert_eq!(&b.final_obs[k * OBS_DIM..(k + 1) * OBS_DIM], &obs[..]);
                let end = batch.take_end(k).expect("episode end recorded");
                assert_eq!(format!("{:?}", end.metrics), format!("{:?}", env.metrics()));
                assert!(batch.take_end(k).is_none(), "taken once");
                env.reset(next[k], None).unwrap();
                env.observe(&mut obs);
            }
            assert_eq!(
                &b.obs[k * OBS_DIM..(k + 1) * OBS_DIM],
                &obs[..],
                "step {step}"
            );
        }
    }
    // Next-step (Gymnasium): the flagged member is reset instead of stepped.
    let mut mask = vec![false; n];
    mask[2] = true;
    let acts: Vec<f64> = (0..n).flat_map(|k| action(k, 0)).collect();
    batch
        .step(
            &acts,
            Autoreset::NextStep {
                mask: &mask,
                seeds: &next,
            },
            b.out(false),
        )
        .unwrap();
    assert_eq!(batch.envs()[2].sim().steps_taken(), 0);
    assert_eq!(batch.envs()[2].seed(), next[2]);
    assert_eq!(b.reward[2], 0.0);
    assert_eq!(batch.envs()[1].sim().steps_taken(), 60);
}

#[test]
fn a_batch_writes_its_members_actuation_blocks_only_when_lent() {
    for (actuation, rotors) in [
        (ActuationConfig::hexarotor(), 6),
        (ActuationConfig::quadrotor(), 4),
    ] {
        let mut sc = short(Scenario::randomized(), 0.05);
        sc.actuation = actuation;
        let n = 3;
        let seeds: Vec<u64> = (0..n as u64).map(|k| 40 + k).collect();
        let mut batch = AgentBatch::new(AgentConfig::default(), &sc, n).unwrap();
        assert!(batch.actuated());
        // With rotors the observation has the actuation block and the action history.
        assert!(batch.obs_dim() > OBS_DIM);
        let mut b = BatchBuffers::with_obs_dim(n, batch.obs_dim());
        batch
            .reset(&seeds, None, None, b.out_with(false, true))
            .unwrap();
        // At reset: nothing commanded yet.
        assert!(b.actuation.iter().all(|&v| v == 0.0));
        let quad = i64::from(rotors == 4);
        assert_eq!(b.actuation_flags, [rotors as i64, quad, 0].repeat(n));
        let mut singles: Vec<AgentEnv> = (0..n)
            .map(|k| {
                let mut e = AgentEnv::new(AgentConfig::default(), &sc).unwrap();
                e.reset(seeds[k], None).unwrap();
                e
            })
            .collect();
        for step in 0..8 {
            let acts: Vec<f64> = (0..n).flat_map(|k| action(k, step)).collect();
            let lend = step % 2 == 0;
            b.actuation.fill(-1.0);
            let auto = Autoreset::SameStep { seeds: &seeds };
            batch.step(&acts, auto, b.out_with(true, lend)).unwrap();
            for (k, env) in singles.iter_mut().enumerate() {
                let o = env.step(&action(k, step)).unwrap();
                let row = &b.actuation[k * ACT_INFO_LEN..(k + 1) * ACT_INFO_LEN];
                if !lend {
                    assert!(row.iter().all(|&v| v == -1.0), "not lent: untouched");
                } else {
                    let mut block = [0f64; ACT_INFO_LEN];
                    let a = env.actuation_info(&mut block);
                    assert_eq!(row, &block[..]);
                    let flags = &b.actuation_flags[k * ACT_FLAGS..(k + 1) * ACT_FLAGS];
                    assert_eq!(flags, a.flags());
                    assert_eq!(a.rotors, rotors);
                    // Padding beyond the rotor count is zero; thrusts within the limits.
                    assert!(row[rotors..MAX_ROTORS].iter().all(|&v| v == 0.0));
                    assert!(row[..rotors]
                        .iter()
                        .all(|&v| (0.0..=sc.actuation.thrust_max_n).contains(&v)));
                    let att = &row[ACT_COMMANDED_ATTITUDE..];
                    assert_eq!(att.iter().any(|&v| v != 0.0), rotors == 4);
                    let cmd = &row[ACT_ROTOR_COMMAND..ACT_ROTOR_COMMAND + rotors];
                    assert_eq!(cmd, env.sim().rotor_commands());
                }
                let mut info = [0f64; INFO_LEN];
                env.info(&mut info);
                assert_eq!(&b.info[k * INFO_LEN..(k + 1) * INFO_LEN], &info[..]);
                // tau_applied (the last row) is what the plant received, not the command.
                assert_ne!(info[5 * NDOF..], info[4 * NDOF..5 * NDOF]);
                if o.truncated {
                    env.reset(seeds[k], None).unwrap();
                }
            }
        }
    }
    // The ideal plant: tau_applied is tau, and the batch is not actuated.
    let sc = short(Scenario::randomized(), 0.05);
    let mut env = AgentEnv::new(AgentConfig::default(), &sc).unwrap();
    env.reset(1, None).unwrap();
    env.step(&action(0, 0)).unwrap();
    let mut info = [0f64; INFO_LEN];
    env.info(&mut info);
    assert_eq!(info[5 * NDOF..], info[4 * NDOF..5 * NDOF]);
    assert!(!env.actuated() && !env.saturated());
    assert!(!AgentBatch::new(AgentConfig::default(), &sc, 2)
        .unwrap()
        .actuated());
}

#[test]
fn a_batch_checks_every_action_before_anything_moves() {
    let sc = short(Scenario::paper(), 1.0);
    let mut batch = AgentBatch::new(AgentConfig::default(), &sc, 3).unwrap();
    let mut b = BatchBuffers::new(3);
    let seeds = [0, 1, 2];
    batch.reset(&seeds, None, None, b.out(false)).unwrap();
    let mut acts = vec![0.0; 24];
    acts[2 * 8 + 5] = f64::INFINITY;
    let err = batch
        .step(&acts, Autoreset::SameStep { seeds: &seeds }, b.out(true))
        .unwrap_err();
    match err {
        AgentError::Input(e) => {
            assert_eq!(e.field(), "actions[2, 5]");
            assert_eq!(e.loc(), &Loc::root().key("actions").index(2).index(5));
        }
        other => panic!("{other:?}"),
    }
    assert!(batch.envs().iter().all(|e| e.sim().steps_taken() == 0));
    assert!(AgentBatch::new(AgentConfig::default(), &sc, 0).is_err());
    let err = batch
        .step(
            &acts[..8],
            Autoreset::SameStep { seeds: &seeds },
            b.out(true),
        )
        .unwrap_err();
    assert_eq!(err.category(), Category::Input);
    assert!(matches!(err, AgentError::Input(e) if e.field() == "actions"));
}

#[test]
fn replaying_the_recorded_actions_restores_the_episode_exactly() {
    let sc = short(Scenario::randomized(), 1.0);
    let mut env = AgentEnv::new(AgentConfig::default(), &sc).unwrap();
    env.set_recording(true);
    env.reset(11, None).unwrap();
    for step in 0..37 {
        env.step(&action(0, step)).unwrap();
    }
    let log = env.episode_actions().unwrap().to_vec();
    assert_eq!(log.len(), 37 * 8);
    let mut copy = AgentEnv::new(AgentConfig::default(), &sc).unwrap();
    copy.replay(11, None, &log).unwrap();
    assert_eq!(copy.sim().state(), env.sim().state());
    assert_eq!(
        format!("{:?}", copy.metrics()),
        format!("{:?}", env.metrics())
    );
    let (a, b) = (
        env.step(&action(0, 37)).unwrap(),
        copy.step(&action(0, 37)).unwrap(),
    );
    assert_eq!(a, b);
}

#[test]
fn a_reset_on_another_scenario_lasts_one_episode() {
    let sc = short(Scenario::randomized(), 0.1);
    let paper = short(Scenario::paper(), 0.2);
    let mut env = AgentEnv::new(AgentConfig::default(), &sc).unwrap();
    let (r, steps) = {
        env.reset(5, Some(&paper)).unwrap();
        let mut n = 0;
        while env.running() {
            env.step(&[0.0; 8]).unwrap();
            n += 1;
        }
        (n, env.sim().steps_taken())
    };
    assert_eq!((r, steps), (20, 200));
    let (_, steps) = run_agent(&mut env, 5, &[0.0; 8]);
    assert_eq!(steps, 100, "back on the base scenario");
}

#[test]
fn scenarios_round_trip_through_json_bit_for_bit() {
    // The Python layer builds scenarios as JSON: parsing must give back the same numbers.
    for sc in [Scenario::paper(), Scenario::randomized()] {
        let back = Scenario::from_json_str(&sc.to_json_string().unwrap()).unwrap();
        assert_eq!(back, sc);
    }
}
