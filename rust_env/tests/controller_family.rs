//! The controller family's settings: selection by `controller.law`, old scenario text still
//! reads (and a paper scenario writes as before), bad gains and unknown laws are errors
//! naming the field, the gains action on a non-paper law, the residual on any law, and the
//! geometric cascade's witness flights on the hexarotor levels.

use uam_env::agent::{ActionMode, AgentConfig, AgentEnv};
use uam_env::controller::{Law, PdGains};
use uam_env::{EstimatorKind, Overrides, Scenario, Sim, Vec8};

#[test]
fn law_is_selected_by_name_and_defaults_to_the_papers() {
    let sc = Scenario::from_toml_str("[controller]\nrho_1 = 2.0\n").unwrap();
    assert_eq!(sc.controller.law, Law::Paper);
    assert_eq!(sc.controller.rho_1, 2.0);
    for law in Law::ALL {
        let text = format!("{{\"controller\": {{\"law\": \"{}\"}}}}", law.as_str());
        let sc = Scenario::from_json_str(&text).unwrap();
        assert_eq!(sc.controller.law, law);
        assert_eq!(Sim::new(&sc).unwrap().scenario().controller.law, law);
    }
    let sc = Scenario::from_toml_str(
        "[controller]\nlaw = \"pd\"\n[controller.pd]\nomega = [1, 2, 3, 4, 5, 6, 7, 8]\n",
    )
    .unwrap();
    assert_eq!(
        sc.controller.pd.omega,
        [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]
    );
    assert_eq!(sc.controller.pd.zeta, PdGains::default().zeta);
}

/// A paper scenario's text has no `law`, `pd` or `geometric` key (what it wrote before the
/// family existed); a PD scenario's round-trips through TOML and JSON.
#[test]
fn paper_scenarios_write_as_before_and_others_round_trip() {
    for name in uam_env::PRESETS {
        let text = Scenario::preset(name).unwrap().to_json_string().unwrap();
        for key in ["\"law\"", "\"pd\"", "\"geometric\""] {
            assert!(!text.contains(key), "{name}: {key} written");
        }
    }
    let mut sc = Scenario::preset("realistic").unwrap();
    sc.controller.law = Law::Pd;
    sc.controller.pd.ki[6] = 2.5;
    sc.controller.geometric.attitude_omega = 9.0;
    let back = Scenario::from_json_str(&sc.to_json_string().unwrap()).unwrap();
    assert_eq!(back, sc);
    let back = Scenario::from_toml_str(&sc.to_toml_string().unwrap()).unwrap();
    assert_eq!(back, sc);
}

#[test]
fn unknown_law_and_bad_gains_name_the_field() {
    let err = Scenario::from_json_str("{\"controller\": {\"law\": \"lqr\"}}").unwrap_err();
    assert_eq!(err.field(), "controller.law", "{err}");
    let msg = err.to_string();
    for law in ["paper", "pd", "geometric"] {
        assert!(msg.contains(law), "{msg} does not name {law}");
    }
    let cases = [
        (
            "{\"controller\": {\"pd\": {\"omega\": [6, -1, 6, 20, 20, 20, 12, 12]}}}",
            "controller.pd.omega[1]",
            "(0, inf)",
        ),
        (
            "{\"controller\": {\"pd\": {\"zeta\": [1, 1, 1, 1, 0, 1, 1, 1]}}}",
            "controller.pd.zeta[4]",
            "(0, inf)",
        ),
        (
            "{\"controller\": {\"pd\": {\"ki\": [0, 0, 0, 0, 0, 0, 0, -2]}}}",
            "controller.pd.ki[7]",
            "[0, inf)",
        ),
        (
            "{\"controller\": {\"pd\": {\"integral_limit\": [-1, 0, 0, 0, 0, 0, 0, 0]}}}",
            "controller.pd.integral_limit[0]",
            "[0, inf)",
        ),
        (
            "{\"controller\": {\"geometric\": {\"attitude_omega\": -3}}}",
            "controller.geometric.attitude_omega",
            "(0, inf)",
        ),
        (
            "{\"controller\": {\"geometric\": {\"joint_zeta\": 0}}}",
            "controller.geometric.joint_zeta",
            "(0, inf)",
        ),
    ];
    for (text, field, allowed) in cases {
        let err = Scenario::from_json_str(text).unwrap_err();
        assert_eq!(err.field(), field, "{text}: {err}");
        assert!(err.to_string().contains(allowed), "{err}");
    }
    let err = Scenario::from_json_str("{\"controller\": {\"pd\": {\"kp\": 3}}}").unwrap_err();
    assert_eq!(err.field(), "controller.pd.kp", "{err}");
    assert!(err.to_string().contains("omega"), "{err}");
    let err = Scenario::from_json_str("{\"controller\": {\"pd\": {\"predict_latency\": 1}}}")
        .unwrap_err();
    assert_eq!(err.field(), "controller.pd.predict_latency", "{err}");
    let bad = Overrides {
        stiffness_scale: -1.0,
        ..Overrides::nominal(&Default::default())
    };
    assert_eq!(
        bad.validate().unwrap_err().field(),
        "overrides.stiffness_scale"
    );
}

