//! Integration tests of the disturbance estimators (docs/model.md §6). Every expected number is
//! computed by hand in the comments (fractions where they are exact), not taken from the
//! implementation's output.

use uam_env::estimator::{
    AnyEstimator, Estimator, EstimatorConfig, EstimatorInput, EstimatorKind, Rule, Triangle,
    TskEstimator, DEFAULT_GAMMA, PAPER_GAMMA, PAPER_SIGMA1_SETS, PAPER_SIGMA2_SETS,
};
use uam_env::plant::Dynamics;
use uam_env::types::{Mat8, Vec8, NDOF};

const TOL: f64 = 1e-12;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + b.abs())
}

macro_rules! assert_close {
    ($a:expr, $b:expr) => {
        assert_close!($a, $b, TOL)
    };
    ($a:expr, $b:expr, $tol:expr) => {{
        let (a, b): (f64, f64) = ($a, $b);
        assert!(
            close(a, b, $tol),
            "{} = {a} but expected {b}",
            stringify!($a)
        );
    }};
}

/// Error vectors whose max-abs values are `s1` and `s2` (the maximum sits in a negative entry
/// of another channel, so the max |.| reduction is exercised).
fn errors(s1: f64, s2: f64) -> (Vec8, Vec8) {
    let mut e1 = Vec8::zeros();
    let mut e2 = Vec8::zeros();
    e1[0] = 0.5 * s1;
    e1[4] = -s1;
    e2[7] = s2;
    e2[2] = -0.25 * s2;
    (e1, e2)
}

/// One step at observation `(s1, s2)` with `minv_delta = z`.
fn step_at<E: Estimator>(
    est: &mut E,
    s1: f64,
    s2: f64,
    z: &Vec8,
    gamma_scale: f64,
    dt: f64,
) -> Vec8 {
    let (e1, e2) = errors(s1, s2);
    let d_true = Vec8::zeros();
    est.step(&EstimatorInput {
        eps1: &e1,
        eps2: &e2,
        minv_delta: z,
        gamma_scale,
        dt,
        d_true: &d_true,
        xi_dot: &d_true,
        dynamics: &unit_dynamics(),
        tau_prev: None,
        delay: 0,
    })
}

/// A unit mass matrix without Coriolis or gravity terms: what only the observer reads.
fn unit_dynamics() -> Dynamics {
    Dynamics {
        m: Mat8::identity(),
        h: Vec8::zeros(),
        g: Vec8::zeros(),
    }
}

fn cfg(kind: EstimatorKind) -> EstimatorConfig {
    EstimatorConfig {
        kind,
        ..EstimatorConfig::default()
    }
}

fn paper(kind: EstimatorKind) -> TskEstimator {
    TskEstimator::new(&cfg(kind)).expect("the default config is valid")
}

fn zero_params() -> [[f64; 3]; NDOF] {
    [[0.0; 3]; NDOF]
}

/// `[[p[0], p[1], p[2]] * (i + 1) for each channel i]`.
fn scaled_params(p: [f64; 3]) -> [[f64; 3]; NDOF] {
    let mut out = [[0.0; 3]; NDOF];
    for (i, row) in out.iter_mut().enumerate() {
        let s = (i + 1) as f64;
        *row = [p[0] * s, p[1] * s, p[2] * s];
    }
    out
}

/// The small base used for E8/E9 and the full-base fallback:
/// R0: sigma1 (0,1,2),   sigma2 (0,1,2), params (i+1) * [1, 0, 10]
/// R1: sigma1 (3,4,6),   sigma2 (0,1,2), params (i+1) * [0, 1, 20]
/// R2: sigma1 (0,1,2),   sigma2 (4,5,7), params (i+1) * [2, 2, -5]
/// R3: sigma1 (10,11,12) sigma2 (10,11,12), params (i+1) * [100, 100, 100]
fn small_rules() -> Vec<Rule> {
    let t = Triangle::new;
    vec![
        Rule {
            sigma1: t(0.0, 1.0, 2.0),
            sigma2: t(0.0, 1.0, 2.0),
            params: scaled_params([1.0, 0.0, 10.0]),
        },
        Rule {
            sigma1: t(3.0, 4.0, 6.0),
            sigma2: t(0.0, 1.0, 2.0),
            params: scaled_params([0.0, 1.0, 20.0]),
        },
        Rule {
            sigma1: t(0.0, 1.0, 2.0),
            sigma2: t(4.0, 5.0, 7.0),
            params: scaled_params([2.0, 2.0, -5.0]),
        },
        Rule {
            sigma1: t(10.0, 11.0, 12.0),
            sigma2: t(10.0, 11.0, 12.0),
            params: scaled_params([100.0, 100.0, 100.0]),
        },
    ]
}

// ---------------------------------------------------------------------------------------------
// Fuzzy sets
// ---------------------------------------------------------------------------------------------

#[test]
fn membership_of_the_paper_triangles() {
    let t = PAPER_SIGMA1_SETS[2]; // (-0.15, 0, 0.2)
    assert_eq!(t, Triangle::new(-0.15, 0.0, 0.2));
    assert_close!(t.membership(0.1), 0.5); // (0.2 - 0.1) / 0.2
    assert_close!(t.membership(0.05), 0.75); // (0.2 - 0.05) / 0.2
    assert_close!(t.membership(-0.075), 0.5); // (-0.075 + 0.15) / 0.15
    assert_eq!(t.membership(0.0), 1.0); // peak
    assert_eq!(t.membership(-0.15), 0.0); // feet
    assert_eq!(t.membership(0.2), 0.0);
    assert_eq!(t.membership(0.3), 0.0); // outside
    assert_eq!(t.membership(-1.0), 0.0);
    assert_eq!(t.membership(f64::NAN), 0.0);
    assert_eq!(t.membership(f64::INFINITY), 0.0);

    let u = PAPER_SIGMA2_SETS[3]; // (2, 2.5, 3.5)
    assert_close!(u.membership(2.25), 0.5); // (2.25 - 2) / 0.5
    assert_close!(u.membership(3.0), 0.5); // (3.5 - 3) / 1
    assert_close!(u.membership(3.25), 0.25); // (3.5 - 3.25) / 1
    assert_eq!(u.membership(1.5), 0.0); // in the gap between (-0.5,0,1) and (2,2.5,3.5)

    // A vertical left side: the peak wins at a == b.
    let v = Triangle::new(0.0, 0.0, 1.0);
    assert_eq!(v.membership(0.0), 1.0);
    assert_close!(v.membership(0.25), 0.75);
    assert_eq!(v.membership(-1e-9), 0.0);
}

// ---------------------------------------------------------------------------------------------
// E5–E7 and the K closest
// ---------------------------------------------------------------------------------------------

