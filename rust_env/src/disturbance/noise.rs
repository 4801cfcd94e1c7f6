//! Band-limited Gaussian noise, generated once per episode on a grid and interpolated.
//!
//! Generation is spectral synthesis: on a grid of `N` knots (a power of two) spanning a period
//! `T_p >= duration`, every DFT bin `k` with `f_lo <= k / T_p <= f_hi` gets an independent
//! complex Gaussian coefficient, every other bin zero, and one inverse FFT (RustFFT's) gives
//! the signal and (by the same FFT, spectral differentiation packed in the imaginary part) its
//! exact time derivative at the knots. Each channel is then scaled so that its RMS over the period
//! is exactly the requested standard deviation (its mean over the period is exactly 0: the DC
//! bin is out of band). Between knots the signal is a cubic Hermite interpolant of the values
//! and exact derivatives, so evaluation is O(1) in `t` and C1-continuous.
//!
//! The signal is periodic with period `T_p`: beyond `T_p` (in particular beyond the
//! `duration` it was generated for) it *wraps*, seamlessly, since the synthesis is periodic.

use std::f64::consts::TAU;
use std::fmt;
use std::sync::{Arc, Mutex, OnceLock};

use nalgebra::Complex;
use rustfft::{Fft, FftPlannerScalar};
use serde::{Deserialize, Serialize};

use super::rng::{family_rng, gaussian_pair, stream};
use crate::error::{check, ConfigError};
use crate::types::{Vec8, NDOF};

/// Largest allowed [`BandNoiseConfig::f_hi_hz`], Hz.
pub const MAX_NOISE_FREQ_HZ: f64 = 1000.0;

/// Knots per period of the band's upper frequency. With exact knot derivatives the Hermite
/// interpolation error is below `(2 pi / 16)^4 / 384 ~ 6e-5` of a sine's amplitude at `f_hi`.
const KNOTS_PER_PERIOD: f64 = 16.0;
/// The period is at least this many bin spacings wide over the band, so even a short episode
/// gets a band with several random bins (its std is then well defined).
const MIN_BINS_IN_BAND: f64 = 8.0;
const MIN_KNOTS: usize = 64;
/// Memory bound: `2^18` knots x 16 f64 = 32 MiB. Longer or wider-band requests wrap sooner.
const MAX_KNOTS: usize = 1 << 18;

/// Band-limited Gaussian noise on every channel: zero mean, flat spectrum on
/// `[f_lo_hz, f_hi_hz]`, zero outside, standard deviation `std[i]` on channel `i`. The band is
/// shared by all channels; their draws are independent.
///
/// The `Default` (used by [`DisturbanceConfig::randomized`](super::DisturbanceConfig::randomized))
/// is std 0.2 N on x, y, z and 0.04 on the other channels, band `[0.1, 2]` Hz.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BandNoiseConfig {
    /// Per-channel standard deviation, `>= 0`: N for x, y, z; N m for the other channels.
    pub std: [f64; NDOF],
    /// Lower band edge, Hz, `> 0`.
    pub f_lo_hz: f64,
    /// Upper band edge, Hz, `> f_lo_hz` and `<= 1000`.
    pub f_hi_hz: f64,
}

impl Default for BandNoiseConfig {
    fn default() -> Self {
        BandNoiseConfig {
            std: [0.2, 0.2, 0.2, 0.04, 0.04, 0.04, 0.04, 0.04],
            f_lo_hz: 0.1,
            f_hi_hz: 2.0,
        }
    }
}

impl BandNoiseConfig {
    /// Checks every field; `prefix` is the dotted path of this struct (e.g.
    /// `disturbance.noise`).
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        for (i, s) in self.std.iter().enumerate() {
            check::non_negative(&format!("{prefix}.std[{i}]"), *s)?;
        }
        let lo = format!("{prefix}.f_lo_hz");
        check::positive(&lo, self.f_lo_hz)?;
        check::in_closed(
            &format!("{prefix}.f_hi_hz"),
            self.f_hi_hz,
            0.0,
            MAX_NOISE_FREQ_HZ,
        )?;
        if self.f_lo_hz < self.f_hi_hz {
            Ok(())
        } else {
            Err(ConfigError::invalid(
                lo,
                format!(
                    "band [{}, {}] Hz is empty: allowed f_lo_hz < f_hi_hz",
                    self.f_lo_hz, self.f_hi_hz
                ),
            ))
        }
    }
}

/// Value and time derivative of all channels at one knot.
#[derive(Clone, Copy)]
struct Knot {
    v: [f64; NDOF],
    d: [f64; NDOF],
}

/// The generated noise of one episode. Cloning shares the knots.
#[derive(Clone)]
pub(crate) struct BandNoise {
    knots: Arc<[Knot]>,
    /// Knot spacing, s.
    h: f64,
    inv_h: f64,
    /// Period, s (`knots.len() * h`).
    period: f64,
}

impl fmt::Debug for BandNoise {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("BandNoise")
            .field("knots", &self.knots.len())
            .field("h", &self.h)
            .field("period", &self.period)
            .finish()
    }
}

