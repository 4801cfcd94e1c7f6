"""Means with confidence intervals and paired differences, for the benchmark's tables.

Everything here is a thin layer over :mod:`scipy.stats`: Student-t intervals for means and
for mean paired differences (``scipy.stats.t``), a seeded paired bootstrap for the relative
change of a mean (``scipy.stats.bootstrap``), and Wilson intervals for proportions such as the
termination rate (``scipy.stats.binomtest``).

Non-finite values (a steady-state figure of an episode that terminated before ``t_a`` is NaN)
are dropped, pairwise for paired statistics, and the number of values actually used is
reported with every interval, so a table never hides how many episodes stand behind a mean.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats as _st

CONFIDENCE = 0.95
"""Confidence level of every interval in the benchmark's tables."""


@dataclass(frozen=True)
class Interval:
    """A point estimate with a two-sided confidence interval over ``n`` values.

    ``lo`` and ``hi`` are NaN when the interval does not exist (fewer than two values, or
    an estimate that is not finite).
    """

    estimate: float
    lo: float
    hi: float
    n: int
    confidence: float = CONFIDENCE

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)

    def excludes_zero(self) -> bool:
        """True when the whole interval lies on one side of 0 (a significant difference)."""
        return bool(self.lo > 0.0 or self.hi < 0.0)

    def format(self, digits: int = 4, percent: bool = False) -> str:
        """``"1.2345 [1.0000, 1.5000]"``, or ``"-31.2 % [-40.1, -22.0]"`` with ``percent``."""
        if percent:
            scale, unit, digits = 100.0, " %", 1
        else:
            scale, unit = 1.0, ""
        if not math.isfinite(self.estimate):
            return "n/a"
        est = _fmt(self.estimate * scale, digits)
        if not (math.isfinite(self.lo) and math.isfinite(self.hi)):
            return f"{est}{unit}"
        return f"{est}{unit} [{_fmt(self.lo * scale, digits)}, {_fmt(self.hi * scale, digits)}]"


def _fmt(v: float, digits: int) -> str:
    if v != 0.0 and (abs(v) >= 10 ** (digits + 2) or abs(v) < 10 ** (-digits)):
        return f"{v:.{max(digits - 1, 1)}e}"
    return f"{v:.{digits}f}"


def _finite(x: Sequence[float] | np.ndarray) -> np.ndarray:
    a = np.asarray(x, dtype=float).ravel()
    return a[np.isfinite(a)]


def mean_ci(x: Sequence[float] | np.ndarray, confidence: float = CONFIDENCE) -> Interval:
    """Mean of the finite values of ``x`` with its Student-t interval.

    ``mean ± t_{(1+c)/2, n-1} · s / sqrt(n)`` with ``s`` the sample standard deviation
    (``ddof=1``). Identical values give a zero-width interval.
    """
    a = _finite(x)
    n = a.size
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0, confidence)
    m = float(a.mean())
    if n < 2:
        return Interval(m, math.nan, math.nan, n, confidence)
    sem = float(a.std(ddof=1)) / math.sqrt(n)
    if sem == 0.0:
        return Interval(m, m, m, n, confidence)
    lo, hi = _st.t.interval(confidence, n - 1, loc=m, scale=sem)
    return Interval(m, float(lo), float(hi), n, confidence)


def _pairs(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray):
    x = np.asarray(a, dtype=float).ravel()
    y = np.asarray(b, dtype=float).ravel()
    if x.shape != y.shape:
        raise ValueError(f"paired samples differ in length: {x.size} and {y.size}")
    keep = np.isfinite(x) & np.isfinite(y)
    return x[keep], y[keep]


def paired_difference(
    a: Sequence[float] | np.ndarray,
    b: Sequence[float] | np.ndarray,
    confidence: float = CONFIDENCE,
) -> Interval:
    """Mean of ``a_i - b_i`` over the pairs where both are finite, with its t-interval.

    The pairs are episodes with the same seed, so the interval is that of the paired t-test.
    """
    x, y = _pairs(a, b)
    return mean_ci(x - y, confidence)


def paired_relative_change(
    a: Sequence[float] | np.ndarray,
    b: Sequence[float] | np.ndarray,
    seed: int = 0,
    n_resamples: int = 2000,
    confidence: float = CONFIDENCE,
) -> Interval:
    """``mean(a) / mean(b) - 1`` over the finite pairs, with a seeded paired bootstrap interval.

    -0.3 reads "a is 30 % lower than b on average". The interval is the percentile interval
    of ``scipy.stats.bootstrap`` resampling whole pairs, with a ``numpy`` generator seeded by
    ``seed``, so the same inputs and seed give the same interval.
    """
    x, y = _pairs(a, b)
    n = x.size
    if n == 0 or y.mean() == 0.0:
        return Interval(math.nan, math.nan, math.nan, n, confidence)
    est = float(x.mean() / y.mean() - 1.0)
    if n < 2 or (np.all(x == x[0]) and np.all(y == y[0])):
        return Interval(est, math.nan, math.nan, n, confidence)

    def stat(u: np.ndarray, v: np.ndarray, axis: int = -1) -> np.ndarray:
        return u.mean(axis=axis) / v.mean(axis=axis) - 1.0

    res = _st.bootstrap(
        (x, y),
        stat,
        paired=True,
        vectorized=True,
        n_resamples=n_resamples,
        confidence_level=confidence,
        method="percentile",
        rng=np.random.default_rng(seed),
    )
    ci = res.confidence_interval
    return Interval(est, float(ci.low), float(ci.high), n, confidence)


def proportion_ci(k: int, n: int, confidence: float = CONFIDENCE) -> Interval:
    """``k / n`` with its Wilson score interval (sensible at 0 and at n, unlike Wald's)."""
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0, confidence)
    ci = _st.binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    return Interval(k / n, float(ci.low), float(ci.high), n, confidence)
