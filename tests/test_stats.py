"""The interval code against cases worked by hand (t and z quantiles from printed tables)."""

import math

import numpy as np
import pytest
from scipy import stats as st

from uam_gym.evaluation.stats import (
    Interval,
    iqm,
    iqm_ci,
    mean_ci,
    paired_difference,
    paired_relative_change,
    performance_profile,
    poi_ci,
    probability_of_improvement,
    proportion_ci,
)

T_975_DF2 = 4.302653  # Student t, 97.5 % quantile, 2 degrees of freedom (printed tables)
T_975_DF4 = 2.776445  # 4 degrees of freedom
Z_975 = 1.959964


def test_t_interval_of_one_to_five_matches_the_hand_computation():
    # mean 3, s = sqrt(2.5), sem = sqrt(2.5 / 5) = 0.70711, half-width 2.776445 * 0.70711
    ci = mean_ci([1.0, 2.0, 3.0, 4.0, 5.0])
    half = T_975_DF4 * math.sqrt(0.5)
    assert ci.estimate == pytest.approx(3.0)
    assert ci.lo == pytest.approx(3.0 - half, abs=1e-6)
    assert ci.hi == pytest.approx(3.0 + half, abs=1e-6)
    assert ci.n == 5
    assert ci.lo == pytest.approx(1.036757, abs=1e-6)


def test_paired_difference_is_the_interval_of_the_differences():
    # d = [1, 2, 3]: mean 2, s = 1, sem = 1/sqrt(3)
    ci = paired_difference([2.0, 4.0, 6.0], [1.0, 2.0, 3.0])
    half = T_975_DF2 / math.sqrt(3.0)
    assert ci.estimate == pytest.approx(2.0)
    assert (ci.lo, ci.hi) == pytest.approx((2.0 - half, 2.0 + half), abs=1e-6)
    assert not ci.excludes_zero()  # lo = -0.484
    assert paired_difference([2.0, 3.0, 4.1], [1.0, 2.0, 3.0]).excludes_zero()


def test_non_finite_values_are_dropped_pairwise_and_counted():
    ci = paired_difference([2.0, np.nan, 4.0, 6.0], [1.0, 5.0, 2.0, np.inf])
    assert ci.n == 2
    assert ci.estimate == pytest.approx(1.5)
    assert mean_ci([np.nan, 1.0, 3.0]).n == 2
    single = mean_ci([7.0])
    assert single.estimate == 7.0 and math.isnan(single.lo) and single.n == 1
    empty = mean_ci([np.nan])
    assert empty.n == 0 and math.isnan(empty.estimate)
    with pytest.raises(ValueError, match="differ in length"):
        paired_difference([1.0, 2.0], [1.0])


def test_identical_values_give_a_zero_width_interval():
    ci = mean_ci([0.25] * 4)
    assert (ci.estimate, ci.lo, ci.hi) == (0.25, 0.25, 0.25)


def test_wilson_interval_at_zero_successes():
    # Wilson at k = 0: [0, z^2 / (n + z^2)]
    ci = proportion_ci(0, 10)
    assert ci.estimate == 0.0
    assert ci.lo == pytest.approx(0.0, abs=1e-12)
    assert ci.hi == pytest.approx(Z_975**2 / (10 + Z_975**2), abs=1e-5)
    half = proportion_ci(5, 10)
    assert half.lo + half.hi == pytest.approx(1.0)


def test_relative_change_is_seeded_and_brackets_its_estimate():
    rng = np.random.default_rng(3)
    b = rng.uniform(1.0, 2.0, size=30)
    a = 0.6 * b + rng.normal(0.0, 0.05, size=30)
    r1 = paired_relative_change(a, b, seed=11)
    r2 = paired_relative_change(a, b, seed=11)
    assert r1 == r2
    assert r1.estimate == pytest.approx(a.mean() / b.mean() - 1.0)
    assert r1.lo < r1.estimate < r1.hi
    assert r1.hi < -0.3  # a is clearly about 40 % lower
    assert r1.lo > -0.5


def test_interval_formatting():
    ci = Interval(-0.312, -0.401, -0.22, 20)
    assert ci.format(percent=True) == "-31.2 % [-40.1, -22.0]"
    assert Interval(1.23456, 1.0, 1.5, 3).format() == "1.2346 [1.0000, 1.5000]"
    assert Interval(math.nan, math.nan, math.nan, 0).format() == "n/a"
    assert Interval(2.0, math.nan, math.nan, 1).format(digits=2) == "2.00"


def test_wilson_interval_of_two_in_ten_by_hand():
    # Wilson: (k + z^2/2) / (n + z^2) +- z / (n + z^2) * sqrt(k (n - k) / n + z^2 / 4)
    # k = 2, n = 10, z^2 = 3.841459: centre 3.920729 / 13.841459 = 0.283260; half-width
    # 1.959964 / 13.841459 * sqrt(1.6 + 0.960365) = 0.141601 * 1.600114 = 0.226578
    ci = proportion_ci(2, 10)
    assert ci.estimate == 0.2
    assert ci.lo == pytest.approx(0.283260 - 0.226578, abs=2e-6)  # 0.056682
    assert ci.hi == pytest.approx(0.283260 + 0.226578, abs=2e-6)  # 0.509838


