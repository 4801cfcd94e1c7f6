//! The settings contract: a scenario is read once into its typed struct over a named preset,
//! and every error carries its location as data.

use uam_env::error::{Loc, Seg};
use uam_env::{ConfigError, Scenario};

fn loc(segs: &[&dyn Fn() -> Seg]) -> Loc {
    Loc(segs.iter().map(|f| f()).collect())
}

fn k(name: &'static str) -> impl Fn() -> Seg {
    move || Seg::Key(name.to_string())
}

fn i(n: usize) -> impl Fn() -> Seg {
    move || Seg::Index(n)
}

#[test]
fn nested_errors_carry_their_location_as_a_tuple() {
    let cases: [(&str, Loc); 6] = [
        // A range check deep inside a list (validation).
        (
            r#"{"initial": {"xi": [0, 0, 0, 0, 1.5, 0, 0, 0]}}"#,
            loc(&[&k("initial"), &k("xi"), &i(4)]),
        ),
        // A wrong type (the reader).
        (
            r#"{"controller": {"t_a": "x"}}"#,
            loc(&[&k("controller"), &k("t_a")]),
        ),
        // An unknown nested key.
        (
            r#"{"disturbance": {"gusts": {"rate": 1}}}"#,
            loc(&[&k("disturbance"), &k("gusts"), &k("rate")]),
        ),
        // An entry of a list of pairs.
        (
            r#"{"name": "randomized", "disturbance": {"multisine": {"amplitude": [[0, 1], [0, 1], [0, 1], [0, 1], [0, 1], [0, 1], [0, 1], [2, 1]]}}}"#,
            loc(&[&k("disturbance"), &k("multisine"), &k("amplitude"), &i(7)]),
        ),
        // A negative seed names the seed and the range.
        (r#"{"seed": -1}"#, loc(&[&k("seed")])),
        (r#"{"sim": {"dt": -1}}"#, loc(&[&k("sim"), &k("dt")])),
    ];
    for (text, want) in cases {
        let err = Scenario::from_json_str(text).unwrap_err();
        assert_eq!(err.loc(), &want, "{text}: {err}");
        assert!(err.to_string().starts_with(&want.to_string()), "{err}");
    }
    let err = Scenario::from_json_str(r#"{"seed": -1}"#).unwrap_err();
    assert!(err.to_string().contains("[0, 2^64 - 1]"), "{err}");
    // Two indices deep (TOML carries a NaN, JSON cannot).
    let text = "name = 'randomized'\n[disturbance.multisine]\namplitude = [[0, 1], [0, 1], [0, 1], [nan, 1], [0, 1], [0, 1], [0, 1], [0, 1]]\n";
    let err = Scenario::from_toml_str(text).unwrap_err();
    let want = loc(&[
        &k("disturbance"),
        &k("multisine"),
        &k("amplitude"),
        &i(3),
        &i(0),
    ]);
    assert_eq!(err.loc(), &want, "{err}");
    assert!(
        err.to_string()
            .starts_with("disturbance.multisine.amplitude[3, 0] = NaN"),
        "{err}"
    );
    let err = Scenario::from_toml_str("[controller]\nt_a = 'x'\n").unwrap_err();
    assert_eq!(err.loc(), &Loc::parse("controller.t_a"), "{err}");
    assert!(matches!(err, ConfigError::Parse { .. }));
}

#[test]
fn one_text_form_for_locations() {
    let l = Loc::root().key("actions").index(2).index(5);
    assert_eq!(l.to_string(), "actions[2, 5]");
    assert_eq!(Loc::parse("actions[2, 5]"), l);
    assert_eq!(Loc::parse("actions[2][5]"), l);
    let l = Loc::root()
        .key("estimator")
        .key("sigma1_sets")
        .index(2)
        .key("a");
    assert_eq!(l.to_string(), "estimator.sigma1_sets[2].a");
    assert_eq!(Loc::parse(&l.to_string()), l);
    // The check helpers take the text form and keep the data.
    let err = uam_env::error::check::positive("initial.xi_offset[3]", -1.0).unwrap_err();
    assert_eq!(err.loc(), &loc(&[&k("initial"), &k("xi_offset"), &i(3)]));
}

#[test]
fn a_partial_document_merges_onto_the_preset_its_name_selects() {
    let sc = Scenario::from_json_str(r#"{"name": "randomized", "sim": {"duration": 5}}"#)
        .unwrap()
        .into_inner();
    let mut want = Scenario::randomized();
    want.sim.duration = 5.0;
    assert_eq!(sc, want);
    // A nested table merges key by key: the other gust settings stay the preset's.
    let sc = Scenario::from_json_str(
        r#"{"name": "randomized", "disturbance": {"gusts": {"rate_hz": 0.5}}}"#,
    )
    .unwrap();
    let (got, base) = (
        sc.disturbance.gusts.unwrap(),
        Scenario::randomized().disturbance.gusts.unwrap(),
    );
    assert_eq!(got.rate_hz, 0.5);
    assert_ne!(base.rate_hz, 0.5);
    let mut rest = got;
    rest.rate_hz = base.rate_hz;
    assert_eq!(rest, base);
    // null switches a family off; no name (or another label) is the paper's.
    let sc = Scenario::from_json_str(r#"{"name": "randomized", "disturbance": {"gusts": null}}"#)
        .unwrap();
    assert!(sc.disturbance.gusts.is_none() && sc.disturbance.multisine.is_some());
    let sc = Scenario::from_toml_str("name = 'mine'\n[sim]\nduration = 2.0\n").unwrap();
    let mut want = Scenario::paper();
    want.name = "mine".into();
    want.sim.duration = 2.0;
    assert_eq!(sc, want);
}

#[test]
fn the_presets_are_valid() {
    for name in uam_env::PRESETS {
        let sc = Scenario::preset(name).unwrap();
        assert_eq!(sc.name, name);
        sc.validate().unwrap();
    }
}

#[test]
fn the_initial_pitch_bound_is_the_episodes_attitude_bound() {
    // theta(0) = 1.45 lies inside max_abs_theta = 1.5 (valid) and outside the default 1.4;
    // theta(0) = 1.2 lies outside max_abs_theta = 1.0 (it would end the episode at once).
    let ok = Scenario::from_json_str(
        r#"{"sim": {"max_abs_theta": 1.5}, "initial": {"xi": [0, 0, 0, 0, 1.45, 0, 0, 0]}}"#,
    );
    assert!(ok.is_ok(), "{ok:?}");
    for text in [
        r#"{"initial": {"xi": [0, 0, 0, 0, 1.45, 0, 0, 0]}}"#,
        r#"{"sim": {"max_abs_theta": 1.0}, "initial": {"xi": [0, 0, 0, 0, 1.2, 0, 0, 0]}}"#,
        r#"{"sim": {"max_abs_theta": 1.0}, "initial": {"xi": [0, 0, 0, 0, 0.9, 0, 0, 0], "xi_offset": [0, 0, 0, 0, 0.1, 0, 0, 0]}}"#,
    ] {
        let err = Scenario::from_json_str(text).unwrap_err();
        assert_eq!(err.loc(), &loc(&[&k("initial"), &k("xi"), &i(4)]), "{text}");
        assert!(err.to_string().contains("sim.max_abs_theta"), "{err}");
    }
}

#[test]
fn json_numbers_are_read_to_the_nearest_double_as_python_and_toml_read_them() {
    // serde_json's default float parser is best-effort (off by an ulp on some long
    // decimals); with `float_roundtrip` a JSON scenario gets the same bits as the same
    // numbers written in TOML or passed from Python. 17-significant-digit decimals of
    // random doubles, and their shortest round-trip forms.
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    for _ in 0..20_000 {
        let x: f64 = rng.gen_range(1.0..6.0) * 10f64.powi(rng.gen_range(-6..3));
        for text in [format!("{x:.16e}"), format!("{x}"), format!("{:.20}", x)] {
            let want: f64 = text.parse().unwrap();
            let sc = Scenario::from_json_str(&format!(r#"{{"controller": {{"rho_1": {text}}}}}"#))
                .unwrap();
            assert_eq!(sc.controller.rho_1.to_bits(), want.to_bits(), "{text}");
        }
    }
}
