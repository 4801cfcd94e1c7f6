//! The lumped disturbance (docs/model.md §4): the paper's completion by hand, and the seeded
//! families' reproducibility, independence, ranges, spectra and validation.

use std::f64::consts::{FRAC_1_SQRT_2, TAU};

use uam_env::disturbance::{
    paper_d_ext, BandNoiseConfig, DisturbanceConfig, ExternalDisturbance, GustConfig,
    MismatchConfig, MultiSineConfig, SineGrid, SINE_ANCHOR_STEPS, SINE_GRID_TOLERANCE,
};
use uam_env::error::ConfigError;
use uam_env::plant::BodyParams;
use uam_env::sensing::{SensingConfig, SensorNoise, SensorNoiseConfig};
use uam_env::Vec8;

const EPISODE_S: f64 = 40.0;

fn bits(v: &Vec8) -> [u64; 8] {
    std::array::from_fn(|i| v[i].to_bits())
}

fn only(f: impl FnOnce(&mut DisturbanceConfig)) -> DisturbanceConfig {
    let mut c = DisturbanceConfig::default();
    f(&mut c);
    c
}

fn mean_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n;
    (mean, var.sqrt())
}

// ---------------------------------------------------------------- the paper's term

#[test]
fn paper_disturbance_at_its_peak_is_one_newton_and_a_fifth_elsewhere() {
    // t = 4 s: s = sin(pi / 2) = 1.
    let d = DisturbanceConfig::paper().sample(0, EPISODE_S).eval(4.0);
    let want = [1.0, 1.0, 1.0, 0.2, 0.2, 0.2, 0.2, 0.2];
    for i in 0..8 {
        assert!((d[i] - want[i]).abs() < 1e-15, "channel {i}: {}", d[i]);
    }
}

#[test]
fn paper_disturbance_at_two_seconds_is_sin_quarter_pi() {
    // t = 2 s: s = sin(pi / 4) = 1 / sqrt(2).
    let d = paper_d_ext(2.0);
    for i in 0..3 {
        assert!((d[i] - FRAC_1_SQRT_2).abs() < 1e-15);
    }
    for i in 3..8 {
        assert!((d[i] - 0.2 * FRAC_1_SQRT_2).abs() < 1e-15);
    }
    // t = 8 s: s = sin(pi) ~ 0; t = 12 s: s = -1.
    assert!(paper_d_ext(8.0).amax() < 1e-15);
    assert!((paper_d_ext(12.0)[0] + 1.0).abs() < 1e-15);
}

#[test]
fn paper_config_is_exactly_the_paper_term_and_default_is_nothing() {
    let paper = DisturbanceConfig::paper().sample(123, EPISODE_S);
    assert!(!paper.is_zero() && paper.has_paper());
    for i in 0..400 {
        let t = 0.1 * i as f64;
        assert_eq!(bits(&paper.eval(t)), bits(&paper_d_ext(t)));
    }
    assert_eq!(uam_env::Scenario::paper().sensing.noise, None);
    assert_eq!(
        DisturbanceConfig::paper().perturb_plant(&BodyParams::default(), 9),
        BodyParams::default()
    );

    let none = DisturbanceConfig::default().sample(123, EPISODE_S);
    assert!(none.is_zero());
    assert_eq!(none.eval(3.3), Vec8::zeros());
    assert!(ExternalDisturbance::zero().is_zero());
}

// ---------------------------------------------------------------- seeds and streams

#[test]
fn same_seed_gives_bit_identical_disturbance_and_different_seeds_differ() {
    let cfg = DisturbanceConfig::randomized();
    let a = cfg.sample(42, EPISODE_S);
    let b = cfg.sample(42, EPISODE_S);
    let c = cfg.sample(43, EPISODE_S);
    let mut differ = 0;
    for i in 0..4000 {
        let t = 0.01 * i as f64 + 0.000_37;
        assert_eq!(bits(&a.eval(t)), bits(&b.eval(t)), "t = {t}");
        if a.eval(t) != c.eval(t) {
            differ += 1;
        }
    }
    assert_eq!(differ, 4000);
    // The clone evaluates identically.
    let a2 = a.clone();
    assert_eq!(bits(&a2.eval(17.3)), bits(&a.eval(17.3)));
}

#[test]
fn enabling_other_families_does_not_change_a_familys_draw() {
    let ms = only(|c| c.multisine = Some(MultiSineConfig::default()));
    let gusts = only(|c| c.gusts = Some(GustConfig::default()));
    let noise = only(|c| c.noise = Some(BandNoiseConfig::default()));
    let all = DisturbanceConfig::randomized();
    for seed in [0, 1, 99, u64::MAX] {
        let (e_ms, e_g, e_n, e_all) = (
            ms.sample(seed, EPISODE_S),
            gusts.sample(seed, EPISODE_S),
            noise.sample(seed, EPISODE_S),
            all.sample(seed, EPISODE_S),
        );
        assert_eq!(e_ms.multisine_components(), e_all.multisine_components());
        assert_eq!(e_g.gusts(), e_all.gusts());
        // The sum of the single-family disturbances is the full one.
        for i in 0..500 {
            let t = 0.08 * i as f64;
            let sum = paper_d_ext(t) + e_ms.eval(t) + e_g.eval(t) + e_n.eval(t);
            assert!((sum - e_all.eval(t)).amax() < 1e-12, "seed {seed}, t {t}");
        }
    }
    // Mismatch does not depend on the other families either (the sensor noise, in
    // `sensing`, takes only its own config and the seed).
    let p = BodyParams::default();
    let m = only(|c| c.mismatch = Some(MismatchConfig::default()));
    assert_eq!(m.perturb_plant(&p, 5), all.perturb_plant(&p, 5));
}

