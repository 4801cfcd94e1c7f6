//! Storage of the TSK rule base and its spatial index.
//!
//! Antecedents and consequent parameters live in two contiguous vectors indexed by the rule
//! index. Since a triangle's support is local, a step only needs the rules whose support
//! rectangle `[a1, c1] x [a2, c2]` contains the observation. A uniform 2-D grid over
//! `(sigma_1, sigma_2)`, stored sparsely in a hash map from cell to the (ascending) indices of the
//! rules whose support rectangle overlaps the cell, finds them in one hash look-up plus a short
//! list. Rules whose support spans more than [`MAX_CELLS_PER_RULE`] cells go to a "wide" list
//! that every query scans, so an arbitrary user-supplied triangle cannot blow up the index.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use super::Triangle;
use crate::types::NDOF;

/// Consequent parameters of one rule, stored coefficient-major so that the per-step update
/// vectorises across the eight channels: `params[k][i] = a_ik` with `k` in the order of
/// `X = [sigma_1, sigma_2, 1]` (so `params[2][i]` is the constant `a_i0`).
pub(crate) type Params = [[f64; NDOF]; 3];

/// From the public channel-major layout `p[i] = [a_i1, a_i2, a_i0]`.
pub(crate) fn to_stored(p: &[[f64; 3]; NDOF]) -> Params {
    std::array::from_fn(|k| std::array::from_fn(|i| p[i][k]))
}

/// To the public channel-major layout `p[i] = [a_i1, a_i2, a_i0]`.
pub(crate) fn to_public(p: &Params) -> [[f64; 3]; NDOF] {
    std::array::from_fn(|i| std::array::from_fn(|k| p[k][i]))
}

/// A rule registered in more cells than this goes to the wide list instead.
pub(crate) const MAX_CELLS_PER_RULE: i128 = 64;

/// A small, fast hasher for the `(i64, i64)` cell keys (not DoS-resistant; the keys are
/// computed from the simulation, not from an adversary).
#[derive(Debug, Default, Clone, Copy)]
pub(crate) struct CellHasher(u64);

impl CellHasher {
    #[inline]
    fn add(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x517c_c1b7_2722_0a95);
    }
}

impl Hasher for CellHasher {
    #[inline]
    fn finish(&self) -> u64 {
        // murmur3 fmix64, so that both the low and the high bits are mixed.
        let mut h = self.0;
        h ^= h >> 33;
        h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
        h ^= h >> 33;
        h = h.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
        h ^ (h >> 33)
    }

    #[inline]
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.add(u64::from(b));
        }
    }

    #[inline]
    fn write_u64(&mut self, v: u64) {
        self.add(v);
    }

    #[inline]
    fn write_i64(&mut self, v: i64) {
        self.add(v as u64);
    }
}

type CellMap = HashMap<(i64, i64), Vec<u32>, BuildHasherDefault<CellHasher>>;

/// The sparse uniform grid over `(sigma_1, sigma_2)`.
#[derive(Debug)]
pub(crate) struct GridIndex {
    /// `1 / cell size` per input.
    inv_h: [f64; 2],
    cells: CellMap,
    wide: Vec<u32>,
}

impl Clone for GridIndex {
    fn clone(&self) -> Self {
        GridIndex {
            inv_h: self.inv_h,
            cells: self.cells.clone(),
            wide: self.wide.clone(),
        }
    }

    /// Reuses the allocations of `self` (used by `reset`).
    fn clone_from(&mut self, source: &Self) {
        self.inv_h = source.inv_h;
        self.cells.clone_from(&source.cells);
        self.wide.clone_from(&source.wide);
    }
}

impl GridIndex {
    /// A grid with cell size `h[j]` per input (each finite and `> 0`; otherwise 1 is used).
    fn new(h: [f64; 2]) -> Self {
        let inv = |h: f64| {
            let v = 1.0 / h;
            if h > 0.0 && v.is_finite() && v > 0.0 {
                v
            } else {
                1.0
            }
        };
        GridIndex {
            inv_h: [inv(h[0]), inv(h[1])],
            cells: CellMap::default(),
            wide: Vec::new(),
        }
    }

    /// The cell coordinate of `x` on input `j`. Monotone non-decreasing in `x` (the float to
    /// integer cast saturates), which is all the index needs to be correct for any `x`.
    #[inline]
    fn cell(&self, j: usize, x: f64) -> i64 {
        // floor without a libm call: truncate (saturating, NaN -> 0), then step down for
        // negative non-integers. Still monotone, including at the saturation ends.
        let t = x * self.inv_h[j];
        let i = t as i64;
        if (i as f64) > t {
            i.saturating_sub(1)
        } else {
            i
        }
    }

    fn insert(&mut self, idx: u32, t: &[Triangle; 2]) {
        let lo1 = self.cell(0, t[0].a);
        let hi1 = self.cell(0, t[0].c);
        let lo2 = self.cell(1, t[1].a);
        let hi2 = self.cell(1, t[1].c);
        let n = (i128::from(hi1) - i128::from(lo1) + 1) * (i128::from(hi2) - i128::from(lo2) + 1);
        if !(1..=MAX_CELLS_PER_RULE).contains(&n) {
            self.wide.push(idx);
            return;
        }
        for i in lo1..=hi1 {
            for j in lo2..=hi2 {
                self.cells.entry((i, j)).or_default().push(idx);
            }
        }
    }

    /// The candidate rules for the observation `(s1, s2)`: a superset of the rules whose
    /// membership can be non-zero there. Both slices are in ascending rule order.
    #[inline]
    fn candidates(&self, s1: f64, s2: f64) -> (&[u32], &[u32]) {
        let key = (self.cell(0, s1), self.cell(1, s2));
        let cell = self.cells.get(&key).map_or(&[][..], |v| v.as_slice());
        (cell, &self.wide)
    }
}