/// `UAMGains-v0` on the PD and the geometric law: the first two factors become the
/// stiffness and damping multipliers (the paper's `rho` untouched), the third the `Gamma`
/// scale; the zero action is the nominal law; a stiffer action changes the flight.
#[test]
fn gains_action_scales_stiffness_and_damping_of_the_other_laws() {
    for law in [Law::Pd, Law::Geometric] {
        let mut sc = Scenario::paper().started_on_reference();
        sc.controller.law = law;
        sc.sim.duration = 0.5;
        let cfg = AgentConfig {
            mode: ActionMode::Gains,
            gain_range: [[0.5, 3.0], [0.25, 2.0], [0.01, 4.0]],
            ..AgentConfig::default()
        };
        let env = AgentEnv::new(cfg, &sc).unwrap();
        let ov = env.overrides(&[1.0, -1.0, 0.5]);
        assert_eq!((ov.stiffness_scale, ov.damping_scale), (3.0, 0.25));
        assert!((ov.gamma_scale - 2.0).abs() < 1e-12);
        assert_eq!(
            (ov.rho_1, ov.rho_2),
            (sc.controller.rho_1, sc.controller.rho_2)
        );
        assert_eq!(env.overrides(&[0.0; 3]), Overrides::nominal(&sc.controller));
        let run = |ov: &Overrides| {
            let mut sim = Sim::new(&sc).unwrap();
            sim.run(ov, |_| {}).unwrap();
            *sim.state()
        };
        assert_ne!(
            run(&ov),
            run(&Overrides::nominal(&sc.controller)),
            "{law:?}"
        );
    }
}

/// The residual adds to every law's `tau` (ideal actuation: the command sent); the
/// geometric law's desired force carries its position rows (which become the thrust and the
/// attitude command).
#[test]
fn residual_adds_to_every_laws_command() {
    for law in Law::ALL {
        let mut sc = Scenario::paper()
            .started_on_reference()
            .with_estimator(EstimatorKind::None);
        sc.controller.law = law;
        let nominal = Overrides::nominal(&sc.controller);
        let residual = Vec8::from([0.3, -0.2, 0.1, 0.02, -0.01, 0.03, 0.04, -0.05]);
        let with = Overrides {
            residual,
            ..nominal
        };
        let rec = |ov: &Overrides| {
            let mut sim = Sim::new(&sc).unwrap();
            sim.step(1, ov).unwrap();
            *sim.last_control().unwrap()
        };
        let (a, b) = (rec(&with), rec(&nominal));
        if law == Law::Geometric {
            let gap = a.attitude_command.unwrap().force - b.attitude_command.unwrap().force;
            for k in 0..3 {
                assert!((gap[k] - residual[k]).abs() < 1e-12, "f_d[{k}]: {}", gap[k]);
            }
        } else {
            let gap = a.tau - b.tau;
            for k in 0..8 {
                assert!(
                    (gap[k] - residual[k]).abs() < 1e-12,
                    "{law:?}[{k}]: {}",
                    gap[k]
                );
            }
        }
    }
}

/// The geometric cascade with no estimator flies the whole 40-s episode of the hexarotor
/// levels (thrust along body z only: no lateral body force).
#[test]
fn geometric_flies_realistic_and_actuated_without_an_estimator() {
    for level in ["realistic", "actuated"] {
        for seed in [0, 3] {
            let mut sc = Scenario::preset(level)
                .unwrap()
                .with_estimator(EstimatorKind::None);
            sc.controller.law = Law::Geometric;
            let mut sim = Sim::with_seed(&sc, seed).unwrap();
            let m = sim
                .run(&Overrides::nominal(&sc.controller), |_| {})
                .unwrap();
            assert_eq!(m.terminated, None, "{level} seed {seed}: t_end {}", m.t_end);
            let x = m.steady_state_rmse["x"];
            assert!(x < 20.0, "{level} seed {seed}: x RMSE {x} cm");
        }
    }
}