#[test]
fn draws_are_pinned_to_golden_values_for_seed_zero() {
    // Uniform draws are pure integer/float arithmetic on ChaCha8 output, so these are
    // bit-exact on every platform; a change here changes every published draw.
    let e = DisturbanceConfig::randomized().sample(0, EPISODE_S);
    let c = e.multisine_components()[0];
    assert_eq!(c.channel, 0);
    assert_eq!(c.amplitude.to_bits(), 4600476838328343185); // 0.377765508343523 N
    assert_eq!(c.freq_hz.to_bits(), 4600555868134134586); // 0.3821525438445864 Hz
    assert_eq!(c.phase.to_bits(), 4615529979897096701); // 3.707061811777065 rad
    let p = MismatchConfig::default().perturb(&BodyParams::default(), 0);
    assert_eq!(p.m_u.to_bits(), 4609915132953340912); // 1.6067844345477589 kg
                                                      // Gust arrival times pass through ln: equal up to libm rounding.
    let g = e.gusts()[0];
    assert!((g.start_s - 4.0379702993282125).abs() < 1e-12);
    assert_eq!(g.duration_s.to_bits(), 1.85789271250176f64.to_bits());
}

// ---------------------------------------------------------------- multi-sine

fn test_multisine() -> MultiSineConfig {
    MultiSineConfig {
        n_components: 3,
        amplitude: [
            [0.1, 0.4],
            [0.2, 0.3],
            [0.0, 1.0],
            [0.05, 0.06],
            [0.5, 0.5],
            [0.01, 0.02],
            [0.3, 0.9],
            [0.1, 0.2],
        ],
        freq_hz: [0.2, 1.5],
    }
}

#[test]
fn multisine_components_lie_in_their_ranges_and_bound_the_signal() {
    let cfg = test_multisine();
    let dc = only(|c| c.multisine = Some(cfg));
    for seed in 0..20 {
        let e = dc.sample(seed, EPISODE_S);
        let comps = e.multisine_components();
        assert_eq!(comps.len(), 3 * 8);
        let mut bound = [0.0; 8];
        for c in comps {
            let [lo, hi] = cfg.amplitude[c.channel];
            assert!(lo <= c.amplitude && c.amplitude <= hi, "{c:?}");
            assert!(0.2 <= c.freq_hz && c.freq_hz <= 1.5, "{c:?}");
            assert!((0.0..TAU).contains(&c.phase), "{c:?}");
            bound[c.channel] += cfg.amplitude[c.channel][1];
        }
        for i in 0..2000 {
            let t = 0.02 * i as f64;
            let d = e.eval(t);
            let by_hand: f64 = comps
                .iter()
                .filter(|c| c.channel == 2)
                .map(|c| c.amplitude * (TAU * c.freq_hz * t + c.phase).sin())
                .sum();
            assert!((d[2] - by_hand).abs() < 1e-12);
            for ch in 0..8 {
                assert!(d[ch].abs() <= bound[ch] + 1e-12);
            }
        }
    }
}

#[test]
fn multisine_draw_is_prefix_stable_in_the_number_of_components() {
    let few = MultiSineConfig {
        n_components: 2,
        ..test_multisine()
    };
    let many = MultiSineConfig {
        n_components: 5,
        ..test_multisine()
    };
    let a = only(|c| c.multisine = Some(few)).sample(7, EPISODE_S);
    let b = only(|c| c.multisine = Some(many)).sample(7, EPISODE_S);
    for ch in 0..8 {
        let ca: Vec<_> = a
            .multisine_components()
            .iter()
            .filter(|c| c.channel == ch)
            .collect();
        let cb: Vec<_> = b
            .multisine_components()
            .iter()
            .filter(|c| c.channel == ch)
            .collect();
        assert_eq!((ca.len(), cb.len()), (2, 5));
        assert_eq!(ca[..], cb[..2]);
    }
}

/// Sums per channel of `amplitude sin(omega t + phase)`, by hand from the public draw.
fn sines_by_hand(e: &ExternalDisturbance, t: f64) -> Vec8 {
    let mut d = Vec8::zeros();
    for c in e.multisine_components() {
        d[c.channel] += c.amplitude * (TAU * c.freq_hz * t + c.phase).sin();
    }
    d
}

