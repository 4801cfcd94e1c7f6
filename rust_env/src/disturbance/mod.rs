//! The lumped external disturbance `d_ext(t)` and the seeded disturbance families
//! (docs/model.md §4).
//!
//! The paper's text breaks off in the middle of its disturbance; docs/model.md §4 completes it as
//! `d_ext = [s, s, s, 0.2 s, 0.2 s, 0.2 s, 0.2 s, 0.2 s]`, `s = sin(pi t / 8)` (N on x, y, z;
//! generalised forces, N m, on phi, theta, psi, q1, q2), see [`paper_d_ext`].
//!
//! For training and evaluation, [`DisturbanceConfig`] adds seeded families, each off unless
//! configured:
//!
//! | family | type | acts on |
//! |---|---|---|
//! | multi-sine | [`MultiSineConfig`] | `d_ext(t)` |
//! | step gusts | [`GustConfig`] | `d_ext(t)` |
//! | band-limited noise | [`BandNoiseConfig`] | `d_ext(t)` |
//! | parameter mismatch | [`MismatchConfig`] | the plant's [`BodyParams`] |
//! | payload mass step | [`PayloadConfig`] | the plant's [`BodyParams`] from a drawn time |
//!
//! (The sensor noise on the measured state, which acts on what the controller sees rather
//! than on the plant, lives in [`crate::sensing`]; it draws from the same kind of stream.)
//!
//! Reproducibility: each family draws from its own ChaCha8 stream of the episode seed, so the
//! same seed gives the same draw on every machine (up to the platform libm's last-ulp rounding
//! of `sin`/`ln`), and enabling one family never changes another's draw.
//!
//! [`DisturbanceConfig::sample`] draws the external part for one episode once (at reset);
//! [`ExternalDisturbance::eval`] is then a cheap, allocation-free pure function of `t`. A
//! simulation evaluates it at the RK4 stage times through
//! [`ExternalDisturbance::eval_with_sines`], with the multi-sine terms from a [`SineGrid`]
//! (phasor rotations along the step grid, within [`SINE_GRID_TOLERANCE`] of `sin`).
//!
//! ```
//! use uam_env::disturbance::DisturbanceConfig;
//! use uam_env::plant::BodyParams;
//!
//! let cfg = DisturbanceConfig::randomized();
//! cfg.validate("disturbance").unwrap();
//! let seed = 7;
//! let d_ext = cfg.sample(seed, 40.0); // once per episode
//! let plant = cfg.perturb_plant(&BodyParams::default(), seed); // the controller keeps the nominal
//! let d = d_ext.eval(1.25); // at each RK4 stage time, N and N m
//! assert!(d.iter().all(|x| x.is_finite()));
//! assert!(plant.m_u != BodyParams::default().m_u);
//! ```

mod gusts;
mod mismatch;
mod multisine;
mod noise;
mod payload;
pub(crate) mod rng;

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

pub use gusts::{Gust, GustConfig, MAX_GUSTS, MAX_GUST_RATE_HZ};
pub use mismatch::{MismatchConfig, MAX_MISMATCH_REL};
pub use multisine::{
    MultiSineConfig, SineComponent, SineGrid, MAX_SINE_COMPONENTS, SINE_ANCHOR_STEPS,
    SINE_GRID_TOLERANCE,
};
pub use noise::{BandNoiseConfig, MAX_NOISE_FREQ_HZ};
pub(crate) use payload::check_range;
pub use payload::{PayloadConfig, PayloadStep, MAX_PAYLOAD_KG};

use crate::error::ConfigError;
use crate::plant::BodyParams;
use crate::types::Vec8;

use gusts::GustTrain;
use noise::BandNoise;

/// The paper's completed disturbance (docs/model.md §4) at time `t` (s):
/// `[s, s, s, 0.2 s, 0.2 s, 0.2 s, 0.2 s, 0.2 s]` with `s = sin(pi t / 8)`; N on x, y, z and
/// N m on the other channels. One `sin`.
#[inline]
pub fn paper_d_ext(t: f64) -> Vec8 {
    let s = (PI / 8.0 * t).sin();
    let r = 0.2 * s;
    Vec8::from([s, s, s, r, r, r, r, r])
}

