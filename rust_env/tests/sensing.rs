//! Sensing between plant and controller: latency exact to the control period, constant bias,
//! validation, and the ideal sensor reproducing today's runs bit for bit.

use uam_env::plant::State;
use uam_env::sensing::{SensingConfig, Sensor};
use uam_env::{Overrides, Scenario, Sim};

/// (true state, measured state) at every control update.
fn records(sc: &Scenario) -> Vec<(State, State)> {
    let mut sim = Sim::new(sc).unwrap();
    let mut v = Vec::new();
    sim.run(&Overrides::nominal(&sc.controller), |r| {
        v.push((r.state, r.measured))
    })
    .unwrap();
    v
}

#[test]
fn the_controller_sees_the_true_state_delayed_by_exactly_latency_s() {
    for (divisor, latency, delay) in [(1u32, 0.005, 5usize), (2, 0.004, 2), (1, 0.001, 1)] {
        // (The paper's K-FRI loop does not survive 5 ms of latency, see the README; the
        // estimator-free controller does.)
        let mut sc = Scenario::paper().with_estimator(uam_env::EstimatorKind::None);
        sc.sim.duration = 0.5;
        sc.sim.control_divisor = divisor;
        sc.sensing.latency_s = latency;
        let rec = records(&sc);
        let period = sc.sim.dt * divisor as f64;
        assert_eq!(delay as f64 * period, latency);
        assert_eq!(rec.len(), 500 / divisor as usize, "the run survived");
        for (k, (_, measured)) in rec.iter().enumerate() {
            // Before the latency has elapsed: the first measurement, the state at t = 0.
            let seen = rec[k.saturating_sub(delay)].0;
            assert_eq!(*measured, seen, "update {k} (latency {latency})");
        }
        // The delay really changes what happens (the true states differ from a
        // latency-free run).
        let mut ideal = sc.clone();
        ideal.sensing = SensingConfig::default();
        let r0 = records(&ideal);
        assert!(r0.iter().zip(&rec).any(|(a, b)| a.0 != b.0));
        assert!(r0.iter().all(|(s, m)| s == m), "ideal: measured == true");
    }
}

#[test]
fn the_ring_buffer_returns_the_measurement_of_delay_updates_ago() {
    let cfg = SensingConfig {
        latency_s: 0.003,
        ..Default::default()
    };
    let mut s = Sensor::new(&cfg, 1e-3).unwrap();
    assert_eq!(s.delay_updates(), 3);
    let state = |k: usize| {
        let mut st = State::default();
        st.xi[0] = k as f64;
        st
    };
    for k in 0..20 {
        let out = s.measure(state(k));
        assert_eq!(out.xi[0], k.saturating_sub(3) as f64, "k = {k}");
    }
    s.reset();
    assert_eq!(s.measure(state(100)).xi[0], 100.0);
    assert!(
        Sensor::new(&SensingConfig::default(), 1e-3).is_none(),
        "ideal"
    );
}

#[test]
fn a_constant_bias_is_added_to_the_measurement() {
    let mut sc = Scenario::paper();
    sc.sim.duration = 0.2;
    sc.sensing.bias_xi = [0.01, -0.02, 0.0, 0.001, 0.0, 0.0, 0.05, 0.0];
    sc.sensing.bias_xi_dot[2] = 0.1;
    for (t, m) in records(&sc) {
        for k in 0..8 {
            assert_eq!(m.xi[k], t.xi[k] + sc.sensing.bias_xi[k]);
            assert_eq!(m.xi_dot[k], t.xi_dot[k] + sc.sensing.bias_xi_dot[k]);
        }
    }
}

#[test]
fn a_latency_that_is_not_a_multiple_of_the_control_period_is_rejected() {
    for (divisor, latency) in [
        (1u32, 0.0015),
        (2, 0.003),
        (1, -0.001),
        (1, 2.0),
        (1, f64::NAN),
    ] {
        let mut sc = Scenario::paper();
        sc.sim.control_divisor = divisor;
        sc.sensing.latency_s = latency;
        let err = Sim::new(&sc).expect_err("invalid latency");
        assert_eq!(err.field(), "sensing.latency_s", "{err}");
    }
    let mut sc = Scenario::paper();
    sc.sensing.bias_xi[3] = f64::INFINITY;
    assert_eq!(sc.validate().unwrap_err().field(), "sensing.bias_xi[3]");
    let err = Scenario::from_toml_str("[sensing]\nlatency = 0.01\n").unwrap_err();
    assert!(err.to_string().contains("latency"), "{err}");
}

#[test]
fn explicit_zero_latency_is_today_bit_for_bit() {
    let base = Scenario::randomized();
    let mut short = base.clone();
    short.sim.duration = 2.0;
    let explicit = Scenario::from_toml_str(
        &short
            .to_toml_string()
            .unwrap()
            .replace("latency_s = 0.0", "latency_s = 0"),
    )
    .unwrap();
    assert_eq!(explicit, short);
    let trace = |sc: &Scenario| {
        let mut sim = Sim::with_seed(sc, 9).unwrap();
        let mut v = Vec::new();
        sim.run(&Overrides::nominal(&sc.controller), |r| {
            v.push((r.state.xi, r.tau, r.d_hat, r.d))
        })
        .unwrap();
        v
    };
    assert_eq!(trace(&short), trace(&explicit));
}

#[test]
fn decimal_latencies_delay_by_the_rounded_number_of_control_periods() {
    // Decimal latencies are rarely whole multiples in binary: 0.043 / 0.001 is
    // 42.99999999999999, which truncation would make 42 periods.
    let mut checked = 0;
    for divisor in [1u32, 2, 10] {
        for ms in 1..=50u32 {
            // The double a user's "0.043" reads as.
            let latency: f64 = format!("0.{ms:03}").parse().unwrap();
            let mut sc = Scenario::paper().with_estimator(uam_env::EstimatorKind::None);
            sc.sim.duration = 0.2;
            sc.sim.control_divisor = divisor;
            sc.sensing.latency_s = latency;
            let period = sc.sim.control_period();
            if ms % divisor != 0 {
                let err = sc.validate().expect_err("not a whole number of periods");
                assert_eq!(err.field(), "sensing.latency_s", "{err}");
                continue;
            }
            sc.validate().unwrap();
            let delay = (ms / divisor) as usize;
            assert_eq!(
                sc.sensing.delay_updates(period),
                delay,
                "{latency} s / {period} s"
            );
            let sensor = Sensor::new(&sc.sensing, period).unwrap();
            assert_eq!(sensor.delay_updates(), delay, "{latency} s / {period} s");
            let rec = records(&sc);
            assert_eq!(rec.len(), 200 / divisor as usize, "the run survived");
            for (k, (_, measured)) in rec.iter().enumerate() {
                assert_eq!(
                    *measured,
                    rec[k.saturating_sub(delay)].0,
                    "update {k}, latency {latency} s, period {period} s"
                );
            }
            checked += 1;
        }
    }
    assert_eq!(checked, 50 + 25 + 5);
}