#[test]
fn the_sine_grid_follows_the_exact_sines_over_whole_episodes() {
    // The simulation's multi-sine values on the physics grid (phasor rotations between
    // exact anchors) against `sin` at the same times: within the documented tolerance per
    // unit amplitude at every step of 40-s episodes, at all three RK4 times, for steps of
    // 1 ms and an odd 0.7 ms, and at the highest allowed number of components.
    let cfg = MultiSineConfig {
        n_components: 16,
        ..test_multisine()
    };
    let dc = only(|c| c.multisine = Some(cfg));
    let mut worst: f64 = 0.0;
    for (seed, dt) in [(0, 1e-3), (1, 1e-3), (2, 7e-4)] {
        let e = dc.sample(seed, EPISODE_S);
        let mut amp = Vec8::zeros();
        for c in e.multisine_components() {
            amp[c.channel] += c.amplitude;
        }
        let mut grid = e.sine_grid(dt);
        let n_steps = (EPISODE_S / dt) as u64;
        for n in 0..n_steps {
            assert_eq!(grid.step(), n);
            let t = n as f64 * dt;
            for s in [t, t + 0.5 * dt, t + dt] {
                let err = grid.sum_at(s) - sines_by_hand(&e, s);
                for ch in 0..8 {
                    let rel = err[ch].abs() / amp[ch];
                    worst = worst.max(rel);
                    assert!(
                        rel <= SINE_GRID_TOLERANCE,
                        "seed {seed}, n {n}, ch {ch}: {rel:e}"
                    );
                }
            }
            grid.advance();
        }
    }
    // The bound is loose: the rotations' rounding stays near the last bits in practice.
    assert!(worst < 1e-13, "worst relative error {worst:e}");
    assert!(
        worst > 0.0,
        "rotations that never round: the grid is not being exercised"
    );
}

#[test]
fn the_sine_grid_replays_from_its_anchor_and_falls_back_to_exact_sines_off_grid() {
    let e = only(|c| c.multisine = Some(test_multisine())).sample(5, EPISODE_S);
    let dt = 1e-3;
    // A grid stepped to an anchor step agrees there with sin_cos at that time to rounding,
    // and two grids stepped alike agree bit for bit (a pure function of the step index).
    let (mut a, mut b) = (e.sine_grid(dt), e.sine_grid(dt));
    for _ in 0..SINE_ANCHOR_STEPS {
        a.advance();
        b.advance();
    }
    let t = SINE_ANCHOR_STEPS as f64 * dt;
    assert_eq!(bits(&a.sum_at(t)), bits(&b.sum_at(t)));
    assert!((a.sum_at(t) - sines_by_hand(&e, t)).amax() < 1e-15);
    // Times off the current step's grid are evaluated exactly.
    for s in [0.1234, t - dt, t + 2.0 * dt, 39.9] {
        assert!(
            (a.sum_at(s) - sines_by_hand(&e, s)).amax() < 1e-15,
            "t = {s}"
        );
    }
    // Without components the grid is empty and contributes nothing.
    let none = DisturbanceConfig::paper()
        .sample(5, EPISODE_S)
        .sine_grid(dt);
    assert!(none.is_empty());
    assert_eq!(none.sum_at(0.5), Vec8::zeros());
    let _: SineGrid = none;
}

// ---------------------------------------------------------------- band-limited noise

fn test_noise() -> BandNoiseConfig {
    BandNoiseConfig {
        std: [0.3, 0.0, 1.0, 0.05, 0.05, 0.05, 0.2, 0.2],
        f_lo_hz: 0.5,
        f_hi_hz: 3.0,
    }
}

#[test]
fn band_noise_has_the_requested_std_and_zero_mean() {
    let cfg = test_noise();
    let dc = only(|c| c.noise = Some(cfg));
    for (seed, duration) in [(1, EPISODE_S), (2, 400.0)] {
        let e = dc.sample(seed, duration);
        assert!(e.noise_period().unwrap() >= duration);
        // 1-ms samples over the episode (not a whole period), off the knots.
        let ts: Vec<f64> = (0..(duration * 1000.0) as usize)
            .map(|i| 1e-3 * i as f64 + 3.1e-4)
            .collect();
        for ch in 0..8 {
            let xs: Vec<f64> = ts.iter().map(|&t| e.eval(t)[ch]).collect();
            let (mean, std) = mean_std(&xs);
            if cfg.std[ch] == 0.0 {
                assert!(xs.iter().all(|x| *x == 0.0));
                continue;
            }
            let rel = (std - cfg.std[ch]).abs() / cfg.std[ch];
            assert!(rel < 0.15, "seed {seed} channel {ch}: std {std}");
            assert!(mean.abs() < 0.15 * cfg.std[ch], "channel {ch}: mean {mean}");
        }
    }
}

