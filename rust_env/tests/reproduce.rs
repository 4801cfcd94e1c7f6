//! The library reproduction (behind `uam-reproduce` and `_core.reproduce`) against direct
//! `Sim` runs of the same scenario, its CSV against its trace, Table I against its metrics, and
//! its refusals.

use std::path::PathBuf;

use uam_env::reproduce::{self, Options, ReproduceError, Reproduction, Trace, DECIMATE};
use uam_env::sim::ControlRecord;
use uam_env::{EstimatorKind, Overrides, Scenario, Sim, STATE_NAMES};

const ALL: [EstimatorKind; 4] = [
    EstimatorKind::Kfri,
    EstimatorKind::Tsk,
    EstimatorKind::None,
    EstimatorKind::Oracle,
];

fn short(duration: f64) -> Options {
    Options {
        duration: Some(duration),
        estimators: ALL.to_vec(),
        ..Options::default()
    }
}

fn reproduce_short() -> Reproduction {
    reproduce::run(Scenario::paper(), &short(4.0)).expect("the paper scenario runs")
}

fn json<T: serde::Serialize>(v: &T) -> serde_json::Value {
    serde_json::to_value(v).expect("serialisable") // NaN becomes null, so NaN == NaN here
}

/// A scratch directory of this test process.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("uam-reproduce-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn each_run_is_a_direct_sim_run_decimated() {
    let rep = reproduce_short();
    let mut sc = Scenario::paper();
    sc.sim.duration = 4.0;
    assert_eq!(rep.scenario, sc);
    assert_eq!(rep.runs.len(), ALL.len());
    for (run, kind) in rep.runs.iter().zip(ALL) {
        assert_eq!(run.kind, kind);
        let sc = sc.clone().with_estimator(kind);
        let mut sim = Sim::new(&sc).unwrap();
        let mut records: Vec<ControlRecord> = Vec::new();
        let m = sim
            .run(&Overrides::nominal(&sc.controller), |r| records.push(*r))
            .unwrap();
        assert_eq!(json(&run.metrics), json(&m), "{kind:?}");
        let kept: Vec<_> = records.iter().step_by(DECIMATE).collect();
        let tr = &run.trace;
        assert_eq!(tr.len(), kept.len());
        for (i, r) in kept.iter().enumerate() {
            // Row i is control update 10 i, at physics step 10 i (control_divisor 1).
            assert_eq!(tr.t[i], (DECIMATE * i) as f64 * sc.sim.dt);
            assert_eq!(tr.t[i], r.t);
            assert_eq!(tr.xi[i], r.state.xi);
            assert_eq!(tr.xi_d[i], sc.reference.eval(r.t).xi);
            assert_eq!(tr.d[i], r.d);
            assert_eq!(tr.d_hat[i], r.d_hat);
            assert_eq!(tr.tau[i], r.tau);
            assert_eq!(tr.rules[i], r.rule_count);
        }
        let rules = sim.estimator().rule_base_json();
        assert_eq!(
            run.rule_base.as_ref(),
            Some(&rules).filter(|v| !v.is_null())
        );
        // Only the TSK-based estimators have a rule base.
        assert_eq!(
            run.rule_base.is_some(),
            matches!(kind, EstimatorKind::Kfri | EstimatorKind::Tsk)
        );
    }
    // 4 s at 1 ms: 4000 updates, 400 rows, unless the run diverged (`none` does, before t_a).
    assert_eq!(rep.run_of(EstimatorKind::Kfri).unwrap().trace.len(), 400);
    let none = &rep.run_of(EstimatorKind::None).unwrap().metrics;
    assert!(none.terminated.is_some() && none.t_end < 3.0);
}