/// Observation b = (sigma_1, sigma_2) = (0.3, 1.5): both in gaps of the paper's sets.
///
/// E5 for sigma_1 = 0.3 (sum of |a_i - 0.3|, then / 3), and E6 S = 1 / (1 + d) = 3 / (3 + sum):
///   set 0 (-1.15,-1,-0.8):   1.45 + 1.3 + 1.1 = 3.85, d = 1.283333, S = 3/6.85 = 0.437956
///   set 1 (-0.65,-0.5,-0.3): 0.95 + 0.8 + 0.6 = 2.35, d = 0.783333, S = 3/5.35 = 0.560748
///   set 2 (-0.15,0,0.2):     0.45 + 0.3 + 0.1 = 0.85, d = 0.283333, S = 3/3.85 = 0.779221
///   set 3 (0.35,0.5,0.7):    0.05 + 0.2 + 0.4 = 0.65, d = 0.216667, S = 3/3.65 = 0.821918
///   set 4 (0.85,1,1.2):      0.55 + 0.7 + 0.9 = 2.15, d = 0.716667, S = 3/5.15 = 0.582524
/// for sigma_2 = 1.5:
///   set 0 (-5.5,-5,-4):  7 + 6.5 + 5.5 = 19,  S = 3/22   = 0.136364
///   set 1 (-3,-2.5,-1.5): 4.5 + 4 + 3 = 11.5, S = 3/14.5 = 0.206897
///   set 2 (-0.5,0,1):     2 + 1.5 + 0.5 = 4,  S = 3/7    = 0.428571
///   set 3 (2,2.5,3.5):    0.5 + 1 + 2 = 3.5,  S = 3/6.5  = 0.461538
///   set 4 (4.5,5,6):      3 + 3.5 + 4.5 = 11, S = 3/14   = 0.214286
/// E7 beta_l = min(S1[i1], S2[i2]), l = 5 i1 + i2. The largest is 3/6.5 = 0.461538 for
/// i2 = 3 and every i1 with S1 >= 0.461538, i.e. i1 = 1, 2, 3, 4: a four-way tie between rules
/// 8, 13, 18, 23 (the same S2 value, so bit-identical). K = 3 takes 8, 13, 18 (lower index
/// first). Next: rule 3 (i1 = 0, i2 = 3) with min(0.437956, 0.461538) = 3/6.85, ahead of
/// rule 2 etc. with 3/7 = 0.428571.
#[test]
fn e5_e7_distances_similarities_and_k_closest_with_ties() {
    let b1 = 0.3;
    let b2 = 1.5;
    let sums1 = [3.85, 2.35, 0.85, 0.65, 2.15];
    let sums2 = [19.0, 11.5, 4.0, 3.5, 11.0];
    for (t, s) in PAPER_SIGMA1_SETS.iter().zip(sums1) {
        assert_close!(t.distance(b1), s / 3.0);
        assert_close!(t.similarity(b1), 3.0 / (3.0 + s));
    }
    for (t, s) in PAPER_SIGMA2_SETS.iter().zip(sums2) {
        assert_close!(t.distance(b2), s / 3.0);
        assert_close!(t.similarity(b2), 3.0 / (3.0 + s));
    }
    assert_close!(PAPER_SIGMA1_SETS[0].similarity(b1), 0.437956, 1e-6);
    assert_close!(PAPER_SIGMA2_SETS[3].similarity(b2), 0.461538, 1e-6);

    let est = paper(EstimatorKind::Kfri);
    assert!(!est.is_matched(b1, b2));
    let best = est.k_closest(b1, b2);
    let idx: Vec<usize> = best.iter().map(|p| p.0).collect();
    assert_eq!(idx, vec![8, 13, 18]);
    for &(_, beta) in &best {
        assert_close!(beta, 3.0 / 6.5);
    }

    let five = TskEstimator::new(&EstimatorConfig {
        k: 5,
        ..EstimatorConfig::default()
    })
    .unwrap();
    let best = five.k_closest(b1, b2);
    let idx: Vec<usize> = best.iter().map(|p| p.0).collect();
    assert_eq!(idx, vec![8, 13, 18, 23, 3]);
    assert_close!(best[4].1, 3.0 / 6.85);
}

/// On the paper base at b = (0.3, 1.5) (see above) the new rule comes from rules 8, 13, 18,
/// with equal betas, so the weighted means are plain means. Their sigma_1 sets are 1, 2, 3:
/// left half-widths 0.15, 0.15, 0.15 and right 0.2, 0.2, 0.2, so the new sigma_1 triangle is
/// (0.3 - 0.15, 0.3, 0.3 + 0.2) = (0.15, 0.3, 0.5). Their sigma_2 set is 3 (2, 2.5, 3.5):
/// left 0.5, right 1, so (1.0, 1.5, 2.5). Parameters are all 0, so the new ones are 0.
#[test]
fn interpolated_rule_on_the_paper_base() {
    let mut est = paper(EstimatorKind::Kfri);
    let z = Vec8::zeros();
    let d = step_at(&mut est, 0.3, 1.5, &z, 1.0, 1e-3);
    assert_eq!(d, Vec8::zeros());
    assert_eq!(est.rule_count(), 26);
    assert_eq!(est.rules_added(), 1);
    let r = est.rule(25).unwrap();
    assert_close!(r.sigma1.a, 0.15);
    assert_eq!(r.sigma1.b, 0.3);
    assert_close!(r.sigma1.c, 0.5);
    assert_close!(r.sigma2.a, 1.0);
    assert_eq!(r.sigma2.b, 1.5);
    assert_close!(r.sigma2.c, 2.5);
    assert_eq!(r.params, zero_params());
    // It fires at once (membership 1 at its peak), so the observation is now matched and a
    // second step adds nothing.
    assert!(est.is_matched(0.3, 1.5));
    step_at(&mut est, 0.3, 1.5, &z, 1.0, 1e-3);
    assert_eq!(est.rule_count(), 26);
}

