//! Helpers shared by the controller tests.

use uam_env::Mat8;

/// A symmetric positive definite, fully populated 8x8 matrix with distinct entries: a mass
/// matrix by hand, so that a law's products with `M` are checked entry by entry.
pub fn hand_mass_matrix() -> Mat8 {
    Mat8::from_fn(|i, j| {
        if i == j {
            2.0 + 0.37 * i as f64
        } else {
            let (a, b) = (i.min(j) as f64, i.max(j) as f64);
            0.05 + 0.013 * a - 0.021 * b + 0.004 * a * b
        }
    })
}