/// Which disturbances act on an episode. `Default` is no disturbance at all;
/// [`DisturbanceConfig::paper`] is the paper's scenario and
/// [`DisturbanceConfig::randomized`] the documented training/evaluation family.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DisturbanceConfig {
    /// Include the paper's completed disturbance [`paper_d_ext`].
    #[serde(deserialize_with = "crate::error::strict_bool")]
    pub paper: bool,
    /// Random multi-sine on `d_ext`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub multisine: Option<MultiSineConfig>,
    /// Random gusts on `d_ext`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gusts: Option<GustConfig>,
    /// Band-limited Gaussian noise on `d_ext`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise: Option<BandNoiseConfig>,
    /// Plant-parameter mismatch (plant only; the controller keeps the nominal model).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mismatch: Option<MismatchConfig>,
    /// A payload that attaches at the end effector at a drawn time (plant only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub payload: Option<PayloadConfig>,
}

impl DisturbanceConfig {
    /// The paper's scenario: the completed `d_ext` of docs/model.md §4 and nothing else.
    pub fn paper() -> Self {
        DisturbanceConfig {
            paper: true,
            ..Self::default()
        }
    }

    /// The training/evaluation family: the paper's `d_ext` plus these families at their
    /// `Default`, magnitudes of the order of the paper's (1 N on x, y, z; 0.2 N m on the rest):
    ///
    /// - multi-sine ([`MultiSineConfig::default`]): 2 sines per channel, amplitudes
    ///   `U[0, 0.5]` N on x, y, z and `U[0, 0.1]` N m on the others, frequencies
    ///   `U[0.05, 0.5]` Hz, phases `U[0, 2 pi)`;
    /// - gusts ([`GustConfig::default`]): 0.1 gust/s, each channel with probability 0.5,
    ///   magnitudes `U[0.2, 1]` N on x, y, z and `U[0.04, 0.2]` N m on the others, random
    ///   sign, durations `U[0.5, 2]` s, raised-cosine edges of 0.1 s;
    /// - band-limited noise ([`BandNoiseConfig::default`]): std 0.2 N on x, y, z and 0.04 N m
    ///   on the others, band `[0.1, 2]` Hz;
    /// - mismatch ([`MismatchConfig::default`]): +-10% on the masses, base inertias and link
    ///   lengths.
    ///
    /// No payload (the `hard` level adds [`PayloadConfig::default`]). (The randomised
    /// scenario's sensor noise is `sensing.noise`, [`crate::sensing`].)
    pub fn randomized() -> Self {
        DisturbanceConfig {
            paper: true,
            multisine: Some(MultiSineConfig::default()),
            gusts: Some(GustConfig::default()),
            noise: Some(BandNoiseConfig::default()),
            mismatch: Some(MismatchConfig::default()),
            payload: None,
        }
    }

    /// Checks every configured family; `prefix` is the dotted path of this struct (e.g.
    /// `disturbance`), so errors name fields like `disturbance.gusts.duration_s`.
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        if let Some(c) = &self.multisine {
            c.validate(&format!("{prefix}.multisine"))?;
        }
        if let Some(c) = &self.gusts {
            c.validate(&format!("{prefix}.gusts"))?;
        }
        if let Some(c) = &self.noise {
            c.validate(&format!("{prefix}.noise"))?;
        }
        if let Some(c) = &self.mismatch {
            c.validate(&format!("{prefix}.mismatch"))?;
        }
        if let Some(c) = &self.payload {
            c.validate(&format!("{prefix}.payload"))?;
        }
        Ok(())
    }

    /// Draws the external disturbance `d_ext(t)` of one episode of `duration` s (gusts start
    /// in `[0, duration)`; the band noise is periodic with a period `>= duration` and wraps
    /// after it). Call once per episode. Never panics; on a config that fails
    /// [`validate`](Self::validate) the result is unspecified (a NaN or non-positive
    /// `duration` gives no gusts and the shortest noise period).
    pub fn sample(&self, seed: u64, duration: f64) -> ExternalDisturbance {
        ExternalDisturbance {
            paper: self.paper,
            sines: self.multisine.map(|c| c.draw(seed)).unwrap_or_default(),
            gusts: self
                .gusts
                .map(|c| c.draw(seed, duration))
                .unwrap_or_default(),
            noise: self
                .noise
                .and_then(|c| BandNoise::generate(&c, seed, duration)),
        }
    }

    /// The payload of the episode `seed`, or `None` when the family is off.
    pub fn payload_step(&self, seed: u64) -> Option<PayloadStep> {
        self.payload.map(|c| c.draw(seed))
    }

    /// The plant's body parameters for the episode: `nominal` perturbed by the mismatch
    /// family ([`MismatchConfig::perturb`]), or exactly `nominal` when it is off.
    pub fn perturb_plant(&self, nominal: &BodyParams, seed: u64) -> BodyParams {
        match &self.mismatch {
            Some(m) => m.perturb(nominal, seed),
            None => *nominal,
        }
    }
}