/// The rule base: antecedents, consequent parameters and the spatial index.
#[derive(Debug)]
pub(crate) struct RuleBase {
    pub(crate) antecedents: Vec<[Triangle; 2]>,
    pub(crate) params: Vec<Params>,
    index: GridIndex,
}

impl Clone for RuleBase {
    fn clone(&self) -> Self {
        RuleBase {
            antecedents: self.antecedents.clone(),
            params: self.params.clone(),
            index: self.index.clone(),
        }
    }

    /// Reuses the allocations of `self`, so a reset keeps the grown vectors' capacity.
    fn clone_from(&mut self, source: &Self) {
        self.antecedents.clone_from(&source.antecedents);
        self.params.clone_from(&source.params);
        self.index.clone_from(&source.index);
    }
}

impl RuleBase {
    /// A base holding `rules`, with the grid cell size per input set to half the median support
    /// width `c - a` of the given rules (so a typical rule is registered in 3 x 3 cells).
    pub(crate) fn new(rules: impl IntoIterator<Item = ([Triangle; 2], Params)>) -> Self {
        let (antecedents, params): (Vec<_>, Vec<_>) = rules.into_iter().unzip();
        let median_width = |j: usize| {
            let mut w: Vec<f64> = antecedents.iter().map(|t| t[j].c - t[j].a).collect();
            w.sort_unstable_by(f64::total_cmp);
            w.get(w.len() / 2).copied().unwrap_or(1.0)
        };
        let h = [0.5 * median_width(0), 0.5 * median_width(1)];
        let mut base = RuleBase {
            antecedents: Vec::new(),
            params: Vec::new(),
            index: GridIndex::new(h),
        };
        for (t, p) in antecedents.into_iter().zip(params) {
            base.push(t, p);
        }
        base
    }

    /// Number of rules.
    #[inline]
    pub(crate) fn len(&self) -> usize {
        self.antecedents.len()
    }

    /// Appends a rule (its index is the previous length) and registers it in the index.
    pub(crate) fn push(&mut self, t: [Triangle; 2], p: Params) {
        // The caller bounds the base by `MAX_RULES_LIMIT` (< u32::MAX), so the cast is exact.
        let idx = self.antecedents.len() as u32;
        self.index.insert(idx, &t);
        self.antecedents.push(t);
        self.params.push(p);
    }

    /// Calls `f(l, mu_l1, mu_l2)` for every rule `l` with a non-zero membership on both inputs
    /// at `(s1, s2)`, in ascending rule order.
    #[inline]
    pub(crate) fn for_each_firing(&self, s1: f64, s2: f64, mut f: impl FnMut(usize, f64, f64)) {
        let (cell, wide) = self.index.candidates(s1, s2);
        let mut visit = |l: usize| {
            let t = &self.antecedents[l];
            let m1 = t[0].membership(s1);
            if m1 > 0.0 {
                let m2 = t[1].membership(s2);
                if m2 > 0.0 {
                    f(l, m1, m2);
                }
            }
        };
        if wide.is_empty() {
            for &l in cell {
                visit(l as usize);
            }
        } else {
            // Merge the two ascending lists so that the visiting order is the rule order.
            let (mut i, mut j) = (0, 0);
            while i < cell.len() || j < wide.len() {
                let take_cell = j >= wide.len() || (i < cell.len() && cell[i] < wide[j]);
                if take_cell {
                    visit(cell[i] as usize);
                    i += 1;
                } else {
                    visit(wide[j] as usize);
                    j += 1;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(state: &mut u64) -> f64 {
        *state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    /// The index finds exactly the rules a full scan finds, for narrow, wide and huge rules.
    #[test]
    fn index_agrees_with_full_scan() {
        let mut s = 7u64;
        let mut rules = Vec::new();
        for n in 0..400 {
            let b1 = lcg(&mut s) * 20.0 - 5.0;
            let b2 = lcg(&mut s) * 40.0 - 10.0;
            let scale = if n % 50 == 0 { 1e3 } else { 1.0 };
            let t1 = Triangle::new(
                b1 - scale * lcg(&mut s),
                b1,
                b1 + scale * (0.01 + lcg(&mut s)),
            );
            let t2 = Triangle::new(b2 - scale * 3.0 * lcg(&mut s), b2, b2 + scale * 0.5);
            rules.push(([t1, t2], [[0.0; NDOF]; 3]));
        }
        let base = RuleBase::new(rules.clone());
        assert!(!base.index.wide.is_empty());
        for _ in 0..5000 {
            let s1 = lcg(&mut s) * 24.0 - 7.0;
            let s2 = lcg(&mut s) * 50.0 - 15.0;
            let mut got = Vec::new();
            base.for_each_firing(s1, s2, |l, _, _| got.push(l));
            let want: Vec<usize> = rules
                .iter()
                .enumerate()
                .filter(|(_, (t, _))| t[0].membership(s1) > 0.0 && t[1].membership(s2) > 0.0)
                .map(|(l, _)| l)
                .collect();
            assert_eq!(got, want, "at ({s1}, {s2})");
        }
        // Extreme observations do not panic and find the rules that contain them.
        let mut far = RuleBase::new(rules);
        far.push(
            [
                Triangle::new(1e300, 1e300, 1e300),
                Triangle::new(-1e300, -1e300, -1e300),
            ],
            [[0.0; NDOF]; 3],
        );
        let mut got = Vec::new();
        far.for_each_firing(1e300, -1e300, |l, m1, m2| got.push((l, m1, m2)));
        assert_eq!(got, vec![(400, 1.0, 1.0)]);
        far.for_each_firing(f64::MAX, f64::MIN, |_, _, _| {});
    }
}