#[test]
fn band_noise_spectrum_lies_in_its_band() {
    let cfg = test_noise();
    let e = only(|c| c.noise = Some(cfg)).sample(11, EPISODE_S);
    let period = e.noise_period().unwrap();
    let h = e.noise_knot_spacing().unwrap();
    // Three samples per knot, two of them between knots, over exactly one period: the DFT
    // bins are then the frequencies k / period and include the interpolation error.
    let m = 3 * (period / h).round() as usize;
    let ts: Vec<f64> = (0..m).map(|j| period * j as f64 / m as f64).collect();
    let xs: Vec<f64> = ts.iter().map(|&t| e.eval(t)[2]).collect();
    let total: f64 = xs.iter().map(|x| x * x).sum::<f64>() / m as f64;
    // Parseval: mean power = sum over bins 1..m/2 of |X_k|^2 (two-sided, doubled) / m^2.
    let power_at = |k: usize| {
        let (mut re, mut im) = (0.0, 0.0);
        for (j, x) in xs.iter().enumerate() {
            let a = TAU * (k * j) as f64 / m as f64;
            re += x * a.cos();
            im -= x * a.sin();
        }
        2.0 * (re * re + im * im) / (m as f64 * m as f64)
    };
    let k_lo = (cfg.f_lo_hz * period).ceil() as usize;
    let k_hi = (cfg.f_hi_hz * period).floor() as usize;
    let in_band: f64 = (k_lo..=k_hi).map(power_at).sum();
    assert!(
        in_band / total > 0.999,
        "in-band fraction {}",
        in_band / total
    );
    // Individual bins well outside the band carry (almost) nothing.
    for f in [0.05, 0.2, 4.0, 6.0, 10.0] {
        let k = (f * period).round() as usize;
        assert!(power_at(k) < 1e-6 * total, "f = {f} Hz");
    }
    // The mean over windows much longer than 1 / f_lo is small.
    for w in 0..4 {
        let win: Vec<f64> = (0..10_000)
            .map(|j| e.eval(10.0 * w as f64 + 1e-3 * j as f64)[2])
            .collect();
        assert!(mean_std(&win).0.abs() < 0.1, "window {w}");
    }
}

#[test]
fn band_noise_is_continuous_across_knots_and_wraps_seamlessly() {
    let cfg = test_noise();
    let e = only(|c| c.noise = Some(cfg)).sample(3, EPISODE_S);
    let h = e.noise_knot_spacing().unwrap();
    let period = e.noise_period().unwrap();
    let n = (period / h).round() as usize;
    let eps = 1e-9;
    for k in 0..=n {
        let t = k as f64 * h;
        let jump = (e.eval(t + eps) - e.eval(t - eps)).amax();
        // A C1 signal moves by at most |d'| 2 eps ~ 2 pi f_hi std 2 eps ~ 4e-8 here.
        assert!(jump < 1e-6, "jump {jump} at knot {k}");
    }
    // Periodic beyond the generated span.
    for i in 0..100 {
        let t = 0.37 * i as f64;
        assert!((e.eval(t + period) - e.eval(t)).amax() < 1e-9);
        assert!((e.eval(t - period) - e.eval(t)).amax() < 1e-9);
    }
    // Fine sampling between two knots is smooth: second differences are O(dt^2).
    let dt = h / 50.0;
    for j in 1..500 {
        let t = 5.0 + j as f64 * dt;
        let dd = e.eval(t + dt) - 2.0 * e.eval(t) + e.eval(t - dt);
        assert!(dd.amax() < 1e-4, "second difference {} at {t}", dd.amax());
    }
}

// ---------------------------------------------------------------- gusts

fn test_gusts() -> GustConfig {
    GustConfig {
        rate_hz: 0.05,
        magnitude: [
            [0.7, 0.7],
            [0.3, 0.3],
            [1.2, 1.2],
            [0.1, 0.1],
            [0.2, 0.2],
            [0.05, 0.05],
            [0.15, 0.15],
            [0.25, 0.25],
        ],
        channel_prob: 1.0,
        random_sign: false,
        duration_s: [1.5, 1.5],
        rise_time_s: 0.2,
    }
}

#[test]
fn no_gust_arrives_at_rate_zero() {
    let cfg = only(|c| {
        c.gusts = Some(GustConfig {
            rate_hz: 0.0,
            ..GustConfig::default()
        })
    });
    let e = cfg.sample(5, 1000.0);
    assert!(e.gusts().is_empty() && e.is_zero());
    assert_eq!(e.eval(12.0), Vec8::zeros());
}

#[test]
fn a_gust_has_its_magnitude_on_the_plateau_and_zero_outside() {
    let cfg = test_gusts();
    let e = only(|c| c.gusts = Some(cfg)).sample(8, 2000.0);
    let gusts = e.gusts();
    assert!(gusts.len() > 50, "{} gusts", gusts.len());
    let want = Vec8::from(std::array::from_fn::<f64, 8, _>(|i| cfg.magnitude[i][0]));
    let mut isolated = 0;
    for (k, g) in gusts.iter().enumerate() {
        assert_eq!(g.duration_s, 1.5);
        let prev_end = if k == 0 {
            f64::NEG_INFINITY
        } else {
            gusts[k - 1].start_s + gusts[k - 1].support_s()
        };
        let next_start = gusts.get(k + 1).map_or(f64::INFINITY, |n| n.start_s);
        if prev_end >= g.start_s - 0.5 || next_start <= g.start_s + g.support_s() + 0.5 {
            continue;
        }
        isolated += 1;
        // Plateau [start + rise, start + duration): exactly the magnitude.
        for j in 0..=100 {
            let t = g.start_s + 0.2 + (1.3 - 1e-9) * j as f64 / 100.0;
            assert_eq!(e.eval(t), want, "gust {k} at {t}");
        }
        // Zero before its start and from start + duration + rise on.
        assert_eq!(e.eval(g.start_s - 1e-9), Vec8::zeros());
        assert_eq!(e.eval(g.start_s + 1.7), Vec8::zeros());
        assert_eq!(e.eval(g.start_s + 1.75), Vec8::zeros());
        // Raised-cosine edges: half the magnitude halfway up and halfway down.
        assert!((e.eval(g.start_s + 0.1) - 0.5 * want).amax() < 1e-12);
        assert!((e.eval(g.start_s + 1.6) - 0.5 * want).amax() < 1e-12);
    }
    assert!(isolated > 50, "{isolated} isolated gusts");
    // Between gusts, nothing.
    let t_quiet = gusts[0].start_s * 0.5;
    assert_eq!(e.eval(t_quiet), Vec8::zeros());
}

