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
from collections.abc import Callable, Sequence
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
        """``"1.2345 [1.0000, 1.5000]"``, or ``"-31.2 % [-40.1, -22.0]"`` with ``percent``;
        an infinite estimate or bound (an IQM with terminated episodes) is ``∞``."""
        if percent:
            scale, unit, digits = 100.0, " %", 1
        else:
            scale, unit = 1.0, ""
        if math.isnan(self.estimate):
            return "n/a"
        est = _fmt(self.estimate * scale, digits)
        if math.isnan(self.lo) or math.isnan(self.hi):
            return f"{est}{unit}"
        return f"{est}{unit} [{_fmt(self.lo * scale, digits)}, {_fmt(self.hi * scale, digits)}]"


def _fmt(v: float, digits: int) -> str:
    if math.isinf(v):
        return "∞" if v > 0 else "-∞"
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


# ---------------------------------------------------------------------------------------
# The protocol of Agarwal et al. (2021, "Deep RL at the edge of the statistical precipice"):
# interquartile mean, probability of improvement and performance profiles, with stratified
# bootstrap intervals. rliable, the reference implementation, is archived and does not import
# with today's pandas (its arch dependency fails), so this is the same statistics on
# scipy.stats.bootstrap.
#
# Scores are "lower is better" errors (steady-state RMSEs) laid out as a 2-D array: one row per
# training seed of a controller (its stratum; an analytic controller has one row), one column
# per test episode, the columns of every row and of the reference being the same test seeds.
# A terminated episode scores +inf, the worst possible: it is never dropped, it ranks below
# every episode that ran to the end, it lowers a performance profile everywhere, and once more
# than a quarter of the episodes terminated the IQM itself is +inf.

WORST = 1e150
"""Finite stand-in for a terminated episode's +inf inside a bootstrap: the percentile step
interpolates between neighbouring bootstrap values as ``a + g (b - a)``, which is NaN for
``g = 0`` and ``b = inf`` (and scipy's standard error of +inf values is NaN). A statistic
above :data:`_INF_ABOVE` is mapped back to +inf (a mean over ``m <= 10^4`` values that includes
one ``WORST`` is at least ``1e146``; its square still fits a float)."""
_INF_ABOVE = 1e100


def _scores(x: Sequence[float] | np.ndarray) -> np.ndarray:
    """``x`` as a 2-D float array (a 1-D one is one stratum); NaN is refused: a missing score
    must be decided (terminated: +inf) before it gets here."""
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.size == 0:
        raise ValueError(f"scores must be a non-empty 1-D or 2-D array, got shape {a.shape}")
    if np.isnan(a).any():
        raise ValueError("scores contain NaN: give a terminated episode +inf (the worst score)")
    if (a == -np.inf).any():
        raise ValueError("scores contain -inf: allowed finite values and +inf (terminated)")
    return a


def iqm(x: Sequence[float] | np.ndarray) -> float:
    """Interquartile mean: the mean of the middle 50 % of all values of ``x``
    (``scipy.stats.trim_mean`` with 25 % cut from each end, ``int(0.25 n)`` values). Robust to
    outliers like the median, but it uses half the data."""
    return float(_st.trim_mean(np.asarray(x, dtype=float).ravel(), 0.25))


def probability_of_improvement(x: Sequence[float] | np.ndarray,
                               y: Sequence[float] | np.ndarray) -> float:
    """``P(X < Y) + P(X = Y) / 2`` for the scores ``x`` of a controller and ``y`` of the
    reference (lower is better), paired by test episode: the column ``j`` of ``x`` is compared
    with the column ``j`` of ``y``, every row (training seed) of ``x`` with every row of ``y``.
    0.5 is "no better, no worse"; two terminated episodes (+inf, +inf) are a tie."""
    a, b = _scores(x), _scores(y)
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"paired scores differ in episodes: {a.shape[1]} and {b.shape[1]}")
    return float(_poi(list(a), list(b)))