/// E8/E9 and the new triangle on the small base, observation b = (2.5, 1.0), K = 3.
///
/// No rule fires: sigma_1 = 2.5 is outside (0,1,2) and (3,4,6) and (10,11,12).
/// S for sigma_1 = 2.5: (0,1,2): 2.5+1.5+0.5 = 4.5 -> 3/7.5 = 0.4;
///   (3,4,6): 0.5+1.5+3.5 = 5.5 -> 3/8.5 = 6/17; (10,11,12): 25.5 -> 3/28.5.
/// S for sigma_2 = 1.0: (0,1,2): 1+0+1 = 2 -> 3/5 = 0.6; (4,5,7): 3+4+6 = 13 -> 3/16;
///   (10,11,12): 30 -> 3/33.
/// beta: R0 = min(0.4, 0.6) = 0.4 = 544/1360, R1 = min(6/17, 0.6) = 6/17 = 480/1360,
///   R2 = min(0.4, 3/16) = 3/16 = 255/1360, R3 = min(3/28.5, 3/33) = 3/33. K = 3: R0, R1, R2.
/// Weights over sum 1279/1360: w = (544, 480, 255) / 1279.
/// E8 per channel i (all scaled by i+1):
///   a_1 = (544*1 + 480*0 + 255*2) / 1279 = 1054/1279
///   a_2 = (544*0 + 480*1 + 255*2) / 1279 = 990/1279
///   a_0 = (544*10 + 480*20 + 255*(-5)) / 1279 = 13765/1279
/// Half-widths, sigma_1: left (1, 1, 1) -> 1; right (1, 2, 1) -> (544+960+255)/1279 = 1759/1279,
///   so (1.5, 2.5, 2.5 + 1759/1279). sigma_2: left (1, 1, 1) -> 1; right (1, 1, 2) ->
///   (544+480+510)/1279 = 1534/1279, so (0, 1, 1 + 1534/1279).
/// The new rule alone fires (W = 1), nothing adapts (z = 0), so E9 at X = (2.5, 1, 1):
///   d_hat_i = (i+1) (1054*2.5 + 990 + 13765) / 1279 = (i+1) 17390/1279.
#[test]
fn e8_e9_interpolated_consequent_and_triangle() {
    let c = EstimatorConfig {
        k: 3,
        ..EstimatorConfig::default()
    };
    let mut est = TskEstimator::from_rules(&c, small_rules()).unwrap();
    assert!(!est.is_matched(2.5, 1.0));
    let best = est.k_closest(2.5, 1.0);
    assert_eq!(best.iter().map(|p| p.0).collect::<Vec<_>>(), vec![0, 1, 2]);
    assert_close!(best[0].1, 0.4);
    assert_close!(best[1].1, 6.0 / 17.0);
    assert_close!(best[2].1, 3.0 / 16.0);

    let d = step_at(&mut est, 2.5, 1.0, &Vec8::zeros(), 1.0, 1e-3);
    assert_eq!(est.rule_count(), 5);
    let r = est.rule(4).unwrap();
    for i in 0..NDOF {
        let s = (i + 1) as f64;
        assert_close!(r.params[i][0], s * 1054.0 / 1279.0);
        assert_close!(r.params[i][1], s * 990.0 / 1279.0);
        assert_close!(r.params[i][2], s * 13765.0 / 1279.0);
        assert_close!(d[i], s * 17390.0 / 1279.0);
    }
    assert_close!(r.sigma1.a, 1.5);
    assert_eq!(r.sigma1.b, 2.5);
    assert_close!(r.sigma1.c, 2.5 + 1759.0 / 1279.0);
    assert_close!(r.sigma2.a, 0.0);
    assert_eq!(r.sigma2.b, 1.0);
    assert_close!(r.sigma2.c, 1.0 + 1534.0 / 1279.0);

    // The new rule fires at once, so it adapts in the same step: with Gamma_i = 1, z_i = 1,
    // gamma_scale = 1, dt = 0.1 and zeta = 1, each parameter moves by -0.1 X_k, and
    // d_hat_i = (i+1) 17390/1279 - 0.1 |X|^2 with |X|^2 = 6.25 + 1 + 1 = 8.25.
    let c = EstimatorConfig {
        k: 3,
        gamma: [1.0; NDOF],
        ..EstimatorConfig::default()
    };
    let mut est = TskEstimator::from_rules(&c, small_rules()).unwrap();
    let d = step_at(&mut est, 2.5, 1.0, &Vec8::from_element(1.0), 1.0, 0.1);
    let r = est.rule(4).unwrap();
    for i in 0..NDOF {
        let s = (i + 1) as f64;
        assert_close!(r.params[i][0], s * 1054.0 / 1279.0 - 0.25);
        assert_close!(r.params[i][1], s * 990.0 / 1279.0 - 0.1);
        assert_close!(r.params[i][2], s * 13765.0 / 1279.0 - 0.1);
        assert_close!(d[i], s * 17390.0 / 1279.0 - 0.825);
    }
}

// ---------------------------------------------------------------------------------------------
// Matching
// ---------------------------------------------------------------------------------------------

/// At (0.08, 0): rule 12 has mu1 = (0.2 - 0.08) / 0.2 = 0.6 and mu2 = 1 (peak); no other rule
/// fires. Its smaller membership is 0.6: matched at mu_max = 0.5, not at 0.7.
#[test]
fn matching_threshold() {
    let at = |mu_max: f64, kind: EstimatorKind| {
        TskEstimator::new(&EstimatorConfig {
            kind,
            mu_max,
            ..EstimatorConfig::default()
        })
        .unwrap()
    };
    assert_close!(PAPER_SIGMA1_SETS[2].membership(0.08), 0.6);
    let z = Vec8::zeros();

    let mut e = at(0.5, EstimatorKind::Kfri);
    assert!(e.is_matched(0.08, 0.0));
    step_at(&mut e, 0.08, 0.0, &z, 1.0, 1e-3);
    assert_eq!(e.rule_count(), 25);

    // At 0.7 a rule is interpolated (all parameters 0, so its are 0) with its peak at the
    // observation (W = 1), and fires together with rule 12 (W = 0.6): zeta = (0.6, 1) / 1.6.
    // With z_i = 1, gamma_scale = 1, dt = 0.01 each rule moves by -0.01 Gamma_i X zeta_l, so
    // d_hat_i = -0.01 Gamma_i |X|^2 (0.6^2 + 1) / 1.6^2, |X|^2 = 0.08^2 + 0 + 1 = 1.0064.
    let mut e = at(0.7, EstimatorKind::Kfri);
    assert!(!e.is_matched(0.08, 0.0));
    let d = step_at(&mut e, 0.08, 0.0, &Vec8::from_element(1.0), 1.0, 0.01);
    assert_eq!(e.rule_count(), 26);
    assert_eq!(e.rules_added(), 1);
    for i in 0..NDOF {
        assert_close!(d[i], -0.01 * DEFAULT_GAMMA[i] * 1.0064 * 1.36 / 2.56);
    }

    // The reference never interpolates.
    let mut e = at(0.7, EstimatorKind::Tsk);
    step_at(&mut e, 0.08, 0.0, &z, 1.0, 1e-3);
    assert_eq!(e.rule_count(), 25);
    assert_eq!(e.rules_added(), 0);
}

// ---------------------------------------------------------------------------------------------
// Full base
// ---------------------------------------------------------------------------------------------

/// Small base, max_rules = 4 (the initial count), K = 3, Gamma_i = 1, gamma_scale = 1,
/// z_i = 0.5, dt = 0.1, observation b = (1.9, 1.0), X = (1.9, 1, 1).
///
/// Firing: R0 has mu1 = (2 - 1.9)/1 = 0.1, mu2 = 1 (peak) -> W0 = 0.1, not matched (0.1 < 0.5);
/// R2's sigma_2 (4,5,7) and R1's sigma_1 (3,4,6) are 0 there, R3 is far. So zeta0 = 1 and E18
/// moves R0 by dt * (-Gamma z X_k zeta) = -0.05 X_k: channel i (s = i+1) becomes
/// [s - 0.095, -0.05, 10 s - 0.05], so f0 = (s - 0.095) 1.9 - 0.05 + 10 s - 0.05
/// = 11.9 s - 0.2805. Unchanged: f1 = 0*1.9 + s + 20 s = 21 s; f2 = 3.8 s + 2 s - 5 s = 0.8 s.
/// beta: R0: sigma_1 1.9+0.9+0.1 = 2.9 -> 3/5.9 = 30/59 (< 0.6 of sigma_2) -> 30/59;
///   R1: sigma_1 1.1+2.1+4.1 = 7.3 -> 30/103 (< 0.6) -> 30/103; R2: min(30/59, 3/16) = 3/16;
///   R3: min(3/30.3, 3/33) = 3/33. K = 3: R0, R1, R2.
/// d_hat_i = (30/59 f0 + 30/103 f1 + 3/16 f2) / (30/59 + 30/103 + 3/16), and nothing is added.
#[test]
fn full_base_fallback_is_the_weighted_k_closest_consequent() {
    let c = EstimatorConfig {
        k: 3,
        max_rules: 4,
        gamma: [1.0; NDOF],
        ..EstimatorConfig::default()
    };
    let mut est = TskEstimator::from_rules(&c, small_rules()).unwrap();
    let z = Vec8::from_element(0.5);
    let d = step_at(&mut est, 1.9, 1.0, &z, 1.0, 0.1);
    assert_eq!(est.rule_count(), 4);
    assert_eq!(est.rules_added(), 0);
    let (b0, b1, b2) = (30.0 / 59.0, 30.0 / 103.0, 3.0 / 16.0);
    let r0 = est.rule(0).unwrap();
    for i in 0..NDOF {
        let s = (i + 1) as f64;
        assert_close!(r0.params[i][0], s - 0.095);
        assert_close!(r0.params[i][1], -0.05);
        assert_close!(r0.params[i][2], 10.0 * s - 0.05);
        let (f0, f1, f2) = (11.9 * s - 0.2805, 21.0 * s, 0.8 * s);
        assert_close!(d[i], (b0 * f0 + b1 * f1 + b2 * f2) / (b0 + b1 + b2));
    }
    // The other rules did not fire, so they did not adapt.
    assert_eq!(est.rule(1).unwrap(), small_rules()[1]);
    assert_eq!(est.rule(2).unwrap(), small_rules()[2]);
}