#[test]
fn hard_step_gusts_switch_at_start_and_end() {
    let cfg = GustConfig {
        rise_time_s: 0.0,
        ..test_gusts()
    };
    let e = only(|c| c.gusts = Some(cfg)).sample(4, 500.0);
    let g = e.gusts()[0];
    assert_eq!(g.envelope(g.start_s - 1e-12), 0.0);
    assert_eq!(g.envelope(g.start_s), 1.0);
    assert_eq!(g.envelope(g.start_s + 1.5 - 1e-9), 1.0);
    assert_eq!(g.envelope(g.start_s + 1.5), 0.0);
}

#[test]
fn gusts_arrive_at_the_configured_rate_with_random_channels_and_signs() {
    let cfg = GustConfig {
        rate_hz: 0.5,
        channel_prob: 0.5,
        random_sign: true,
        magnitude: [[0.2, 1.0]; 8],
        duration_s: [0.5, 2.0],
        ..GustConfig::default()
    };
    let duration = 2000.0;
    let e = only(|c| c.gusts = Some(cfg)).sample(21, duration);
    let gusts = e.gusts();
    // Poisson(1000), minus the ~0.4% of gusts that drew no channel: within 4 sigma.
    let n = gusts.len() as f64;
    assert!((n - 1000.0).abs() < 130.0, "{n} gusts");
    assert!(gusts.windows(2).all(|w| w[0].start_s <= w[1].start_s));
    assert!(gusts.iter().all(|g| (0.0..duration).contains(&g.start_s)));
    assert!(gusts
        .iter()
        .all(|g| (0.5..=2.0).contains(&g.duration_s) && g.rise_time_s == 0.1));
    let mags: Vec<f64> = gusts.iter().flat_map(|g| g.magnitude).collect();
    let active = mags.iter().filter(|m| **m != 0.0).count() as f64 / mags.len() as f64;
    assert!((active - 0.5).abs() < 0.03, "active fraction {active}");
    let neg = mags.iter().filter(|m| **m < 0.0).count() as f64;
    let pos = mags.iter().filter(|m| **m > 0.0).count() as f64;
    assert!((neg / (neg + pos) - 0.5).abs() < 0.03);
    assert!(mags
        .iter()
        .filter(|m| **m != 0.0)
        .all(|m| (0.2..=1.0).contains(&m.abs())));
    // eval is the sum of the gusts' envelopes, wherever they overlap.
    for i in 0..5000 {
        let t = 0.4 * i as f64;
        let by_hand = gusts.iter().fold(Vec8::zeros(), |acc, g| {
            acc + Vec8::from(g.magnitude) * g.envelope(t)
        });
        assert!((e.eval(t) - by_hand).amax() < 1e-12, "t = {t}");
    }
}

// ---------------------------------------------------------------- mismatch

#[test]
fn mismatch_perturbs_each_parameter_within_its_relative_range() {
    let nominal = BodyParams::default();
    let cfg = MismatchConfig {
        mass_rel: 0.2,
        inertia_rel: 0.5,
        length_rel: 0.05,
    };
    let within = |p: f64, n: f64, r: f64| n * (1.0 - r) <= p && p <= n * (1.0 + r);
    let mut m_u = Vec::new();
    for seed in 0..500 {
        let p = cfg.perturb(&nominal, seed);
        assert!(within(p.m_u, nominal.m_u, 0.2));
        assert!(within(p.m_1, nominal.m_1, 0.2));
        assert!(within(p.m_2, nominal.m_2, 0.2));
        for k in 0..3 {
            assert!(within(p.i_b[k], nominal.i_b[k], 0.5));
        }
        assert!(within(p.l_1, nominal.l_1, 0.05));
        assert!(within(p.l_2, nominal.l_2, 0.05));
        assert_eq!((p.r_0, p.g), (nominal.r_0, nominal.g));
        assert_eq!(p.validate("plant"), Ok(()));
        assert_eq!(p, cfg.perturb(&nominal, seed));
        m_u.push(p.m_u / nominal.m_u - 1.0);
    }
    // Spread over the range, not a constant.
    let (mean, std) = mean_std(&m_u);
    assert!(mean.abs() < 0.02 && (std - 0.2 / 3f64.sqrt()).abs() < 0.015);
    assert_ne!(cfg.perturb(&nominal, 1), cfg.perturb(&nominal, 2));
}