/// The unnormalised inverse DFT of length `n` (a power of two), `x[m] = sum_k X[k]
/// exp(+2 pi i k m / n)`: RustFFT's, planned once per length. The scalar planner, not the
/// SIMD one, so that the same seed gives the same bits on every machine (the AVX and SSE
/// algorithms round differently from the scalar ones).
fn inverse_fft(n: usize) -> Arc<dyn Fft<f64>> {
    static PLANNER: OnceLock<Mutex<FftPlannerScalar<f64>>> = OnceLock::new();
    let planner = PLANNER.get_or_init(|| Mutex::new(FftPlannerScalar::new()));
    // A poisoned lock only means another thread panicked while planning: the planner's
    // cache is still valid.
    let mut planner = planner.lock().unwrap_or_else(|e| e.into_inner());
    planner.plan_fft_inverse(n)
}

impl BandNoise {
    /// Generates the noise for an episode of `duration` s. `None` when every std is 0 (or the
    /// band is invalid: `validate` rejects that).
    pub(crate) fn generate(cfg: &BandNoiseConfig, seed: u64, duration: f64) -> Option<Self> {
        let (f_lo, f_hi) = (cfg.f_lo_hz, cfg.f_hi_hz);
        let band_ok = f_lo > 0.0 && f_lo < f_hi && f_hi <= MAX_NOISE_FREQ_HZ;
        if !band_ok || !cfg.std.iter().any(|s| *s > 0.0) {
            return None;
        }
        let h = 1.0 / (KNOTS_PER_PERIOD * f_hi);
        // f64::max ignores a NaN duration.
        let want = duration.max(MIN_BINS_IN_BAND / (f_hi - f_lo));
        let n_req = (want / h).ceil();
        let n = if n_req >= MAX_KNOTS as f64 {
            MAX_KNOTS
        } else {
            (n_req as usize).max(MIN_KNOTS).next_power_of_two()
        };
        let period = n as f64 * h;

        // Bins strictly inside (0, N/2) so that k and N - k are distinct.
        let k_max = n / 2 - 1;
        let mut k_lo = ((f_lo * period).ceil() as usize).max(1);
        let mut k_hi = ((f_hi * period).floor() as usize).min(k_max);
        if k_lo > k_hi {
            // Only possible when the period was capped: take the bin nearest the band centre.
            let k = ((0.5 * (f_lo + f_hi) * period).round() as usize).clamp(1, k_max);
            k_lo = k;
            k_hi = k;
        }

        let fft = inverse_fft(n);
        let mut scratch = vec![Complex::new(0.0, 0.0); fft.get_inplace_scratch_len()];
        let mut rng = family_rng(seed, stream::BAND_NOISE);
        // Every channel's signal (re) and derivative (im) at the knots, then its scale
        // (`None`: the channel stays exactly zero).
        let mut z = vec![Complex::new(0.0, 0.0); NDOF * n];
        let mut scales = [None; NDOF];
        let i = Complex::new(0.0, 1.0);
        for ((&std, z), scale) in cfg.std.iter().zip(z.chunks_exact_mut(n)).zip(&mut scales) {
            // Every channel draws its bins, even at std 0, so channels are independent streams
            // of the same generator.
            for k in k_lo..=k_hi {
                let (g1, g2) = gaussian_pair(&mut rng);
                let x = Complex::new(0.5 * g1, 0.5 * g2);
                let b = x * Complex::new(0.0, TAU * k as f64 / period);
                // Hermitian X gives the real signal, Hermitian B its derivative: Z = X + iB.
                z[k] += x + i * b;
                z[n - k] += x.conj() + i * b.conj();
            }
            if std.is_nan() || std <= 0.0 {
                continue;
            }
            fft.process_with_scratch(z, &mut scratch);
            let var = z.iter().map(|c| c.re * c.re).sum::<f64>() / n as f64;
            if var.is_nan() || var <= 0.0 {
                continue;
            }
            *scale = Some(std / var.sqrt());
        }
        // Written once, straight into the shared allocation.
        let knots: Arc<[Knot]> = (0..n)
            .map(|m| {
                let mut knot = Knot {
                    v: [0.0; NDOF],
                    d: [0.0; NDOF],
                };
                for (ch, scale) in scales.iter().enumerate() {
                    if let Some(scale) = scale {
                        let c = z[ch * n + m];
                        knot.v[ch] = scale * c.re;
                        knot.d[ch] = scale * c.im;
                    }
                }
                knot
            })
            .collect();
        Some(BandNoise {
            knots,
            h,
            inv_h: 1.0 / h,
            period,
        })
    }

    /// Knot spacing, s.
    pub(crate) fn knot_spacing(&self) -> f64 {
        self.h
    }

    /// Period of the signal, s.
    pub(crate) fn period(&self) -> f64 {
        self.period
    }

    /// Adds the noise at `t` (s): cubic Hermite between the two knots around `t` mod period.
    #[inline]
    pub(crate) fn add_to(&self, t: f64, out: &mut Vec8) {
        let n = self.knots.len();
        let u = t.rem_euclid(self.period) * self.inv_h;
        let fl = u.floor();
        let s = u - fl;
        // A NaN t saturates to index 0 (and a NaN result); rounding can put u at n.
        let i0 = (fl as usize).min(n - 1);
        let i1 = if i0 + 1 == n { 0 } else { i0 + 1 };
        let (k0, k1) = (&self.knots[i0], &self.knots[i1]);
        let s2 = s * s;
        let s3 = s2 * s;
        let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
        let h10 = (s3 - 2.0 * s2 + s) * self.h;
        let h01 = 3.0 * s2 - 2.0 * s3;
        let h11 = (s3 - s2) * self.h;
        for ch in 0..NDOF {
            out[ch] += h00 * k0.v[ch] + h10 * k0.d[ch] + h01 * k1.v[ch] + h11 * k1.d[ch];
        }
    }
}