#[test]
fn rule_count_never_exceeds_max_rules() {
    let c = EstimatorConfig {
        max_rules: 60,
        ..EstimatorConfig::default()
    };
    let mut est = TskEstimator::new(&c).unwrap();
    let mut rng = Lcg(12345);
    let mut z = Vec8::zeros();
    for n in 0..5000 {
        let s1 = 4.0 * rng.next();
        let s2 = 20.0 * rng.next();
        for v in z.iter_mut() {
            *v = 0.2 * (rng.next() - 0.5);
        }
        let d = step_at(&mut est, s1, s2, &z, 1.0, 1e-3);
        assert!(d.iter().all(|v| v.is_finite()), "step {n}");
        assert!(
            est.rule_count() <= 60,
            "step {n}: {} rules",
            est.rule_count()
        );
        assert_eq!(est.rules_added(), est.rule_count() - 25);
    }
    assert_eq!(est.rule_count(), 60, "the sweep fills the base");
}

/// A small deterministic generator in [0, 1).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

// ---------------------------------------------------------------------------------------------
// Reference estimator and the adaptive law
// ---------------------------------------------------------------------------------------------

#[test]
fn reference_estimator_without_firing_rules_is_zero_and_does_not_adapt() {
    let mut est = paper(EstimatorKind::Tsk);
    let before = est.rule_base_json();
    let z = Vec8::from_element(3.0);
    // (0.3, 1.5) lies in gaps of both inputs: no rule fires.
    let d = step_at(&mut est, 0.3, 1.5, &z, 1.0, 1e-3);
    assert_eq!(d, Vec8::zeros());
    assert_eq!(est.rule_count(), 25);
    assert_eq!(est.rule_base_json(), before);
}

/// One E18 step on the paper base at (0.05, 0.2): only rule 12 fires (mu1 = 0.15/0.2 = 0.75,
/// mu2 = 0.8/1 = 0.8, W = 0.6, zeta = 1); matched. With gamma_scale = 2, z_i = 0.1 (i+1),
/// dt = 0.01 and Gamma = DEFAULT_GAMMA: a_12ik = -0.02 Gamma_i z_i X_k, X = (0.05, 0.2, 1),
/// and d_hat_i = X . a_12i = -0.02 Gamma_i z_i |X|^2 with |X|^2 = 0.0025 + 0.04 + 1 = 1.0425.
/// Same for both kinds (the observation is matched, nothing is interpolated).
#[test]
fn adaptive_law_one_step_by_hand() {
    for kind in [EstimatorKind::Tsk, EstimatorKind::Kfri] {
        let mut est = paper(kind);
        let z = Vec8::from_fn(|i, _| 0.1 * (i + 1) as f64);
        let d = step_at(&mut est, 0.05, 0.2, &z, 2.0, 0.01);
        assert_eq!(est.rule_count(), 25);
        let r = est.rule(12).unwrap();
        let x = [0.05, 0.2, 1.0];
        for i in 0..NDOF {
            let gz = DEFAULT_GAMMA[i] * 0.1 * (i + 1) as f64;
            for (k, xk) in x.iter().enumerate() {
                assert_close!(r.params[i][k], -0.02 * gz * xk);
            }
            assert_close!(d[i], -0.02 * gz * 1.0425);
        }
        for l in (0..25).filter(|&l| l != 12) {
            assert_eq!(est.rule(l).unwrap().params, zero_params());
        }
    }
}

/// E10 normalisation with two firing rules. R0: sigma_1 (0,1,2), sigma_2 (0,1,2), params
/// [1, 0, 0]; R1: sigma_1 (0.5,1.5,2.5), sigma_2 (0,1,2), params [0, 0, 2]. At (1.2, 0.8):
/// R0 mu = ((2-1.2)/1, 0.8/1) = (0.8, 0.8), W0 = 0.64; R1 mu = ((1.2-0.5)/1, 0.8) = (0.7, 0.8),
/// W1 = 0.56; zeta = (0.64, 0.56)/1.2 = (8/15, 7/15). Matched (0.8 > 0.5). Before the step
/// f0 = 1.2, f1 = 2. With Gamma_i = i+1, gamma_scale = 1, z = 1, dt = 0.1 each rule moves by
/// -0.1 (i+1) X zeta_l, so f_l drops by 0.1 (i+1) zeta_l |X|^2, |X|^2 = 1.44 + 0.64 + 1 = 3.08:
/// d_hat_i = 8/15 1.2 + 7/15 2 - 0.1 (i+1) 3.08 (64 + 49)/225.
#[test]
fn normalised_firing_strengths_with_two_rules() {
    let t = Triangle::new;
    let mut p0 = zero_params();
    let mut p1 = zero_params();
    for i in 0..NDOF {
        p0[i] = [1.0, 0.0, 0.0];
        p1[i] = [0.0, 0.0, 2.0];
    }
    let rules = vec![
        Rule {
            sigma1: t(0.0, 1.0, 2.0),
            sigma2: t(0.0, 1.0, 2.0),
            params: p0,
        },
        Rule {
            sigma1: t(0.5, 1.5, 2.5),
            sigma2: t(0.0, 1.0, 2.0),
            params: p1,
        },
    ];
    let c = EstimatorConfig {
        k: 1,
        gamma: std::array::from_fn(|i| (i + 1) as f64),
        ..EstimatorConfig::default()
    };
    let mut est = TskEstimator::from_rules(&c, rules).unwrap();
    let d = step_at(&mut est, 1.2, 0.8, &Vec8::from_element(1.0), 1.0, 0.1);
    assert_eq!(est.rule_count(), 2);
    for i in 0..NDOF {
        let want =
            8.0 / 15.0 * 1.2 + 7.0 / 15.0 * 2.0 - 0.1 * (i + 1) as f64 * 3.08 * 113.0 / 225.0;
        assert_close!(d[i], want);
    }
}

/// The reference fires and adapts on an unmatched observation whose membership is small but
/// non-zero, and never adds a rule: at (0.18, 0) rule 12 has mu = (0.1, 1), zeta = 1.
#[test]
fn reference_adapts_on_weakly_firing_rules() {
    let mut est = paper(EstimatorKind::Tsk);
    let z = Vec8::from_element(1.0);
    let d = step_at(&mut est, 0.18, 0.0, &z, 1.0, 0.01);
    assert_eq!(est.rule_count(), 25);
    // |X|^2 = 0.18^2 + 0 + 1 = 1.0324; d_hat_i = -Gamma_i 0.01 |X|^2.
    for i in 0..NDOF {
        assert_close!(d[i], -DEFAULT_GAMMA[i] * 0.01 * 1.0324);
    }
}