#[test]
fn zero_mismatch_is_exactly_nominal_and_groups_draw_independently() {
    let nominal = BodyParams::default();
    let zero = MismatchConfig {
        mass_rel: 0.0,
        inertia_rel: 0.0,
        length_rel: 0.0,
    };
    for seed in 0..50 {
        assert_eq!(zero.perturb(&nominal, seed), nominal);
    }
    // Switching off the mass group leaves the inertia and length draws unchanged.
    let all = MismatchConfig::default();
    let no_mass = MismatchConfig {
        mass_rel: 0.0,
        ..all
    };
    let (a, b) = (all.perturb(&nominal, 3), no_mass.perturb(&nominal, 3));
    assert_eq!(
        (b.m_u, b.m_1, b.m_2),
        (nominal.m_u, nominal.m_1, nominal.m_2)
    );
    assert_eq!((a.i_b, a.l_1, a.l_2), (b.i_b, b.l_1, b.l_2));
}

// ---------------------------------------------------------------- sensor noise

#[test]
fn sensor_noise_has_the_requested_std_and_replays_from_its_seed() {
    let mut cfg = SensorNoiseConfig {
        xi_std: [0.01, 0.02, 0.03, 0.001, 0.002, 0.003, 0.0, 0.05],
        xi_dot_std: [0.1, 0.0, 0.3, 0.01, 0.02, 0.03, 0.04, 0.5],
    };
    let mut a = SensorNoise::new(&cfg, 77);
    let mut b = SensorNoise::new(&cfg, 77);
    let mut c = SensorNoise::new(&cfg, 78);
    let n = 20_000;
    let mut xs: Vec<Vec<f64>> = (0..16).map(|_| Vec::with_capacity(n)).collect();
    for _ in 0..n {
        let (nx, nv) = a.sample();
        let (bx, bv) = b.sample();
        assert_eq!((bits(&nx), bits(&nv)), (bits(&bx), bits(&bv)));
        assert_ne!(c.sample().0, nx);
        for ch in 0..8 {
            xs[ch].push(nx[ch]);
            xs[8 + ch].push(nv[ch]);
        }
    }
    let want: Vec<f64> = cfg
        .xi_std
        .iter()
        .chain(cfg.xi_dot_std.iter())
        .copied()
        .collect();
    for (k, x) in xs.iter().enumerate() {
        let (mean, std) = mean_std(x);
        if want[k] == 0.0 {
            assert!(x.iter().all(|v| *v == 0.0));
            continue;
        }
        assert!((std / want[k] - 1.0).abs() < 0.05, "series {k}: std {std}");
        assert!(mean.abs() < 0.05 * want[k], "series {k}: mean {mean}");
    }
    // A clone continues the same sequence.
    let mut fork = a.clone();
    assert_eq!(fork.sample(), a.sample());
    // Changing one std does not change the other channels' draws.
    cfg.xi_std[0] = 0.5;
    let mut e = SensorNoise::new(&cfg, 77);
    cfg.xi_std[0] = 0.01;
    let mut f = SensorNoise::new(&cfg, 77);
    let ((ex, ev), (fx, fv)) = (e.sample(), f.sample());
    assert_eq!((ex[1], ev), (fx[1], fv));
    assert!((ex[0] / fx[0] - 50.0).abs() < 1e-12);
}

