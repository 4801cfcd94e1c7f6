//! Independence of the random draws by property (docs/model.md §4, `disturbance/rng.rs`): every
//! family (multi-sine, gusts, band noise, mismatch, and the sensor noise of `sensing.noise`)
//! and the initial offsets draw
//! from their own stream of the episode seed, so
//!
//! 1. switching a family on or off, or changing its parameters, leaves every other family's
//!    draw, the initial offsets and the sensor noise bit-identical for the same seed;
//! 2. different seeds give different draws, family by family;
//! 3. no two families share a stream: the first uniform each one consumes, recovered from its
//!    public draw through the documented transform, differs between families.

use uam_env::disturbance::{
    paper_d_ext, BandNoiseConfig, DisturbanceConfig, ExternalDisturbance, GustConfig,
    MismatchConfig, MultiSineConfig,
};
use uam_env::plant::BodyParams;
use uam_env::sensing::{SensorNoise, SensorNoiseConfig};
use uam_env::{Overrides, Scenario, Sim, Vec8};

const DURATION: f64 = 40.0;
const SEEDS: [u64; 6] = [0, 1, 2, 77, 1 << 40, u64::MAX];

/// The band-noise part of `d_ext(t)`: the total minus the paper term, the sines and the gusts,
/// each of which is evaluated from its public draw.
fn noise_part(e: &ExternalDisturbance, t: f64) -> Vec8 {
    let mut d = e.eval(t);
    if e.has_paper() {
        d -= paper_d_ext(t);
    }
    for c in e.multisine_components() {
        d[c.channel] -= c.eval(t);
    }
    for g in e.gusts() {
        let env = g.envelope(t);
        for (i, m) in g.magnitude.iter().enumerate() {
            d[i] -= env * m;
        }
    }
    d
}

/// Everything one seed draws under `cfg` and `initial_offsets`, family by family.
#[derive(Debug, Clone, PartialEq)]
struct Draws {
    sines: Vec<(usize, u64, u64, u64)>,
    gusts: Vec<(u64, u64, [u64; 8])>,
    noise: Option<Vec<[f64; 8]>>,
    plant: BodyParams,
    sensor: Option<Vec<(Vec8, Vec8)>>,
    initial: (Vec8, Vec8),
}

/// The randomised families: what acts on the plant, and the sensor noise.
type Cfg = (DisturbanceConfig, Option<SensorNoiseConfig>);

fn randomized() -> Cfg {
    (
        DisturbanceConfig::randomized(),
        Scenario::randomized().sensing.noise,
    )
}

fn draws((cfg, sensor): &Cfg, xi_offset: [f64; 8], seed: u64) -> Draws {
    let e = cfg.sample(seed, DURATION);
    let mut sc = Scenario::paper();
    sc.disturbance = cfg.clone();
    sc.sensing.noise = *sensor;
    sc.initial.xi_offset = xi_offset;
    sc.initial.xi_dot_offset = [0.01, 0.02, 0.03, 0.01, 0.02, 0.03, 0.04, 0.05];
    let sim = Sim::with_seed(&sc, seed).unwrap();
    assert_eq!(sim.plant().params, cfg.perturb_plant(&sc.model, seed));
    Draws {
        sines: e
            .multisine_components()
            .iter()
            .map(|c| {
                (
                    c.channel,
                    c.amplitude.to_bits(),
                    c.freq_hz.to_bits(),
                    c.phase.to_bits(),
                )
            })
            .collect(),
        gusts: e
            .gusts()
            .iter()
            .map(|g| {
                (
                    g.start_s.to_bits(),
                    g.duration_s.to_bits(),
                    g.magnitude.map(f64::to_bits),
                )
            })
            .collect(),
        // The noise is separated by subtraction, so it is compared to round-off below.
        noise: cfg.noise.map(|_| {
            (0..200)
                .map(|k| noise_part(&e, 0.2 * k as f64 + 0.013).into())
                .collect()
        }),
        plant: sim.plant().params,
        sensor: sensor.map(|c| {
            let mut s = SensorNoise::new(&c, seed);
            (0..5).map(|_| s.sample()).collect()
        }),
        initial: (sim.state().xi, sim.state().xi_dot),
    }
}

