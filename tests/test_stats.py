"""The interval code against cases worked by hand (t and z quantiles from printed tables)."""

import math

import numpy as np
import pytest

from uam_gym.stats import (
    Interval,
    mean_ci,
    paired_difference,
    paired_relative_change,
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
