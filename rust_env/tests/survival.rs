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

#[test]
fn csv_cells_equal_direct_runs() {
    let dir = std::env::temp_dir().join(format!("uam-survival-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("cells.csv");
    // 4 s: past t_a = 3, so the steady-state figures exist for the runs that last.
    let out = bin()
        .args([
            "--actuation",
            "hexarotor",
            "--start",
            "reference",
            "--motor-tau",
            "0,0.002",
            "--servo-tau",
            "0",
            "--latency",
            "0.001",
            "--s-hold",
            "0.2",
            "--gamma-scale",
            "1,0.3",
            "--estimators",
            "kfri",
            "--seeds",
            "3-4",
            "--duration",
            "4",
            "--csv",
        ])
        .arg(&csv)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    // motor tau (2) x Gamma (2) x seeds (2), in grid order with the seeds innermost.
    assert_eq!(rows.len(), 8);
    let mut k = 0;
    for motor_tau in [0.0, 0.002] {
        for gamma_scale in [1.0, 0.3] {
            for seed in [3u64, 4] {
                let r = &rows[k];
                k += 1;
                assert_eq!(num(r[col("motor_tau_s")]), motor_tau);
                assert_eq!(num(r[col("gamma_scale")]), gamma_scale);
                assert_eq!(r[col("seed")], seed.to_string());
                // The same cell built by hand.
                let mut sc = Scenario::randomized().with_estimator(EstimatorKind::Kfri);
                sc.sim.duration = 4.0;
                sc.controller.s_hold = 0.2;
                sc.sensing.latency_s = 0.001;
                sc.actuation.model = ActuationModel::Hexarotor;
                sc.actuation.motor_time_constant_s = motor_tau;
                sc.actuation.servo_time_constant_s = 0.0;
                let r0 = sc.reference.eval(0.0);
                for i in 0..8 {
                    sc.initial.xi[i] = r0.xi[i];
                    sc.initial.xi_dot[i] = r0.xi_dot[i];
                }
                let mut ov = Overrides::nominal(&sc.controller);
                ov.gamma_scale = gamma_scale;
                let m = Sim::with_seed(&sc, seed).unwrap().run(&ov, |_| {}).unwrap();
                assert!(same(num(r[col("t_end")]), m.t_end), "row {k}: t_end");
                assert_eq!(
                    r[col("terminated")],
                    m.terminated.map(|t| t.as_str()).unwrap_or("")
                );
                for s in STATE_NAMES {
                    let c = num(r[col(&format!("ss_rmse_{s}"))]);
                    assert!(same(c, m.steady_state_rmse[s]), "row {k}: ss_rmse_{s}");
                }
                let sat = num(r[col("saturation_fraction")]);
                assert!(same(sat, m.actuator_saturation_fraction.unwrap()));
            }
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_grids_are_refused_naming_the_flag() {
    for (args, needle) in [
        (&["--seeds", "5-2"][..], "--seeds"),
        (&["--gamma-scale", "1,x"][..], "--gamma-scale"),
        (&["--actuation", "tricopter"][..], "--actuation"),
        (&["--start", "middle"][..], "--start"),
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