/// The external disturbance of one episode, `d_ext(t)`: N on x, y, z and N m on phi, theta,
/// psi, q1, q2. Drawn by [`DisturbanceConfig::sample`]; cloning is cheap (the noise grid is
/// shared). `Default` is zero.
#[derive(Debug, Clone, Default)]
pub struct ExternalDisturbance {
    paper: bool,
    /// Non-zero multi-sine components.
    sines: Vec<SineComponent>,
    gusts: GustTrain,
    noise: Option<BandNoise>,
}

/// The last `(t.to_bits(), d_ext(t) without the sines)` of
/// [`ExternalDisturbance::eval_with_sines`]; `Default` is empty.
#[derive(Debug, Clone, Copy, Default)]
pub struct EvalCache(Option<(u64, Vec8)>);

impl ExternalDisturbance {
    /// No disturbance.
    pub fn zero() -> Self {
        Self::default()
    }

    /// `d_ext(t)` at time `t` (s). A pure function of `t`, allocation-free: one `sin` for the
    /// paper term, one per multi-sine component, a binary search plus the active gusts, and
    /// an O(1) interpolation for the noise.
    #[inline]
    pub fn eval(&self, t: f64) -> Vec8 {
        let mut d = if self.paper {
            paper_d_ext(t)
        } else {
            Vec8::zeros()
        };
        for c in &self.sines {
            d[c.channel] += c.eval(t);
        }
        if !self.gusts.is_empty() {
            self.gusts.add_to(t, &mut d);
        }
        if let Some(n) = &self.noise {
            n.add_to(t, &mut d);
        }
        d
    }

    /// `d_ext(t)` with the multi-sine sum `sines` supplied by the caller (a [`SineGrid`]'s
    /// [`SineGrid::sum_at`]) instead of evaluated, through `cache`: a one-entry memo of the
    /// rest (the paper term, gusts and noise, a pure function of `t`) keyed by the bits of
    /// `t`, so a hit returns exactly the bits a fresh evaluation would (RK4's two midpoint
    /// stages share their time, and a step's last stage time `t + dt` often has the same bits
    /// as the next control update's `(n + 1) dt`). The cache belongs to this disturbance:
    /// clear it when the disturbance is redrawn. Without multi-sine components this is
    /// bit-identical to [`eval`](Self::eval).
    #[inline]
    pub fn eval_with_sines(&self, t: f64, sines: &SineGrid, cache: &mut EvalCache) -> Vec8 {
        let bits = t.to_bits();
        let rest = match cache.0 {
            Some((b, d)) if b == bits => d,
            _ => {
                let d = self.eval_rest(t);
                cache.0 = Some((bits, d));
                d
            }
        };
        if sines.is_empty() {
            rest
        } else {
            rest + sines.sum_at(t)
        }
    }

    /// `d_ext(t)` without the multi-sine components.
    #[inline]
    fn eval_rest(&self, t: f64) -> Vec8 {
        let mut d = if self.paper {
            paper_d_ext(t)
        } else {
            Vec8::zeros()
        };
        if !self.gusts.is_empty() {
            self.gusts.add_to(t, &mut d);
        }
        if let Some(n) = &self.noise {
            n.add_to(t, &mut d);
        }
        d
    }

    /// The multi-sine components on the physics-step grid of step `dt`, at step 0.
    pub fn sine_grid(&self, dt: f64) -> SineGrid {
        SineGrid::new(&self.sines, dt)
    }

    /// Whether `d_ext` is identically zero (nothing configured, or every drawn term zero).
    pub fn is_zero(&self) -> bool {
        !self.paper && self.sines.is_empty() && self.gusts.is_empty() && self.noise.is_none()
    }

    /// Whether the paper's term [`paper_d_ext`] is included.
    pub fn has_paper(&self) -> bool {
        self.paper
    }

    /// The drawn multi-sine components with non-zero amplitude, by channel then component.
    pub fn multisine_components(&self) -> &[SineComponent] {
        &self.sines
    }

    /// The drawn gusts that act on at least one channel, sorted by start time.
    pub fn gusts(&self) -> &[Gust] {
        self.gusts.gusts()
    }

    /// Period of the band-limited noise, s (it wraps after it), or `None` without noise.
    pub fn noise_period(&self) -> Option<f64> {
        self.noise.as_ref().map(BandNoise::period)
    }

    /// Spacing of the noise's interpolation knots, s, or `None` without noise.
    pub fn noise_knot_spacing(&self) -> Option<f64> {
        self.noise.as_ref().map(BandNoise::knot_spacing)
    }
}