fn noise_close(a: &Option<Vec<[f64; 8]>>, b: &Option<Vec<[f64; 8]>>) -> bool {
    match (a, b) {
        (Some(a), Some(b)) => a
            .iter()
            .flatten()
            .zip(b.iter().flatten())
            .all(|(x, y)| (x - y).abs() < 1e-12),
        (None, None) => true,
        _ => false,
    }
}

const OFFSETS: [f64; 8] = [0.05, 0.04, 0.03, 0.02, 0.02, 0.02, 0.05, 0.06];

/// Which family a variant changes.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Family {
    Paper,
    Sines,
    Gusts,
    Noise,
    Mismatch,
    Sensor,
}

/// Variants of the randomised config, each touching exactly one family.
fn variants() -> Vec<(Family, &'static str, Cfg)> {
    let with = |f: &dyn Fn(&mut DisturbanceConfig)| {
        let mut c = randomized();
        f(&mut c.0);
        c
    };
    let sensor = |s: Option<SensorNoiseConfig>| (DisturbanceConfig::randomized(), s);
    vec![
        (Family::Paper, "paper off", with(&|c| c.paper = false)),
        (
            Family::Sines,
            "multisine off",
            with(&|c| c.multisine = None),
        ),
        (
            Family::Sines,
            "multisine 5 components, other ranges",
            with(&|c| {
                c.multisine = Some(MultiSineConfig {
                    n_components: 5,
                    amplitude: [[0.1, 0.9]; 8],
                    freq_hz: [0.2, 1.5],
                })
            }),
        ),
        (Family::Gusts, "gusts off", with(&|c| c.gusts = None)),
        (
            Family::Gusts,
            "gusts at 0.7 Hz, every channel",
            with(&|c| {
                c.gusts = Some(GustConfig {
                    rate_hz: 0.7,
                    channel_prob: 1.0,
                    ..GustConfig::default()
                })
            }),
        ),
        (Family::Noise, "noise off", with(&|c| c.noise = None)),
        (
            Family::Noise,
            "noise std and band",
            with(&|c| {
                c.noise = Some(BandNoiseConfig {
                    std: [0.5; 8],
                    f_lo_hz: 0.3,
                    f_hi_hz: 4.0,
                })
            }),
        ),
        (
            Family::Mismatch,
            "mismatch off",
            with(&|c| c.mismatch = None),
        ),
        (
            Family::Mismatch,
            "mismatch 30 %",
            with(&|c| {
                c.mismatch = Some(MismatchConfig {
                    mass_rel: 0.3,
                    inertia_rel: 0.3,
                    length_rel: 0.3,
                })
            }),
        ),
        (Family::Sensor, "sensor off", sensor(None)),
        (
            Family::Sensor,
            "sensor std",
            sensor(Some(SensorNoiseConfig {
                xi_std: [3e-3; 8],
                xi_dot_std: [1e-2; 8],
            })),
        ),
    ]
}