/// The sign of E18, in a closed loop.
///
/// Derivation. The plant is `M xi_ddot + h + G = tau + d` (docs/model.md §3), so with
/// `eps2 = xi_d_dot - xi_dot`, E13 reads `eps2_dot = xi_d_ddot - M^-1 (tau + d - h - G)`.
/// Substituting E16, `tau = h + G + M (xi_d_ddot + eps1) - d_hat + M Xi`, gives
/// `eps2_dot = -eps1 - Xi - M^-1 (d - d_hat)`, and `delta = eps2 - eps2d` obeys
/// `delta_dot = (stabilising terms) - M^-1 d_tilde` with `d_tilde = d - d_hat`.
/// In E21 the `delta` term contributes `2 delta' delta_dot ∋ -2 delta' M^-1 d_tilde
/// = -2 sum_i z_i d_tilde_i` with `z = M^-1 delta` (M symmetric). If the disturbance is
/// exactly representable, `d_tilde_i = X' Ytilde_i zeta` with `Ytilde = Y - Yhat`, and the
/// parameter term is `-2 sum_i tr(Ytilde_i' Gamma_i^-1 Yhat_i_dot)`. With E18,
/// `Yhat_i_dot = -Gamma_i z_i X zeta'`, that is `+2 sum_i z_i X' Ytilde_i zeta
/// = +2 sum_i z_i d_tilde_i`, which cancels the cross term. So the minus sign of E18 is the
/// stabilising one when `z = M^-1 delta` and `delta_dot` contains `-M^-1 (d - d_hat)`.
///
/// The test loop: M = I, `delta_dot = -c delta - (d - d_hat)` with c = 2, the observation held
/// at (0.05, 0.2) (only rule 12 fires, zeta = 1), Gamma_i = 1. Then
/// `d_hat_dot = X' a_dot = -|X|^2 delta` and, with `e = d - d_hat`, `e_dot = |X|^2 delta`:
/// `e_ddot + c e_dot + |X|^2 e = 0`, poles -1 ± 0.21i (|X|^2 = 1.0425), so e decays like
/// exp(-t). With the opposite sign (fed here as `z = -delta`, the same as `Gamma -> -Gamma`)
/// the characteristic polynomial is `s^2 + c s - |X|^2`, with the root
/// `-1 + sqrt(2.0425) = 0.43 > 0`: e grows like exp(0.43 t).
#[test]
fn adaptive_law_sign_drives_the_estimation_error_down() {
    let d = Vec8::from_row_slice(&[1.0, -2.0, 0.5, 3.0, -1.0, 0.25, 2.0, -0.5]);
    let c = EstimatorConfig {
        kind: EstimatorKind::Tsk,
        gamma: [1.0; NDOF],
        ..EstimatorConfig::default()
    };
    let run = |sign: f64, seconds: f64| -> Vec<f64> {
        let mut est = TskEstimator::new(&c).unwrap();
        let dt = 1e-3;
        let mut delta = Vec8::zeros();
        let mut err_norms = Vec::new();
        let steps = (seconds / dt).round() as usize;
        for n in 0..steps {
            let d_hat = step_at(&mut est, 0.05, 0.2, &(delta * sign), 1.0, dt);
            // Semi-implicit: the plant advances with the d_hat formed from the updated base.
            delta += (-2.0 * delta - (d - d_hat)) * dt;
            if (n + 1) % 1000 == 0 {
                err_norms.push((d - d_hat).norm());
            }
        }
        err_norms
    };
    let e0 = d.norm();
    let good = run(1.0, 10.0);
    assert!(good[1] < e0, "decreasing after 2 s: {} vs {e0}", good[1]);
    assert!(good[4] < 0.1 * e0, "after 5 s: {}", good[4]);
    assert!(good[9] < 1e-3 * e0, "after 10 s: {}", good[9]);
    assert!(good.windows(2).all(|w| w[1] < w[0]), "monotone: {good:?}");

    let bad = run(-1.0, 10.0);
    assert!(bad[9] > 10.0 * e0, "the opposite sign diverges: {}", bad[9]);
}

// ---------------------------------------------------------------------------------------------
// Determinism, reset, JSON
// ---------------------------------------------------------------------------------------------

fn sweep<E: Estimator>(est: &mut E, steps: usize) -> Vec<Vec8> {
    let mut rng = Lcg(99);
    let mut out = Vec::with_capacity(steps);
    let (mut s1, mut s2) = (0.0, 0.0);
    for _ in 0..steps {
        s1 = (s1 + 0.05 * (rng.next() - 0.45)).abs();
        s2 = (s2 + 0.2 * (rng.next() - 0.45)).abs();
        let z = Vec8::from_fn(|i, _| (i as f64 + 1.0) * (rng.next() - 0.5));
        out.push(step_at(est, s1, s2, &z, 1.0 + rng.next(), 1e-3));
    }
    out
}

#[test]
fn determinism_and_reset() {
    let mut a = AnyEstimator::new(&EstimatorConfig::default()).unwrap();
    let mut b = AnyEstimator::new(&EstimatorConfig::default()).unwrap();
    let fresh = a.rule_base_json();
    let ra = sweep(&mut a, 4000);
    let rb = sweep(&mut b, 4000);
    assert!(a.rules_added() > 0, "the sweep must exercise K-FRI");
    let bits = |v: &[Vec8]| -> Vec<u64> {
        v.iter()
            .flat_map(|x| x.iter().map(|f| f.to_bits()))
            .collect()
    };
    assert_eq!(bits(&ra), bits(&rb));
    assert_eq!(a.rule_base_json(), b.rule_base_json());
    // A clone continues identically.
    let mut c = a.clone();
    assert_eq!(bits(&sweep(&mut a, 500)), bits(&sweep(&mut c, 500)));

    a.reset();
    assert_eq!(a.rule_count(), 25);
    assert_eq!(a.rules_added(), 0);
    assert_eq!(a.rule_base_json(), fresh);
    assert_eq!(bits(&sweep(&mut a, 4000)), bits(&ra));
}

#[test]
fn reset_restores_a_custom_initial_base() {
    let c = EstimatorConfig::default();
    let mut est = TskEstimator::from_rules(&c, small_rules()).unwrap();
    sweep(&mut est, 2000);
    est.reset();
    assert_eq!(est.rules().collect::<Vec<_>>(), small_rules());
    assert_eq!(est.initial_rule_count(), 4);
}