#[test]
fn the_csv_holds_the_trace_to_nine_digits() {
    let rep = reproduce_short();
    let tr: &Trace = &rep.run_of(EstimatorKind::Kfri).unwrap().trace;
    let csv = tr.to_csv();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 1 + 5 * 8 + 1);
    assert_eq!((header[0], header[1], header[41]), ("t", "xi_x", "rules"));
    assert_eq!(header[9], format!("xi_d_{}", STATE_NAMES[0]));
    assert_eq!(header[40], "tau_q2");
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), tr.len());
    for (i, row) in rows.iter().enumerate() {
        let v: Vec<&str> = row.split(',').collect();
        assert_eq!(v[0].parse::<f64>().unwrap(), tr.t[i]); // shortest round-trip form
        for (g, group) in tr.groups().iter().enumerate() {
            for k in 0..8 {
                let x = group[i][k];
                let parsed: f64 = v[1 + 8 * g + k].parse().unwrap();
                // 1 + 9 significant digits: relative error below 5e-10.
                assert!((parsed - x).abs() <= 5e-10 * x.abs(), "{parsed} vs {x}");
            }
        }
        assert_eq!(v[41].parse::<usize>().unwrap(), tr.rules[i]);
    }
}

#[test]
fn table_i_puts_our_metrics_beside_the_papers() {
    let rep = reproduce_short();
    let table = rep.table_i().expect("K-FRI and TSK ran");
    let kfri = &rep.run_of(EstimatorKind::Kfri).unwrap().metrics;
    let tsk = &rep.run_of(EstimatorKind::Tsk).unwrap().metrics;
    let rows: Vec<Vec<&str>> = table
        .lines()
        .skip(2)
        .take(8)
        .map(|l| l.trim_matches('|').split('|').map(str::trim).collect())
        .collect();
    for (row, (name, paper)) in rows.iter().zip(reproduce::PAPER_TABLE_I) {
        let unit = if ["x", "y", "z"].contains(&name) {
            "cm"
        } else {
            "rad"
        };
        assert_eq!(row[0], format!("{name} ({unit})"));
        let (kr, tr) = (kfri.steady_state_rmse[name], tsk.steady_state_rmse[name]);
        let cell = |s: &str| s.parse::<f64>().unwrap();
        assert!((cell(row[1]) - kr).abs() <= 5e-5);
        assert!((cell(row[3]) - tr).abs() <= 5e-5);
        assert!((cell(row[5]) - kfri.steady_state_std[name]).abs() <= 5e-5);
        assert!((cell(row[7]) - tsk.steady_state_std[name]).abs() <= 5e-5);
        assert_eq!(
            [cell(row[2]), cell(row[6]), cell(row[4]), cell(row[8])],
            paper
        );
        // The lower of the two, by (high - low) / high.
        let (who, by) = if kr < tr {
            ("K-FRI", (tr - kr) / tr)
        } else {
            ("TSK", (kr - tr) / kr)
        };
        assert_eq!(row[9], format!("{who} by {:.0} %", 100.0 * by));
    }
    assert!(table.ends_with(&format!(
        "Rules added by K-FRI: {} (paper: 1056). Neither run terminated.\n",
        kfri.rules_added
    )));
    // Without both runs there is nothing to compare.
    let tsk_only = Options {
        estimators: vec![EstimatorKind::Tsk],
        ..short(0.5)
    };
    assert!(reproduce::run(Scenario::paper(), &tsk_only)
        .unwrap()
        .table_i()
        .is_none());
}

#[test]
fn an_early_end_is_said_in_words() {
    // At s_hold = 2 the reference diverges at about 4 s (README's sweep).
    let opts = Options {
        s_hold: Some(2.0),
        ..short(8.0)
    };
    let rep = reproduce::run(Scenario::paper(), &opts).unwrap();
    let tsk = &rep.run_of(EstimatorKind::Tsk).unwrap().metrics;
    assert!(tsk.terminated.is_some() && tsk.t_end < 8.0);
    let table = rep.table_i().unwrap();
    assert!(table.contains(&format!(
        "K-FRI ran to the end; TSK terminated at {:.3} s (attitude_singularity).",
        tsk.t_end
    )));
    let lines = rep.report_lines();
    assert!(lines[1].starts_with("   tsk: t_end") && lines[1].contains("(attitude_singularity)"));
    assert!(lines[0].contains("not terminated"));
    for text in lines.iter().chain([&table]) {
        assert!(!text.contains("Some(") && !text.contains("None") && !text.contains("NaN"));
    }
}