#[test]
fn changing_one_family_leaves_every_other_draw_bit_identical() {
    for seed in SEEDS {
        let base = draws(&randomized(), OFFSETS, seed);
        for (family, name, cfg) in variants() {
            let v = draws(&cfg, OFFSETS, seed);
            let ctx = format!("seed {seed}, {name}");
            if family != Family::Sines {
                assert_eq!(v.sines, base.sines, "{ctx}: multisine changed");
            }
            if family != Family::Gusts {
                assert_eq!(v.gusts, base.gusts, "{ctx}: gusts changed");
            }
            if family != Family::Noise {
                assert!(noise_close(&v.noise, &base.noise), "{ctx}: noise changed");
            }
            if family != Family::Mismatch {
                assert_eq!(v.plant, base.plant, "{ctx}: mismatch changed");
            }
            if family != Family::Sensor {
                assert_eq!(v.sensor, base.sensor, "{ctx}: sensor noise changed");
            }
            assert_eq!(v.initial, base.initial, "{ctx}: initial offsets changed");
            // The family that was changed did change (the variant is not a no-op).
            let changed = match family {
                Family::Paper => true,
                Family::Sines => v.sines != base.sines,
                Family::Gusts => v.gusts != base.gusts,
                Family::Noise => !noise_close(&v.noise, &base.noise),
                Family::Mismatch => v.plant != base.plant,
                Family::Sensor => v.sensor != base.sensor,
            };
            assert!(changed, "{ctx}: the variant changed nothing");
        }
        // Changing the initial offsets leaves every disturbance family as it was.
        let mut other = OFFSETS;
        other.iter_mut().for_each(|w| *w *= 1.7);
        let v = draws(&randomized(), other, seed);
        assert_ne!(v.initial, base.initial);
        assert_eq!(
            (&v.sines, &v.gusts, &v.plant, &v.sensor),
            (&base.sines, &base.gusts, &base.plant, &base.sensor),
            "seed {seed}: the initial offsets moved a disturbance family"
        );
        assert!(noise_close(&v.noise, &base.noise));
    }
}

#[test]
fn a_closed_loop_run_is_unchanged_by_a_silent_extra_family() {
    // Configuring the multisine family with zero amplitudes (it draws its words but adds
    // nothing) must leave a run with sensor noise, gusts and initial offsets bit-identical:
    // the closed loop sees no trace of which other families drew from their streams.
    let mut a = Scenario::paper();
    a.sensing.noise = Some(SensorNoiseConfig::default());
    a.disturbance.gusts = Some(GustConfig::default());
    a.sim.duration = 0.5;
    a.initial.xi_offset = OFFSETS;
    let mut b = a.clone();
    b.disturbance.multisine = Some(MultiSineConfig {
        amplitude: [[0.0, 0.0]; 8],
        ..MultiSineConfig::default()
    });
    let trace = |sc: &Scenario| {
        let mut sim = Sim::with_seed(sc, 31).unwrap();
        let mut v = Vec::new();
        sim.run(&Overrides::nominal(&sc.controller), |r| {
            v.push((r.state, r.tau, r.d_hat))
        })
        .unwrap();
        v
    };
    assert!(trace(&a) == trace(&b));
}

#[test]
fn different_seeds_give_different_draws_in_every_family() {
    let cfg = randomized();
    let all: Vec<Draws> = SEEDS.iter().map(|&s| draws(&cfg, OFFSETS, s)).collect();
    for i in 0..all.len() {
        for j in 0..i {
            let (a, b) = (&all[i], &all[j]);
            let ctx = format!("seeds {} and {}", SEEDS[i], SEEDS[j]);
            assert_ne!(a.sines, b.sines, "{ctx}: multisine");
            assert_ne!(a.gusts, b.gusts, "{ctx}: gusts");
            assert!(!noise_close(&a.noise, &b.noise), "{ctx}: noise");
            assert_ne!(a.plant, b.plant, "{ctx}: mismatch");
            assert_ne!(a.sensor, b.sensor, "{ctx}: sensor noise");
            assert_ne!(a.initial.0, b.initial.0, "{ctx}: initial offsets");
            assert_ne!(a.initial.1, b.initial.1, "{ctx}: initial rate offsets");
        }
    }
}