#[test]
fn rule_base_json_round_trips() {
    let mut est = AnyEstimator::new(&EstimatorConfig::default()).unwrap();
    let v = est.rule_base_json();
    assert_eq!(v["rules"].as_array().unwrap().len(), 25);
    assert_eq!(v["rule_count"], 25);
    assert_eq!(v["kind"], "kfri");
    let text = serde_json::to_string(&v).unwrap();
    let back: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(back, v);

    // Rule 7 is sigma_1 set 1 with sigma_2 set 2.
    let r7 = &v["rules"][7];
    assert_eq!(r7["index"], 7);
    assert_eq!(r7["sigma1"]["b"], -0.5);
    assert_eq!(r7["sigma2"]["b"], 0.0);
    assert_eq!(r7["params"].as_array().unwrap().len(), NDOF);
    assert_eq!(r7["params"][0].as_array().unwrap().len(), 3);

    step_at(&mut est, 0.3, 1.5, &Vec8::zeros(), 1.0, 1e-3);
    let v = est.rule_base_json();
    assert_eq!(v["rules"].as_array().unwrap().len(), 26);
    assert_eq!(v["rules_added"], 1);
    let text = serde_json::to_string_pretty(&v).unwrap();
    assert_eq!(serde_json::from_str::<serde_json::Value>(&text).unwrap(), v);

    assert_eq!(
        AnyEstimator::new(&cfg(EstimatorKind::None))
            .unwrap()
            .rule_base_json(),
        serde_json::Value::Null
    );
    assert_eq!(
        AnyEstimator::new(&cfg(EstimatorKind::Oracle))
            .unwrap()
            .rule_base_json(),
        serde_json::Value::Null
    );
}

// ---------------------------------------------------------------------------------------------
// Kinds, config, robustness
// ---------------------------------------------------------------------------------------------

#[test]
fn none_and_oracle() {
    let d_true = Vec8::from_fn(|i, _| i as f64 - 3.5);
    let (e1, e2) = errors(0.3, 1.5);
    let z = Vec8::from_element(1.0);
    let input = EstimatorInput {
        eps1: &e1,
        eps2: &e2,
        minv_delta: &z,
        gamma_scale: 1.0,
        dt: 1e-3,
        d_true: &d_true,
        xi_dot: &z,
        dynamics: &unit_dynamics(),
        tau_prev: None,
        delay: 0,
    };
    let mut none = AnyEstimator::new(&cfg(EstimatorKind::None)).unwrap();
    let mut oracle = AnyEstimator::new(&cfg(EstimatorKind::Oracle)).unwrap();
    assert_eq!(none.step(&input), Vec8::zeros());
    assert_eq!(oracle.step(&input), d_true);
    assert_eq!(none.kind(), EstimatorKind::None);
    assert_eq!(oracle.kind(), EstimatorKind::Oracle);
    assert_eq!((none.rule_count(), oracle.rules_added()), (0, 0));
    none.reset();
    oracle.reset();

    let kfri = AnyEstimator::new(&EstimatorConfig::default()).unwrap();
    assert_eq!(kfri.kind(), EstimatorKind::Kfri);
    assert_eq!(kfri.rule_count(), 25);
    assert_eq!(
        AnyEstimator::new(&cfg(EstimatorKind::Tsk)).unwrap().kind(),
        EstimatorKind::Tsk
    );
}