#[test]
fn write_outputs_writes_the_returned_values() {
    let rep = reproduce_short();
    let dir = scratch("write");
    let written = reproduce::write_outputs(&dir, &rep).unwrap();
    let names: Vec<String> = written
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "table_i.md",
            "kfri.csv",
            "kfri_rules.json",
            "tsk.csv",
            "tsk_rules.json",
            "none.csv",
            "oracle.csv",
            "summary.json"
        ]
    );
    let read = |n: &str| std::fs::read_to_string(dir.join(n)).unwrap();
    assert_eq!(read("table_i.md"), rep.table_i().unwrap());
    assert_eq!(read("kfri.csv"), rep.runs[0].trace.to_csv());
    // Compared as text: serde_json's default float parser may miss the last bit.
    assert_eq!(read("summary.json"), rep.summary_json().unwrap());
    let summary: serde_json::Value = serde_json::from_str(&read("summary.json")).unwrap();
    assert_eq!(
        summary["kfri"]["rules_added"],
        rep.runs[0].metrics.rules_added
    );
    assert_eq!(summary["meta"]["scenario"]["sim"]["duration"], 4.0);
    let rules = rep.runs[1].rule_base.as_ref().unwrap();
    assert_eq!(
        read("tsk_rules.json"),
        serde_json::to_string(rules).unwrap()
    );
    assert_eq!(rules["rule_count"], 25);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn scenario_files_load_as_toml_or_json() {
    let dir = scratch("files");
    std::fs::create_dir_all(&dir).unwrap();
    let mut sc = Scenario::paper();
    sc.controller.t_a = 1.5;
    let (toml, json) = (dir.join("s.toml"), dir.join("s.json"));
    std::fs::write(&toml, sc.to_toml_string().unwrap()).unwrap();
    std::fs::write(&json, sc.to_json_string().unwrap()).unwrap();
    assert_eq!(reproduce::load_scenario_file(&toml).unwrap(), sc);
    assert_eq!(reproduce::load_scenario_file(&json).unwrap(), sc);
    std::fs::write(&json, "{\"sim\": {\"dt\": -1}}").unwrap();
    match reproduce::load_scenario_file(&json) {
        Err(ReproduceError::Config(e)) => assert_eq!(e.field(), "sim.dt"),
        other => panic!("{other:?}"),
    }
    let missing = dir.join("missing.toml");
    match reproduce::load_scenario_file(&missing) {
        Err(e @ ReproduceError::Io { .. }) => assert!(e.to_string().contains("missing.toml")),
        other => panic!("{other:?}"),
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_settings_are_errors_naming_the_field() {
    let field = |opts: Options| match reproduce::run(Scenario::paper(), &opts) {
        Err(ReproduceError::Config(e)) => e.field().to_string(),
        other => panic!("{other:?}"),
    };
    assert_eq!(field(short(-1.0)), "sim.duration");
    assert_eq!(field(short(f64::NAN)), "sim.duration");
    // A valid scenario, but 2e7 trace rows: refused before it runs.
    assert_eq!(field(short(2e5)), "sim.duration");
    assert_eq!(
        field(Options {
            s_hold: Some(-0.5),
            ..short(1.0)
        }),
        "controller.s_hold"
    );
    for estimators in [vec![], vec![EstimatorKind::Tsk, EstimatorKind::Tsk]] {
        assert_eq!(
            field(Options {
                estimators,
                ..short(1.0)
            }),
            "estimators"
        );
    }
    let e = reproduce::parse_estimator("fuzzy").unwrap_err();
    assert_eq!(e.field(), "estimators");
    assert!(e.to_string().contains("allowed kfri, tsk, none, oracle"));
    assert_eq!(
        reproduce::parse_post_ta("later").unwrap_err().field(),
        "controller.post_ta"
    );
    assert_eq!(
        ALL.map(|k| reproduce::parse_estimator(k.as_str()).unwrap()),
        ALL
    );
}
