//! Triangular fuzzy sets and the K-FRI distance and similarity (E5, E6).

use serde::{Deserialize, Serialize};

/// A triangular fuzzy set `(a, b, c)` on one estimator input (docs/model.md §6).
///
/// The membership is 1 at the peak `b`, 0 outside the open support `(a, c)` and linear in
/// between. The units are those of the input it fuzzifies: `sigma_1` is a maximum absolute
/// position/angle error (m or rad, the channels are mixed), `sigma_2` a maximum absolute rate
/// error (m/s or rad/s). A valid triangle is finite with `a <= b <= c` and `a < c`
/// (see [`Triangle::is_valid`]); a vertical side (`a == b` or `b == c`) is allowed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Triangle {
    /// Left foot: membership 0 at and left of `a`.
    pub a: f64,
    /// Peak: membership 1.
    pub b: f64,
    /// Right foot: membership 0 at and right of `c`.
    pub c: f64,
}

impl Triangle {
    /// The triangle `(a, b, c)`.
    pub const fn new(a: f64, b: f64, c: f64) -> Self {
        Triangle { a, b, c }
    }

    /// Membership of `x`: 1 at `x == b`, 0 for `x <= a` or `x >= c` (and for a NaN `x`),
    /// `(x - a) / (b - a)` on the rising side and `(c - x) / (c - b)` on the falling side.
    ///
    /// The peak takes precedence over the feet, so a vertical side (`a == b`) still has
    /// membership 1 at `b`. Never divides by zero and never panics.
    #[inline]
    pub fn membership(&self, x: f64) -> f64 {
        if x == self.b {
            1.0
        } else if x > self.a && x < self.c {
            if x < self.b {
                // a < x < b, so b - a > 0.
                (x - self.a) / (self.b - self.a)
            } else {
                // b < x < c, so c - b > 0.
                (self.c - x) / (self.c - self.b)
            }
        } else {
            0.0
        }
    }

    /// Whether the triangle is finite with `a <= b <= c` and `a < c`.
    pub fn is_valid(&self) -> bool {
        self.a.is_finite()
            && self.b.is_finite()
            && self.c.is_finite()
            && self.a <= self.b
            && self.b <= self.c
            && self.a < self.c
    }

    /// Left half-width `b - a` (units of the input).
    pub fn left_half_width(&self) -> f64 {
        self.b - self.a
    }

    /// Right half-width `c - b` (units of the input).
    pub fn right_half_width(&self) -> f64 {
        self.c - self.b
    }

    /// The K-FRI distance of the observation `x` to this set (E5):
    /// `d = (|a - x| + |b - x| + |c - x|) / 3` (units of the input).
    #[inline]
    pub fn distance(&self, x: f64) -> f64 {
        ((self.a - x).abs() + (self.b - x).abs() + (self.c - x).abs()) / 3.0
    }

    /// The K-FRI similarity of the observation `x` to this set (E6): `S = 1 / (1 + d)`,
    /// dimensionless, in `(0, 1]`.
    #[inline]
    pub fn similarity(&self, x: f64) -> f64 {
        1.0 / (1.0 + self.distance(x))
    }
}
