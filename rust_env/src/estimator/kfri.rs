//! K-closest fuzzy rule interpolation (E5–E9, docs/model.md §6).

use std::cmp::Ordering;

use super::rule_base::{Params, RuleBase};
use super::Triangle;
use crate::types::{Vec8, NDOF};

/// Rule similarity `beta_l = min_j S_lj` (E7) of the rule with antecedents `t` to the
/// observation `b`, with `S_lj = 1 / (1 + d_lj)` (E6) and `d_lj` the E5 distance.
///
/// Computed as `1 / (1 + max(sum_1, sum_2) / 3)` with `sum_j = |a1 - b_j| + |a2 - b_j| +
/// |a3 - b_j|`: since IEEE division and addition are correctly rounded, hence monotone,
/// `min_j 1 / (1 + sum_j / 3)` and this expression are the same number, bit for bit, at a
/// third of the divisions (this is the whole-base scan of an unmatched step).
#[inline]
pub(crate) fn beta(t: &[Triangle; 2], b: [f64; 2]) -> f64 {
    let sum = |t: &Triangle, x: f64| (t.a - x).abs() + (t.b - x).abs() + (t.c - x).abs();
    let s0 = sum(&t[0], b[0]);
    let s1 = sum(&t[1], b[1]);
    let d = if s0 >= s1 { s0 } else { s1 } / 3.0;
    1.0 / (1.0 + d)
}

/// Best first: larger beta, then lower index. A total order (indices are distinct).
#[inline]
fn closer(x: &(usize, f64), y: &(usize, f64)) -> Ordering {
    y.1.total_cmp(&x.1).then(x.0.cmp(&y.0))
}

/// Reusable scratch for the K-closest selection.
#[derive(Debug, Clone, Default)]
pub(crate) struct Closest {
    buf: Vec<(usize, f64)>,
}

impl Closest {
    /// Selects the `k` rules of `base` with the largest beta at `b` (ties: lower index first),
    /// best first. O(rule count).
    pub(crate) fn select(&mut self, base: &RuleBase, b: [f64; 2], k: usize) {
        self.buf.clear();
        self.buf.extend(
            base.antecedents
                .iter()
                .enumerate()
                .map(|(l, t)| (l, beta(t, b))),
        );
        let k = k.min(self.buf.len());
        if k == 0 {
            self.buf.clear();
            return;
        }
        if k < self.buf.len() {
            self.buf.select_nth_unstable_by(k - 1, closer);
            self.buf.truncate(k);
        }
        self.buf.sort_unstable_by(closer);
    }

    /// The selected `(index, beta)` pairs, best first.
    pub(crate) fn best(&self) -> &[(usize, f64)] {
        &self.buf
    }
}

/// The interpolation weights: the betas, or equal weights if they sum to 0 or overflow (an
/// observation so far away that every distance is infinite). Returns the weights' sum.
#[inline]
fn weights(best: &[(usize, f64)]) -> (impl Iterator<Item = (usize, f64)> + '_, f64) {
    let sum: f64 = best.iter().map(|&(_, b)| b).sum();
    let equal = !(sum > 0.0 && sum.is_finite());
    let sum = if equal { best.len() as f64 } else { sum };
    (
        best.iter()
            .map(move |&(l, b)| (l, if equal { 1.0 } else { b })),
        sum,
    )
}

/// The new rule at the observation `b` from the K closest rules `best` (E8, E9 and docs/model.md §6
/// step 4): consequent parameters are the beta-weighted means of the K rules' parameters;
/// each antecedent has its peak at `b_j` and half-widths the beta-weighted means of the K
/// rules' half-widths.
pub(crate) fn interpolate(
    base: &RuleBase,
    best: &[(usize, f64)],
    b: [f64; 2],
) -> ([Triangle; 2], Params) {
    let (w, sum) = weights(best);
    let mut params: Params = [[0.0; NDOF]; 3];
    let mut left = [0.0; 2];
    let mut right = [0.0; 2];
    for (l, wl) in w {
        let p = &base.params[l];
        for (a, v) in params.iter_mut().flatten().zip(p.iter().flatten()) {
            *a += wl * v;
        }
        for (j, t) in base.antecedents[l].iter().enumerate() {
            left[j] += wl * t.left_half_width();
            right[j] += wl * t.right_half_width();
        }
    }
    for a in params.iter_mut().flatten() {
        *a /= sum;
    }
    let tri = [0, 1].map(|j| Triangle::new(b[j] - left[j] / sum, b[j], b[j] + right[j] / sum));
    (tri, params)
}

/// The beta-weighted mean of the K closest rules' consequents evaluated at `x` (the
/// full-base fallback of docs/model.md §6).
pub(crate) fn weighted_consequent(base: &RuleBase, best: &[(usize, f64)], x: [f64; 3]) -> Vec8 {
    let mut d = Vec8::zeros();
    if best.is_empty() {
        return d;
    }
    let (w, sum) = weights(best);
    for (l, wl) in w {
        let p = &base.params[l];
        for i in 0..NDOF {
            d[i] += wl * (p[0][i] * x[0] + p[1][i] * x[1] + p[2][i] * x[2]);
        }
    }
    d / sum
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fast `beta` is bit-identical to E5–E7 as written, `min_j 1 / (1 + d_j)`.
    #[test]
    fn beta_equals_the_min_of_the_similarities_bitwise() {
        let mut state = 3u64;
        let mut next = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 20.0
        };
        for _ in 0..100_000 {
            let mk = |p: f64, l: f64, r: f64| Triangle::new(p - l.abs(), p, p + r.abs());
            let t = [mk(next(), next(), next()), mk(next(), next(), next())];
            let b = [next(), next()];
            let spec = t[0].similarity(b[0]).min(t[1].similarity(b[1]));
            assert_eq!(beta(&t, b).to_bits(), spec.to_bits());
        }
    }
}
