//! `uam-survival`: a cell of its CSV is the direct `Sim` run of the same settings, bit for
//! bit, and bad grids are refused with a message naming the flag.

use std::process::Command;

use uam_env::actuation::ActuationModel;
use uam_env::{EstimatorKind, Overrides, Scenario, Sim, STATE_NAMES};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_uam-survival"))
}

/// Parses a CSV float as written by `{}` (shortest round trip; `NaN` for undefined).
fn num(s: &str) -> f64 {
    s.parse().unwrap_or_else(|e| panic!("{s}: {e}"))
}

fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

/// Runs the bin with `args` and `--csv`, and checks every CSV row against the direct run
/// of `expected[i] = (scenario, seed, gamma_scale, rho_scale)`, bit for bit.
fn check_against_direct_runs(tag: &str, args: &[&str], expected: &[(Scenario, u64, f64, f64)]) {
    let dir = std::env::temp_dir().join(format!("uam-survival-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("cells.csv");
    let out = bin().args(args).arg("--csv").arg(&csv).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), expected.len());
    let mut lasted = 0;
    for (k, (r, (sc, seed, gamma_scale, rho_scale))) in rows.iter().zip(expected).enumerate() {
        assert_eq!(num(r[col("gamma_scale")]), *gamma_scale, "row {k}");
        assert_eq!(num(r[col("rho_scale")]), *rho_scale, "row {k}");
        assert_eq!(r[col("seed")], seed.to_string(), "row {k}");
        let mut ov = Overrides::nominal(&sc.controller);
        ov.gamma_scale = *gamma_scale;
        ov.rho_1 *= rho_scale;
        ov.rho_2 *= rho_scale;
        let m = Sim::with_seed(sc, *seed).unwrap().run(&ov, |_| {}).unwrap();
        assert!(same(num(r[col("t_end")]), m.t_end), "row {k}: t_end");
        assert_eq!(
            r[col("terminated")],
            m.terminated.map(|t| t.as_str()).unwrap_or(""),
            "row {k}"
        );
        for s in STATE_NAMES {
            let c = num(r[col(&format!("ss_rmse_{s}"))]);
            assert!(same(c, m.steady_state_rmse[s]), "row {k}: ss_rmse_{s}");
        }
        let sat = r[col("saturation_fraction")];
        match m.actuator_saturation_fraction {
            Some(f) => assert!(same(num(sat), f), "row {k}: saturation"),
            None => assert_eq!(sat, "", "row {k}: saturation"),
        }
        lasted += usize::from(m.terminated.is_none());
    }
    // Some rows must last past t_a, or the steady-state columns were not compared.
    assert!(lasted > 0, "{tag}: every run ended early");
}

#[test]
fn hexarotor_cells_equal_direct_runs() {
    // 4 s: past t_a = 3, so the steady-state figures exist for the runs that last.
    let args = [
        "--actuation",
        "hexarotor",
        "--start",
        "reference",
        "--motor-tau",
        "0,0.001",
        "--servo-tau",
        "0",
        "--latency",
        "0",
        "--s-hold",
        "0.2",
        "--gamma-scale",
        "1,0.3",
        "--estimators",
        "kfri",
        "--duration",
        "4",
    ];
    let mut expected = Vec::new();
    for motor_tau in [0.0, 0.001] {
        for gamma_scale in [1.0, 0.3] {
            // The same cell built by hand.
            let mut sc = Scenario::paper().with_estimator(EstimatorKind::Kfri);
            sc.sim.duration = 4.0;
            sc.controller.s_hold = 0.2;
            sc.actuation.model = ActuationModel::Hexarotor;
            sc.actuation.motor_time_constant_s = motor_tau;
            sc.actuation.servo_time_constant_s = 0.0;
            let r0 = sc.reference.eval(0.0);
            for i in 0..8 {
                sc.initial.xi[i] = r0.xi[i];
                sc.initial.xi_dot[i] = r0.xi_dot[i];
            }
            expected.push((sc, 0, gamma_scale, 1.0));
        }
    }
    check_against_direct_runs("hexa", &args, &expected);
}

#[test]
fn seeded_cells_equal_direct_runs() {
    let args = [
        "--actuation",
        "ideal",
        "--latency",
        "0.002",
        "--s-hold",
        "0.5",
        "--gamma-scale",
        "0.1",
        "--estimators",
        "tsk,kfri",
        "--seeds",
        "3-4",
        "--duration",
        "4",
    ];
    let mut expected = Vec::new();
    // Tables (estimator) outermost, the seeds innermost.
    for kind in [EstimatorKind::Tsk, EstimatorKind::Kfri] {
        for seed in [3, 4] {
            let mut sc = Scenario::randomized().with_estimator(kind);
            sc.sim.duration = 4.0;
            sc.controller.s_hold = 0.5;
            sc.sensing.latency_s = 0.002;
            expected.push((sc, seed, 0.1, 1.0));
        }
    }
    check_against_direct_runs("seeds", &args, &expected);
}

#[test]
fn level_cells_equal_direct_runs() {
    // The level's own lags and latency, except the actuation axis given on the command line
    // (the ideal cell lasts, so the steady-state columns are compared).
    let args = [
        "--level",
        "actuated",
        "--actuation",
        "ideal,hexarotor",
        "--rho-scale",
        "0.5",
        "--s-hold",
        "1",
        "--gamma-scale",
        "0.1",
        "--estimators",
        "kfri",
        "--seeds",
        "2",
        "--duration",
        "4",
    ];
    let mut expected = Vec::new();
    for model in [ActuationModel::Ideal, ActuationModel::Hexarotor] {
        let mut sc = Scenario::preset("actuated")
            .unwrap()
            .with_estimator(EstimatorKind::Kfri);
        sc.sim.duration = 4.0;
        sc.controller.s_hold = 1.0;
        if model == ActuationModel::Ideal {
            // The ideal plant has one lag row (zero), as without a level.
            sc.actuation.motor_time_constant_s = 0.0;
            sc.actuation.servo_time_constant_s = 0.0;
        }
        sc.actuation.model = model;
        expected.push((sc, 2, 0.1, 0.5));
    }
    check_against_direct_runs("level", &args, &expected);
}

#[test]
fn bad_grids_are_refused_naming_the_flag() {
    for (args, needle) in [
        (&["--seeds", "5-2"][..], "--seeds"),
        (&["--gamma-scale", "1,x"][..], "--gamma-scale"),
        (&["--actuation", "tricopter"][..], "--actuation"),
        (&["--start", "middle"][..], "--start"),
        (&["--level", "windy"][..], "--level"),
        (&["--rho-scale", "a"][..], "--rho-scale"),
        (&["--estimators", "pid"][..], "pid"),
        (&["--latency"][..], "needs a value"),
        // Validation of the scenario (latency not a multiple of the 1-ms control period).
        (
            &[
                "--actuation",
                "ideal",
                "--estimators",
                "oracle",
                "--latency",
                "0.0015",
            ][..],
            "sensing.latency_s",
        ),
        // A negative Gamma scale is refused by Overrides::validate.
        (
            &[
                "--actuation",
                "ideal",
                "--estimators",
                "oracle",
                "--gamma-scale",
                "-1",
            ][..],
            "gamma_scale",
        ),
    ] {
        let out = bin().args(args).output().unwrap();
        assert!(!out.status.success(), "{args:?} was accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}