#[test]
fn sensor_noise_lives_in_sensing_and_its_errors_name_sensing_noise() {
    let mut n = SensorNoiseConfig::default();
    n.xi_dot_std[0] = -1e-3;
    let cfg = SensingConfig {
        noise: Some(n),
        ..SensingConfig::default()
    };
    let e = cfg.validate("sensing", 1e-3).unwrap_err();
    assert_eq!(e.field(), "sensing.noise.xi_dot_std[0]");
    assert!(e.to_string().contains("[0, inf)"), "{e}");
    // The randomised scenario carries the documented default there; the paper none.
    let r = uam_env::Scenario::randomized();
    assert_eq!(r.sensing.noise, Some(SensorNoiseConfig::default()));
    // The old key is gone (an unknown field), the new one merges over the preset.
    let old = r#"{"name": "randomized", "disturbance": {"sensor_noise": null}}"#;
    assert!(uam_env::Scenario::from_json_str(old).is_err());
    let new = r#"{"name": "randomized", "sensing": {"noise": {"xi_std": [0,0,0,0,0,0,0,1]}}}"#;
    let sc = uam_env::Scenario::from_json_str(new).unwrap();
    let got = sc.sensing.noise.unwrap();
    assert_eq!(got.xi_std, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    assert_eq!(got.xi_dot_std, SensorNoiseConfig::default().xi_dot_std);
    let off = r#"{"name": "randomized", "sensing": {"noise": null}}"#;
    let sc = uam_env::Scenario::from_json_str(off).unwrap();
    assert!(sc.sensing.noise.is_none() && sc.disturbance.gusts.is_some());
}

// ---------------------------------------------------------------- validation and serde

fn err_field(c: &DisturbanceConfig) -> String {
    c.validate("disturbance").unwrap_err().field().to_string()
}

#[test]
fn presets_are_valid() {
    for c in [
        DisturbanceConfig::default(),
        DisturbanceConfig::paper(),
        DisturbanceConfig::randomized(),
    ] {
        assert_eq!(c.validate("disturbance"), Ok(()));
    }
}

#[test]
fn invalid_configs_are_rejected_naming_the_field() {
    let noise = |f: fn(&mut BandNoiseConfig)| {
        let mut n = BandNoiseConfig::default();
        f(&mut n);
        only(|c| c.noise = Some(n))
    };
    let gusts = |f: fn(&mut GustConfig)| {
        let mut g = GustConfig::default();
        f(&mut g);
        only(|c| c.gusts = Some(g))
    };
    let ms = |f: fn(&mut MultiSineConfig)| {
        let mut m = MultiSineConfig::default();
        f(&mut m);
        only(|c| c.multisine = Some(m))
    };
    let cases: Vec<(DisturbanceConfig, &str)> = vec![
        (
            noise(|n| {
                n.f_lo_hz = 5.0;
                n.f_hi_hz = 2.0
            }),
            "disturbance.noise.f_lo_hz",
        ),
        (
            noise(|n| n.f_hi_hz = n.f_lo_hz),
            "disturbance.noise.f_lo_hz",
        ),
        (noise(|n| n.f_lo_hz = 0.0), "disturbance.noise.f_lo_hz"),
        (noise(|n| n.f_hi_hz = 5000.0), "disturbance.noise.f_hi_hz"),
        (noise(|n| n.std[2] = -0.1), "disturbance.noise.std[2]"),
        (
            only(|c| {
                c.mismatch = Some(MismatchConfig {
                    mass_rel: 1.5,
                    ..MismatchConfig::default()
                })
            }),
            "disturbance.mismatch.mass_rel",
        ),
        (
            only(|c| {
                c.mismatch = Some(MismatchConfig {
                    length_rel: -0.1,
                    ..MismatchConfig::default()
                })
            }),
            "disturbance.mismatch.length_rel",
        ),
        (
            ms(|m| m.amplitude[3][1] = f64::NAN),
            "disturbance.multisine.amplitude[3, 1]",
        ),
        (
            ms(|m| m.amplitude[0] = [0.5, 0.1]),
            "disturbance.multisine.amplitude[0]",
        ),
        (
            ms(|m| m.amplitude[5][0] = -0.1),
            "disturbance.multisine.amplitude[5, 0]",
        ),
        (
            ms(|m| m.n_components = 0),
            "disturbance.multisine.n_components",
        ),
        (
            ms(|m| m.n_components = 17),
            "disturbance.multisine.n_components",
        ),
        (
            ms(|m| m.freq_hz = [0.0, 1.0]),
            "disturbance.multisine.freq_hz[0]",
        ),
        (
            ms(|m| m.freq_hz = [2.0, 1.0]),
            "disturbance.multisine.freq_hz",
        ),
        (gusts(|g| g.rate_hz = -1.0), "disturbance.gusts.rate_hz"),
        (
            gusts(|g| g.rate_hz = f64::INFINITY),
            "disturbance.gusts.rate_hz",
        ),
        (
            gusts(|g| g.duration_s = [2.0, 1.0]),
            "disturbance.gusts.duration_s",
        ),
        (
            gusts(|g| g.duration_s = [0.0, 1.0]),
            "disturbance.gusts.duration_s[0]",
        ),
        (
            gusts(|g| g.channel_prob = 1.1),
            "disturbance.gusts.channel_prob",
        ),
        (
            gusts(|g| g.rise_time_s = -0.1),
            "disturbance.gusts.rise_time_s",
        ),
        (
            gusts(|g| g.magnitude[7] = [0.0, f64::INFINITY]),
            "disturbance.gusts.magnitude[7, 1]",
        ),
    ];
    for (cfg, field) in &cases {
        assert_eq!(err_field(cfg), *field, "{cfg:?}");
    }
    // A NaN is reported as not finite.
    let nan = ms(|m| m.amplitude[3][1] = f64::NAN);
    assert!(matches!(
        nan.validate("disturbance"),
        Err(ConfigError::NotFinite { .. })
    ));
}

#[test]
fn invalid_configs_never_panic_when_sampled() {
    let bad = DisturbanceConfig {
        paper: true,
        multisine: Some(MultiSineConfig {
            n_components: 1000,
            amplitude: [[f64::NAN, -1.0]; 8],
            freq_hz: [3.0, -2.0],
        }),
        gusts: Some(GustConfig {
            rate_hz: f64::INFINITY,
            magnitude: [[1.0, -1.0]; 8],
            channel_prob: f64::NAN,
            random_sign: true,
            duration_s: [f64::NAN, 0.0],
            rise_time_s: -1.0,
        }),
        noise: Some(BandNoiseConfig {
            std: [-1.0; 8],
            f_lo_hz: 3.0,
            f_hi_hz: 1.0,
        }),
        mismatch: Some(MismatchConfig {
            mass_rel: f64::NAN,
            inertia_rel: 7.0,
            length_rel: -3.0,
        }),
        payload: Some(uam_env::disturbance::PayloadConfig {
            mass_kg: [f64::NAN, -1.0],
            time_s: [f64::INFINITY, -2.0],
        }),
    };
    assert!(bad.validate("disturbance").is_err());
    for duration in [f64::NAN, -1.0, 0.0, 1.0] {
        let e = bad.sample(1, duration);
        for t in [f64::NAN, f64::INFINITY, -5.0, 0.0, 0.5] {
            let _ = e.eval(t);
        }
    }
    let _ = bad.payload_step(1);
    let p = bad.perturb_plant(&BodyParams::default(), 1);
    assert_eq!(p.validate("plant"), Ok(()));
    let bad_sensor = SensorNoiseConfig {
        xi_std: [f64::NAN; 8],
        xi_dot_std: [-1.0; 8],
    };
    let _ = SensorNoise::new(&bad_sensor, 1).sample();
    // Extreme but valid: an infinite episode is capped, not looped forever.
    let long = only(|c| {
        c.gusts = Some(GustConfig {
            rate_hz: 100.0,
            ..GustConfig::default()
        });
        c.noise = Some(BandNoiseConfig::default())
    });
    let e = long.sample(2, f64::INFINITY);
    // Arrivals stop at MAX_GUSTS; the ~0.4% that drew no channel are dropped.
    let n = e.gusts().len();
    assert!(n <= uam_env::disturbance::MAX_GUSTS && n > 99_000, "{n}");
    assert!(e.eval(1e7).iter().all(|x| x.is_finite()));
    // eval at a non-finite time does not panic and is not silently finite for the noise.
    let n = DisturbanceConfig::randomized().sample(3, EPISODE_S);
    assert!(n.eval(f64::NAN)[0].is_nan());
}

#[test]
fn configs_round_trip_through_toml_and_json() {
    let custom = DisturbanceConfig {
        paper: false,
        multisine: Some(test_multisine()),
        gusts: Some(test_gusts()),
        noise: Some(test_noise()),
        mismatch: Some(MismatchConfig {
            mass_rel: 0.3,
            inertia_rel: 0.0,
            length_rel: 0.9,
        }),
        payload: Some(uam_env::disturbance::PayloadConfig {
            mass_kg: [0.2, 0.4],
            time_s: [1.0, 2.5],
        }),
    };
    for cfg in [
        DisturbanceConfig::default(),
        DisturbanceConfig::paper(),
        DisturbanceConfig::randomized(),
        custom,
    ] {
        let text = toml::to_string(&cfg).unwrap();
        assert_eq!(
            toml::from_str::<DisturbanceConfig>(&text).unwrap(),
            cfg,
            "{text}"
        );
        let json = serde_json::to_string(&cfg).unwrap();
        assert_eq!(
            serde_json::from_str::<DisturbanceConfig>(&json).unwrap(),
            cfg,
            "{json}"
        );
    }
}

#[test]
fn partial_configs_take_defaults_and_unknown_fields_are_errors() {
    let c: DisturbanceConfig = toml::from_str(
        r#"
        paper = true
        [gusts]
        rate_hz = 0.3
        "#,
    )
    .unwrap();
    assert_eq!(
        c,
        DisturbanceConfig {
            paper: true,
            gusts: Some(GustConfig {
                rate_hz: 0.3,
                ..GustConfig::default()
            }),
            ..DisturbanceConfig::default()
        }
    );
    assert_eq!(
        toml::from_str::<DisturbanceConfig>("").unwrap(),
        DisturbanceConfig::default()
    );
    assert!(toml::from_str::<DisturbanceConfig>("[gusts]\nrate = 0.3").is_err());
    assert!(toml::from_str::<DisturbanceConfig>("wind = true").is_err());
    // The sensor noise moved to `sensing.noise`: the old key is unknown here.
    assert!(toml::from_str::<DisturbanceConfig>("[sensor_noise]").is_err());
    assert!(serde_json::from_str::<DisturbanceConfig>(r#"{"noise": {"sigma": 1}}"#).is_err());
    let j: DisturbanceConfig =
        serde_json::from_str(r#"{"noise": {"f_hi_hz": 4.0}, "multisine": null}"#).unwrap();
    assert_eq!(
        j.noise,
        Some(BandNoiseConfig {
            f_hi_hz: 4.0,
            ..BandNoiseConfig::default()
        })
    );
}

#[test]
fn randomized_family_is_of_the_papers_order() {
    // Peak |d| over many episodes: a few N on the position channels, well under 1 N m on the
    // rest, and never zero.
    let cfg = DisturbanceConfig::randomized();
    let mut peak = [0.0f64; 8];
    for seed in 0..20 {
        let e = cfg.sample(seed, EPISODE_S);
        for i in 0..4000 {
            let d = e.eval(0.01 * i as f64);
            for ch in 0..8 {
                peak[ch] = peak[ch].max(d[ch].abs());
            }
        }
    }
    for (ch, p) in peak.iter().enumerate() {
        let (lo, hi) = if ch < 3 { (1.0, 5.0) } else { (0.2, 1.0) };
        assert!(*p > lo && *p < hi, "channel {ch}: peak {p}");
    }
}