/// The first uniform `u in [0, 1)` each family consumes for `seed`, recovered from its
/// public draw by inverting the transform documented in `disturbance/rng.rs` and the family:
///
/// - multi-sine: the first word is channel 0's first amplitude, `lo + (hi - lo) u`;
/// - gusts: the first word is the first arrival, `t_1 = -ln(1 - u) / rate`;
/// - mismatch: the first word is `m_u`'s factor, `1 + r (2 u - 1)`;
/// - sensor noise: the first polar pair `(u', v')`, `u' = 2 u - 1`, gives channel 0's
///   `(a, b) = (u', v') sqrt(-2 ln s / s)`, `s = u'^2 + v'^2 = exp(-(a^2 + b^2) / 2)` (if the
///   first pair was rejected this is a later word, which is independent either way);
/// - initial offsets: the first word is `x(0)`'s offset, `-w + 2 w u` (rand's `gen_range`).
fn first_uniforms(seed: u64) -> [(&'static str, f64); 5] {
    let mut ms = MultiSineConfig::default();
    ms.amplitude[0] = [1.0, 2.0];
    let gusts = GustConfig {
        rate_hz: 1.0,
        channel_prob: 1.0,
        ..GustConfig::default()
    };
    let mismatch = MismatchConfig {
        mass_rel: 0.5,
        ..MismatchConfig::default()
    };
    let sensor = SensorNoiseConfig {
        xi_std: [1.0; 8],
        xi_dot_std: [1.0; 8],
    };
    let cfg = DisturbanceConfig {
        paper: false,
        multisine: Some(ms),
        gusts: Some(gusts),
        noise: None,
        mismatch: Some(mismatch),
        payload: None,
    };
    let e = cfg.sample(seed, 1e3);
    let u_sine = e.multisine_components()[0].amplitude - 1.0;
    let u_gust = 1.0 - (-e.gusts()[0].start_s * gusts.rate_hz).exp();
    let nominal = BodyParams::default();
    let f = cfg.perturb_plant(&nominal, seed).m_u / nominal.m_u;
    let u_mismatch = ((f - 1.0) / mismatch.mass_rel + 1.0) / 2.0;
    let (a, b) = {
        let (n_xi, n_xi_dot) = SensorNoise::new(&sensor, seed).sample();
        (n_xi[0], n_xi_dot[0])
    };
    let r2 = a * a + b * b;
    let s = (-0.5 * r2).exp();
    let u_sensor = (a * (s / r2).sqrt() + 1.0) / 2.0;
    let mut sc = Scenario::paper();
    sc.initial.xi_offset = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let x0 = Sim::with_seed(&sc, seed).unwrap().state().xi[0];
    let u_initial = (x0 + 1.0) / 2.0;
    [
        ("multisine", u_sine),
        ("gusts", u_gust),
        ("mismatch", u_mismatch),
        ("sensor", u_sensor),
        ("initial", u_initial),
    ]
}

#[test]
fn no_two_families_share_a_stream() {
    for seed in 0..16u64 {
        let u = first_uniforms(seed);
        for (name, v) in u {
            assert!((0.0..1.0).contains(&v), "seed {seed}: {name} u = {v}");
        }
        for i in 0..u.len() {
            for j in 0..i {
                // Independent uniforms coincide to 1e-9 with probability 2e-9; a shared
                // stream makes them equal up to the round-off of the inversion (~1e-15).
                assert!(
                    (u[i].1 - u[j].1).abs() > 1e-9,
                    "seed {seed}: {} and {} start from the same word ({} vs {})",
                    u[i].0,
                    u[j].0,
                    u[i].1,
                    u[j].1
                );
            }
        }
    }
}

#[test]
fn the_uniform_recovery_is_exact_for_a_known_draw() {
    // Sanity of the inversion used above, on the one draw tests/disturbance.rs pins: the
    // multisine amplitude of seed 0 is the first uniform scaled into [0, 0.5].
    let e = DisturbanceConfig::randomized().sample(0, DURATION);
    let amp = e.multisine_components()[0].amplitude;
    let u = first_uniforms(0)[0].1;
    assert!((0.5 * u - amp).abs() < 1e-15, "{u} vs {amp}");
}