#[test]
fn defaults_and_serde() {
    let c = EstimatorConfig::default();
    assert_eq!(c.kind, EstimatorKind::Kfri);
    assert_eq!(c.sigma1_sets, PAPER_SIGMA1_SETS.to_vec());
    assert_eq!(c.sigma2_sets, PAPER_SIGMA2_SETS.to_vec());
    assert_eq!((c.k, c.mu_max, c.max_rules), (3, 0.5, 4096));
    assert_eq!(c.gamma, [200.0, 160.0, 160.0, 0.5, 0.8, 1.2, 0.04, 0.002]);
    assert_eq!(
        PAPER_GAMMA,
        [200.0, 160.0, 160.0, 0.5, 0.8, 1.2, 470.0, 470.0]
    );
    c.validate("estimator").unwrap();

    let parsed: EstimatorConfig = serde_json::from_str("{}").unwrap();
    assert_eq!(parsed, c);
    let parsed: EstimatorConfig = serde_json::from_str(
        r#"{"kind": "tsk", "k": 2, "sigma1_sets": [{"a": 0, "b": 1, "c": 2}]}"#,
    )
    .unwrap();
    assert_eq!(parsed.kind, EstimatorKind::Tsk);
    assert_eq!(parsed.k, 2);
    assert_eq!(parsed.sigma1_sets, vec![Triangle::new(0.0, 1.0, 2.0)]);
    for (name, kind) in [
        ("kfri", EstimatorKind::Kfri),
        ("tsk", EstimatorKind::Tsk),
        ("none", EstimatorKind::None),
        ("oracle", EstimatorKind::Oracle),
        ("observer", EstimatorKind::Observer),
    ] {
        assert_eq!(serde_json::to_string(&kind).unwrap(), format!("\"{name}\""));
        assert_eq!(kind.as_str(), name);
    }
    assert!(serde_json::from_str::<EstimatorConfig>(r#"{"K": 3}"#).is_err());
    assert!(serde_json::from_str::<EstimatorConfig>(r#"{"kind": "KFRI"}"#).is_err());
    let text = serde_json::to_string(&c).unwrap();
    assert_eq!(serde_json::from_str::<EstimatorConfig>(&text).unwrap(), c);
}

#[test]
fn invalid_configs_name_their_field() {
    let field_of = |c: EstimatorConfig| -> String {
        let err = c.validate("estimator").expect_err("must be invalid");
        // The constructor reports the same error (compared as text: NaN != NaN).
        let from_new = AnyEstimator::new(&c).expect_err("must be invalid");
        assert_eq!(from_new.to_string(), err.to_string());
        err.field().to_string()
    };
    let d = EstimatorConfig::default;
    assert_eq!(field_of(EstimatorConfig { k: 0, ..d() }), "estimator.k");
    assert_eq!(field_of(EstimatorConfig { k: 26, ..d() }), "estimator.k");
    assert_eq!(
        field_of(EstimatorConfig { mu_max: 1.5, ..d() }),
        "estimator.mu_max"
    );
    assert_eq!(
        field_of(EstimatorConfig {
            mu_max: -0.1,
            ..d()
        }),
        "estimator.mu_max"
    );
    assert_eq!(
        field_of(EstimatorConfig {
            mu_max: f64::NAN,
            ..d()
        }),
        "estimator.mu_max"
    );
    assert_eq!(
        field_of(EstimatorConfig {
            max_rules: 24,
            ..d()
        }),
        "estimator.max_rules"
    );
    let mut g = DEFAULT_GAMMA;
    g[6] = f64::NAN;
    assert_eq!(
        field_of(EstimatorConfig { gamma: g, ..d() }),
        "estimator.gamma[6]"
    );
    let mut g = DEFAULT_GAMMA;
    g[3] = 0.0;
    assert_eq!(
        field_of(EstimatorConfig { gamma: g, ..d() }),
        "estimator.gamma[3]"
    );
    let mut g = DEFAULT_GAMMA;
    g[0] = -200.0;
    assert_eq!(
        field_of(EstimatorConfig { gamma: g, ..d() }),
        "estimator.gamma[0]"
    );

    let mut s = PAPER_SIGMA1_SETS.to_vec();
    s[2] = Triangle::new(0.1, 0.0, 0.2); // a > b
    let c = EstimatorConfig {
        sigma1_sets: s,
        ..d()
    };
    let err = c.validate("estimator").unwrap_err();
    assert_eq!(err.field(), "estimator.sigma1_sets[2]");
    assert!(err.to_string().contains("a <= b <= c"), "{err}");
    let mut s = PAPER_SIGMA2_SETS.to_vec();
    s[4] = Triangle::new(1.0, 1.0, 1.0); // a == c
    assert_eq!(
        field_of(EstimatorConfig {
            sigma2_sets: s,
            ..d()
        }),
        "estimator.sigma2_sets[4]"
    );
    let mut s = PAPER_SIGMA2_SETS.to_vec();
    s[0] = Triangle::new(f64::NEG_INFINITY, 0.0, 1.0);
    assert_eq!(
        field_of(EstimatorConfig {
            sigma2_sets: s,
            ..d()
        }),
        "estimator.sigma2_sets[0]"
    );
    assert_eq!(
        field_of(EstimatorConfig {
            sigma2_sets: vec![],
            ..d()
        }),
        "estimator.sigma2_sets"
    );

    // k <= the initial rule count, with a smaller grid (2 x 1 = 2 rules).
    let small = EstimatorConfig {
        sigma1_sets: PAPER_SIGMA1_SETS[..2].to_vec(),
        sigma2_sets: PAPER_SIGMA2_SETS[..1].to_vec(),
        max_rules: 10,
        ..d()
    };
    assert_eq!(field_of(small.clone()), "estimator.k");
    assert!(EstimatorConfig { k: 2, ..small }
        .validate("estimator")
        .is_ok());

    // The prefix is the caller's.
    let err = EstimatorConfig { k: 0, ..d() }
        .validate("scenario.estimator")
        .unwrap_err();
    assert_eq!(err.field(), "scenario.estimator.k");

    // from_rules.
    let err = TskEstimator::from_rules(&d(), vec![]).unwrap_err();
    assert_eq!(err.field(), "estimator.rules");
    let mut rules = small_rules();
    rules[1].sigma2 = Triangle::new(2.0, 1.0, 3.0);
    let err = TskEstimator::from_rules(&d(), rules).unwrap_err();
    assert_eq!(err.field(), "estimator.rules[1].sigma2");
    let mut rules = small_rules();
    rules[3].params[5][1] = f64::INFINITY;
    let err = TskEstimator::from_rules(&d(), rules).unwrap_err();
    assert_eq!(err.field(), "estimator.rules[3].params");
    let err =
        TskEstimator::from_rules(&EstimatorConfig { k: 5, ..d() }, small_rules()).unwrap_err();
    assert_eq!(err.field(), "estimator.k");
    let err = TskEstimator::from_rules(&cfg(EstimatorKind::Oracle), small_rules()).unwrap_err();
    assert_eq!(err.field(), "estimator.kind");
}

#[test]
fn non_finite_and_extreme_inputs_do_not_panic() {
    let mut est = paper(EstimatorKind::Kfri);
    let before = est.rule_base_json();
    let z = Vec8::from_element(1.0);
    let d = step_at(&mut est, f64::NAN, 0.0, &z, 1.0, 1e-3);
    assert_eq!(d, Vec8::zeros());
    let d = step_at(&mut est, 0.0, f64::INFINITY, &z, 1.0, 1e-3);
    assert_eq!(d, Vec8::zeros());
    let d = step_at(&mut est, 0.0, 0.0, &Vec8::from_element(f64::NAN), 1.0, 1e-3);
    assert_eq!(d, Vec8::zeros());
    let d = step_at(&mut est, 0.0, 0.0, &z, f64::NAN, 1e-3);
    assert_eq!(d, Vec8::zeros());
    assert_eq!(
        est.rule_base_json(),
        before,
        "non-finite inputs leave the base untouched"
    );

    // Extreme but finite observations: no panic, the base stays bounded.
    for &(s1, s2) in &[
        (1e300, 1e300),
        (f64::MAX, 0.0),
        (0.0, f64::MAX),
        (f64::MAX, f64::MAX),
        (1e-300, 5e-324),
    ] {
        step_at(&mut est, s1, s2, &z, 1.0, 1e-3);
        step_at(&mut est, s1, s2, &z, 1.0, 1e-3);
    }
    assert!(est.rule_count() <= 4096);
    // A tiny base that is full: the fallback at an extreme observation does not panic.
    let c = EstimatorConfig {
        max_rules: 25,
        ..EstimatorConfig::default()
    };
    let mut full = TskEstimator::new(&c).unwrap();
    step_at(&mut full, f64::MAX, f64::MAX, &z, 1.0, 1e-3);
    assert_eq!(full.rule_count(), 25);
}

#[test]
fn estimators_are_send_sync_clone() {
    fn check<T: Send + Sync + Clone + std::fmt::Debug>() {}
    check::<AnyEstimator>();
    check::<TskEstimator>();
}

#[test]
fn output_filter_step_response_by_hand() {
    // tau = 0.05 s stepped every 0.01 s: after the first input (passed through) a unit step
    // reaches 1 - e^(-n 0.2) after n more steps; tau = 0 is the identity.
    use uam_env::estimator::OutputFilter;
    let mut f = OutputFilter::new(0.05, 0.01);
    assert_eq!(f.apply(&Vec8::zeros()), Vec8::zeros());
    for n in 1..=20 {
        let y = f.apply(&Vec8::repeat(1.0));
        let want = 1.0 - (-0.2 * n as f64).exp();
        assert!(close(y[3], want, 1e-12), "step {n}: {} vs {want}", y[3]);
    }
    f.reset();
    assert_eq!(f.apply(&Vec8::repeat(2.5)), Vec8::repeat(2.5));
    let mut id = OutputFilter::new(0.0, 0.01);
    for v in [1.0, -3.0, 7.5] {
        assert_eq!(id.apply(&Vec8::repeat(v)), Vec8::repeat(v));
    }
}

// ---------------------------------------------------------------------------------------------
// Disturbance observer (kind `observer`, docs/model.md §6.9)
// ---------------------------------------------------------------------------------------------

/// A constant external disturbance (N on x, y, z; N m on the rest).
const D_CONST: [f64; NDOF] = [0.8, -0.5, 1.2, 0.03, -0.04, 0.02, 0.05, -0.03];

/// The observer's estimates along a hand-made closed loop on the exact RK4 plant (the
/// paper's bodies, physics step 1 ms, control period 2 ms): a PD on the nominal model holds
/// the paper's initial pose while sines of 0.5 N (0.01 N m) at 3-6.5 Hz excite every channel,
/// so consecutive commands differ; `D_CONST` acts throughout. The observer sees the true
/// state `delay` updates late (held at the first one before), and is not in the loop.
/// Returns `(t_k, d_hat_k)` per update and the observer's `T`.
fn observer_on_exact_plant(tau_s: f64, delay: usize, duration: f64) -> (Vec<(f64, Vec8)>, f64) {
    use uam_env::plant::{Plant, State};
    let sc = uam_env::Scenario::paper();
    let plant = Plant::new(sc.model);
    let (dt, divisor) = (1e-3, 2);
    let period = dt * divisor as f64;
    let mut est = AnyEstimator::new(&EstimatorConfig {
        kind: EstimatorKind::Observer,
        observer_tau_s: tau_s,
        ..EstimatorConfig::default()
    })
    .unwrap();
    let xi0 = Vec8::from(sc.initial.xi);
    let d = Vec8::from(D_CONST);
    let mut s = State {
        xi: xi0,
        xi_dot: Vec8::zeros(),
    };
    let (mut history, mut out) = (Vec::<State>::new(), Vec::new());
    let mut tau_prev: Option<Vec8> = None;
    let zero = Vec8::zeros();
    let n = (duration / period).round() as usize;
    for k in 0..=n {
        let t = k as f64 * period;
        history.push(s);
        let seen = history[k.saturating_sub(delay)];
        let dyn_seen = plant.dynamics(&seen.xi, &seen.xi_dot);
        let d_hat = est.step(&EstimatorInput {
            eps1: &zero,
            eps2: &zero,
            minv_delta: &zero,
            gamma_scale: 1.0,
            dt: period,
            d_true: &zero,
            xi_dot: &seen.xi_dot,
            dynamics: &dyn_seen,
            tau_prev: tau_prev.as_ref(),
            delay,
        });
        out.push((t, d_hat));
        let dyn_now = plant.dynamics(&s.xi, &s.xi_dot);
        let accel = (xi0 - s.xi) * 400.0 - s.xi_dot * 40.0;
        let excite = Vec8::from_fn(|i, _| {
            let amp = if i < 3 { 0.5 } else { 0.01 };
            amp * (2.0 * std::f64::consts::PI * (3.0 + 0.5 * i as f64) * t).sin()
        });
        let tau = dyn_now.m * accel + dyn_now.h + dyn_now.g + excite;
        for j in 0..divisor {
            s = plant
                .rk4_step(&s, t + j as f64 * dt, dt, &tau, |_| d)
                .unwrap();
        }
        tau_prev = Some(tau);
    }
    (out, period)
}

/// The largest relative deviation of the estimates from the delayed first-order step
/// response `(1 - exp(-(t - latency) / tau)) d` (0 before `latency`).
fn step_response_error(run: &[(f64, Vec8)], tau_s: f64, latency: f64) -> f64 {
    let d = Vec8::from(D_CONST);
    run.iter()
        .map(|(t, d_hat)| {
            let s = if *t > latency + 1e-12 {
                1.0 - (-(t - latency) / tau_s).exp()
            } else {
                0.0
            };
            (d_hat - d * s).amax() / d.amax()
        })
        .fold(0.0, f64::max)
}

#[test]
fn observer_step_response_on_an_exact_plant_is_first_order_in_observer_tau_s() {
    // Exact model, no noise, no latency: every d_meas is the constant disturbance up to the
    // mean-value error of differencing over one period (M_n and h_n at the end of the
    // interval, the acceleration averaged over it), so d_hat_k = (1 - (1 - a)^k) d with
    // (1 - a)^k = exp(-k T / tau): the continuous step response at the sample times.
    // Measured: single d_meas within 1.3e-3 of |d|_inf (z, during the arm's start-up swing);
    // the estimates within 7.6e-4, 4.5e-4, 1.5e-4 of |d|_inf for tau = 0.02, 0.05, 0.2 s
    // over max(1 s, 10 tau), hence the tolerance 1e-3. Pairing the difference with a command one update
    // off is wrong by the excitation's step, ~0.5 N 2 pi 4 Hz 2 ms = 2.5e-2 N (2e-2 of |d|).
    for tau_s in [0.02, 0.05, 0.2] {
        let (run, period) = observer_on_exact_plant(tau_s, 0, (10.0 * tau_s).max(1.0));
        assert_eq!(
            run[0].1,
            Vec8::zeros(),
            "no previous velocity at the first update"
        );
        let err = step_response_error(&run, tau_s, 0.0);
        assert!(
            err < 1e-3,
            "tau {tau_s}: off the step response by {err} of |d|"
        );
        // At t = tau: (1 - e^-1) d.
        let k = (tau_s / period).round() as usize;
        let d = Vec8::from(D_CONST);
        let want = d * (1.0 - (-1.0f64).exp());
        let (t, d_hat) = run[k];
        assert!((t - tau_s).abs() < 1e-12);
        assert!(
            (d_hat - want).amax() <= 1e-3 * d.amax(),
            "tau {tau_s}: at t = tau {d_hat} vs (1 - 1/e) d = {want}"
        );
        // Converged after 10 tau or more (e^-10 = 4.5e-5).
        let last = run.last().unwrap().1;
        assert!((last - d).amax() <= 1e-3 * d.amax(), "end {last} vs d {d}");
    }
}

#[test]
fn observer_pairs_a_delayed_measurement_with_the_command_that_caused_it() {
    // The state seen 3 updates (6 ms) late: the first velocity difference is seen at update
    // 4 (interval 0 -> 1, driven by command 0), so the step response starts at the latency.
    // Same tolerance as without latency (the alignment leaves the same differencing error).
    let tau_s = 0.05;
    let (run, period) = observer_on_exact_plant(tau_s, 3, 0.5);
    for (_, d_hat) in &run[..4] {
        assert_eq!(*d_hat, Vec8::zeros(), "before the first aligned pair");
    }
    let err = step_response_error(&run, tau_s, 3.0 * period);
    assert!(err < 1e-3, "off the delayed step response by {err} of |d|");
}

#[test]
fn observer_reset_and_determinism() {
    let (a, _) = observer_on_exact_plant(0.05, 2, 0.2);
    let (b, _) = observer_on_exact_plant(0.05, 2, 0.2);
    assert_eq!(a, b);
    let mut est = AnyEstimator::new(&cfg(EstimatorKind::Observer)).unwrap();
    assert_eq!(est.kind(), EstimatorKind::Observer);
    assert_eq!((est.rule_count(), est.rules_added()), (0, 0));
    assert_eq!(est.rule_base_json(), serde_json::Value::Null);
    let zero = Vec8::zeros();
    let dynamics = unit_dynamics();
    let v = Vec8::from_element(1.0);
    let tau = Vec8::from_element(2.0);
    let mut input = EstimatorInput {
        eps1: &zero,
        eps2: &zero,
        minv_delta: &zero,
        gamma_scale: 1.0,
        dt: 0.01,
        d_true: &zero,
        xi_dot: &zero,
        dynamics: &dynamics,
        tau_prev: None,
        delay: 0,
    };
    assert_eq!(est.step(&input), Vec8::zeros());
    // Unit M, no h or G: d_meas = (1 - 0) / 0.01 - 2 = 98, a = 1 - exp(-0.01 / 0.05).
    input.xi_dot = &v;
    input.tau_prev = Some(&tau);
    let a = 1.0 - (-0.2f64).exp();
    let first = est.step(&input);
    for i in 0..NDOF {
        assert_close!(first[i], 98.0 * a, 1e-14);
    }
    // Reset forgets the velocity: the same step again estimates 0.
    est.reset();
    assert_eq!(est.step(&input), Vec8::zeros());
}

#[test]
fn observer_time_constant_is_validated_by_name() {
    for bad in [0.0, -0.05, f64::NAN, f64::INFINITY, 10.5] {
        let c = EstimatorConfig {
            kind: EstimatorKind::Observer,
            observer_tau_s: bad,
            ..EstimatorConfig::default()
        };
        let e = AnyEstimator::new(&c).unwrap_err();
        assert_eq!(e.field(), "estimator.observer_tau_s", "{bad}: {e}");
        assert!(e.to_string().contains("(0, 10]"), "{e}");
        // Checked whatever the kind, as every field.
        let e = EstimatorConfig {
            kind: EstimatorKind::Kfri,
            ..c
        }
        .validate("estimator")
        .unwrap_err();
        assert_eq!(e.field(), "estimator.observer_tau_s");
    }
    for good in [1e-6, 0.05, 10.0] {
        EstimatorConfig {
            observer_tau_s: good,
            ..cfg(EstimatorKind::Observer)
        }
        .validate("estimator")
        .unwrap();
    }
    assert_eq!(EstimatorConfig::default().observer_tau_s, 0.05);
}