def test_iqm_of_eight_values_by_hand():
    # int(0.25 * 8) = 2 cut from each end: mean(3, 4, 5, 6) = 4.5; the outlier does not count
    assert iqm([7.0, 1.0, 100.0, 3.0, 5.0, 2.0, 4.0, 6.0]) == 4.5
    # n = 6: int(1.5) = 1 cut from each end: mean(2, 3, 4, 10) = 4.75
    assert iqm([1.0, 2.0, 3.0, 4.0, 10.0, 50.0]) == 4.75
    # two rows (training seeds) are pooled: the middle of all 8 values
    assert iqm([[1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 100.0]]) == 4.5
    # a terminated episode is the worst score: it is cut like any outlier, until more than
    # a quarter of the episodes terminated
    inf = math.inf
    assert iqm([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, inf, inf]) == 4.5
    assert iqm([1.0, 2.0, 3.0, 4.0, 5.0, inf, inf, inf]) == inf


def test_probability_of_improvement_of_two_known_samples_by_hand():
    # lower is better; episode by episode: 1<2 win, 3>2 loss, 2=2 tie, inf=inf tie (both
    # terminated), 0.5<inf win -> (1 + 0 + 1/2 + 1/2 + 1) / 5 = 0.6
    x = [1.0, 3.0, 2.0, math.inf, 0.5]
    y = [2.0, 2.0, 2.0, math.inf, math.inf]
    assert probability_of_improvement(x, y) == pytest.approx(0.6)
    assert probability_of_improvement(y, x) == pytest.approx(0.4)
    # two training seeds against one reference: every row against the reference's row,
    # paired by episode. Row 2: 1<2 win, 1<2 win, 3>2 loss, 3<inf win, 3<inf win -> 4/5
    assert probability_of_improvement([x, [1.0, 1.0, 3.0, 3.0, 3.0]], y) == pytest.approx(0.7)
    with pytest.raises(ValueError, match="differ in episodes"):
        probability_of_improvement([1.0, 2.0], [1.0])
    with pytest.raises(ValueError, match="NaN"):
        probability_of_improvement([1.0, math.nan], [1.0, 2.0])


def test_iqm_interval_is_scipys_bootstrap_of_the_pooled_strata():
    rng = np.random.default_rng(5)
    x = rng.lognormal(0.0, 0.5, size=(3, 40))  # 3 training seeds x 40 test episodes
    ours = iqm_ci(x, seed=7, n_resamples=999)

    def pooled(a, b, c, axis=-1):
        return st.trim_mean(np.concatenate([a, b, c], axis=axis), 0.25, axis=axis)

    res = st.bootstrap(tuple(x), pooled, paired=True, vectorized=True, n_resamples=999,
                       method="percentile", rng=np.random.default_rng(7))
    assert ours.estimate == pytest.approx(st.trim_mean(x.ravel(), 0.25))
    assert (ours.lo, ours.hi) == (res.confidence_interval.low, res.confidence_interval.high)
    assert ours.lo < ours.estimate < ours.hi
    assert ours == iqm_ci(x, seed=7, n_resamples=999)  # seeded
    assert ours != iqm_ci(x, seed=8, n_resamples=999)


def test_poi_interval_is_scipys_bootstrap_paired_with_the_reference():
    rng = np.random.default_rng(9)
    y = rng.lognormal(0.0, 0.5, size=50)
    x = y * rng.lognormal(-0.3, 0.3, size=(2, 50))  # two seeds, about 26 % lower

    def stat(a, b, c, axis=-1):
        return (((a < c) + 0.5 * (a == c)).mean(axis=-1) + ((b < c) + 0.5 * (b == c)).mean(
            axis=-1)) / 2

    res = st.bootstrap((*x, y), stat, paired=True, vectorized=True, n_resamples=999,
                       method="percentile", rng=np.random.default_rng(3))
    ours = poi_ci(x, y, seed=3, n_resamples=999)
    assert ours.estimate == pytest.approx(probability_of_improvement(x, y))
    assert ours.lo == pytest.approx(res.confidence_interval.low, abs=1e-12)
    assert ours.hi == pytest.approx(res.confidence_interval.high, abs=1e-12)
    assert 0.5 < ours.lo < ours.estimate < ours.hi <= 1.0


def test_terminated_episodes_give_an_infinite_iqm_bound_not_nan():
    x = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, math.inf, math.inf])
    ci = iqm_ci(x, seed=0, n_resamples=999)
    assert ci.estimate == 4.5
    assert ci.hi == math.inf and math.isfinite(ci.lo) and ci.lo < 4.5
    assert ci.format(digits=2).endswith(", ∞]")
    worst = iqm_ci([1.0, math.inf, math.inf, math.inf], seed=0, n_resamples=999)
    assert worst.estimate == math.inf and worst.format(digits=1).startswith("∞")


def test_performance_profile_counts_scores_at_or_below_each_threshold():
    x = [[0.5, 1.0, 2.0, math.inf], [1.0, 3.0, math.inf, math.inf]]
    prof = performance_profile(x, [0.1, 1.0, 2.5, 1e9])
    # of 8 episodes: none <= 0.1; 0.5, 1, 1 <= 1; + 2 <= 2.5; + 3; the 3 terminated never
    assert prof.tolist() == [0.0, 3 / 8, 4 / 8, 5 / 8]
