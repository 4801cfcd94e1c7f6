//! Portable random draws for the disturbance families.
//!
//! Every family owns an independent ChaCha8 stream of the episode seed
//! (`ChaCha8Rng::seed_from_u64(seed)` then `set_stream(family id)`), so enabling, disabling or
//! reconfiguring one family never changes another's draw. ChaCha8 and `seed_from_u64` are
//! specified bit for bit, independent of the platform.
//!
//! The conversions from random words to numbers are written here rather than taken from
//! `rand`/`rand_distr`: a uniform is the top 53 bits of one `u64` scaled by `2^-53` (exact,
//! no rounding), and a Gaussian is Marsaglia's polar method, whose accept/reject test uses
//! only `+` and `*`. So the *number of words consumed* is identical on every machine; values
//! that pass through `ln`/`sqrt`/`sin` can differ only by the platform libm's last-ulp rounding
//! (`rand_distr`'s ziggurat, by contrast, takes an `exp` in its accept test, so an ulp there
//! could shift the whole stream).

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// ChaCha stream ids, one per family. Never renumber: it would change every published draw.
pub(crate) mod stream {
    /// Multi-sine components.
    pub const MULTISINE: u64 = 1;
    /// Step gusts.
    pub const GUSTS: u64 = 2;
    /// Band-limited noise.
    pub const BAND_NOISE: u64 = 3;
    /// Plant-parameter mismatch.
    pub const MISMATCH: u64 = 4;
    /// Sensor noise ([`crate::sensing::SensorNoise`]).
    pub const SENSOR: u64 = 5;
    /// Payload mass step (`disturbance.payload`).
    pub const PAYLOAD: u64 = 6;
    /// Degraded rotor (`actuation.rotor_fault`).
    pub const ROTOR_FAULT: u64 = 7;
}

/// The generator of one family for one episode seed.
pub(crate) fn family_rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// Uniform on `[0, 1)`, from the top 53 bits of one word.
#[inline]
pub(crate) fn uniform01(rng: &mut ChaCha8Rng) -> f64 {
    const SCALE: f64 = 1.0 / (1u64 << 53) as f64;
    (rng.next_u64() >> 11) as f64 * SCALE
}

/// Uniform on `[lo, hi]` (one word). Kept inside `[lo, hi]` despite rounding; panic-free
/// even for an inverted or non-finite range (the result is then unspecified).
#[inline]
pub(crate) fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    let u = uniform01(rng);
    (lo + (hi - lo) * u).max(lo).min(hi)
}

/// Two independent standard normal deviates (Marsaglia's polar method).
pub(crate) fn gaussian_pair(rng: &mut ChaCha8Rng) -> (f64, f64) {
    loop {
        let u = 2.0 * uniform01(rng) - 1.0;
        let v = 2.0 * uniform01(rng) - 1.0;
        let s = u * u + v * v;
        if s > 0.0 && s < 1.0 {
            let m = (-2.0 * s.ln() / s).sqrt();
            return (u * m, v * m);
        }
    }
}