def _poi(xs: Sequence[np.ndarray], ys: Sequence[np.ndarray]) -> np.ndarray:
    """Over the last axis (episodes; scipy's bootstrap puts its resamples before it)."""
    x = np.stack(xs)[:, None]  # (rows_x, 1, ..., episodes)
    y = np.stack(ys)[None, :]  # (1, rows_y, ..., episodes)
    win = (x < y) + 0.5 * (x == y)
    return win.mean(axis=(0, 1, -1))


def stratified_bootstrap(
    strata: Sequence[np.ndarray],
    statistic: Callable[..., np.ndarray],
    seed: int = 0,
    n_resamples: int = 2000,
    confidence: float = CONFIDENCE,
) -> tuple[float, float]:
    """The percentile interval of ``statistic(*strata, axis=-1)`` from ``scipy.stats.bootstrap``.

    Each stratum (a training seed of a controller, or the reference) keeps its size, and its
    test episodes are resampled with the *same* indices in every stratum (``paired=True``):
    one bootstrap draw is a resample of the test seeds, under which every policy and the
    reference are replayed, so the interval is that of the episode distribution for these
    policies. With several training seeds the spread across them is not resampled (three
    seeds would give a meaningless bootstrap over seeds); it is in the summary as each seed's
    own figure.
    """
    data = [np.where(np.isinf(s), WORST, s) for s in strata]
    res = _st.bootstrap(
        data,
        statistic,
        paired=True,
        vectorized=True,
        n_resamples=n_resamples,
        confidence_level=confidence,
        method="percentile",
        rng=np.random.default_rng(seed),
    )
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    return (math.inf if lo > _INF_ABOVE else lo), (math.inf if hi > _INF_ABOVE else hi)


def _pooled_iqm(*strata: np.ndarray, axis: int = -1) -> np.ndarray:
    return _st.trim_mean(np.concatenate(strata, axis=axis), 0.25, axis=axis)


def iqm_ci(x: Sequence[float] | np.ndarray, seed: int = 0, n_resamples: int = 2000,
           confidence: float = CONFIDENCE) -> Interval:
    """IQM over every (training seed × test episode) score of ``x`` (rows: training seeds), with
    its stratified bootstrap interval (:func:`stratified_bootstrap`). +inf (terminated) is the
    worst score; an estimate or bound that is +inf means more than a quarter of the (resampled)
    episodes terminated."""
    a = _scores(x)
    est = iqm(a)
    n = a.size
    if a.shape[1] < 2 or np.all(a == a.flat[0]):
        return Interval(est, math.nan, math.nan, n, confidence)
    lo, hi = stratified_bootstrap(list(a), _pooled_iqm, seed, n_resamples, confidence)
    return Interval(est, lo, hi, n, confidence)


def poi_ci(x: Sequence[float] | np.ndarray, y: Sequence[float] | np.ndarray, seed: int = 0,
           n_resamples: int = 2000, confidence: float = CONFIDENCE) -> Interval:
    """:func:`probability_of_improvement` of ``x`` over ``y`` with the stratified bootstrap
    interval: the strata are the rows of both, resampled by the same test episodes."""
    a, b = _scores(x), _scores(y)
    est = probability_of_improvement(a, b)
    n = a.size
    if a.shape[1] < 2:
        return Interval(est, math.nan, math.nan, n, confidence)
    ra = a.shape[0]

    def stat(*s: np.ndarray, axis: int = -1) -> np.ndarray:
        return _poi(s[:ra], s[ra:])

    lo, hi = stratified_bootstrap([*a, *b], stat, seed, n_resamples, confidence)
    return Interval(est, lo, hi, n, confidence)


def performance_profile(x: Sequence[float] | np.ndarray,
                        thresholds: Sequence[float] | np.ndarray) -> np.ndarray:
    """The fraction of the scores ``<= tau`` for each threshold ``tau`` (an empirical CDF of the
    error; terminated episodes, +inf, are below no threshold)."""
    a = np.sort(_scores(x).ravel())
    return np.searchsorted(a, np.asarray(thresholds, dtype=float), side="right") / a.size
