"""The evaluation's statistics pair episodes by seed: by-hand checks tight enough that an
unpaired bootstrap, mispaired seeds, rows taken in arrival order or a missing per-member
factor each fail."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from scipy import stats as st

from uam_gym import _config
from uam_gym import evaluation as ev
from uam_gym.evaluation import report
from uam_gym.evaluation.stats import mean_ci, paired_relative_change

Z_975 = st.norm.ppf(0.975)


def test_relative_change_interval_has_the_paired_width_of_the_delta_method():
    # a = 0.6 b + small noise: the pairs move together, so the paired interval of
    # mean(a) / mean(b) - 1 is narrow (delta method: se = sd(a - R b) / (sqrt(n) mean(b)));
    # resampling a and b independently would add b's own spread, about 4.6x wider here.
    rng = np.random.default_rng(3)
    b = rng.uniform(1.0, 2.0, size=30)
    a = 0.6 * b + rng.normal(0.0, 0.05, size=30)
    ratio = a.mean() / b.mean()
    se = np.std(a - ratio * b, ddof=1) / (math.sqrt(a.size) * b.mean())
    ci = paired_relative_change(a, b, seed=11, n_resamples=4000)
    width = ci.hi - ci.lo
    assert 0.8 * 2 * Z_975 * se < width < 1.2 * 2 * Z_975 * se
    assert ci.lo < ratio - 1.0 < ci.hi
    # an unpaired percentile bootstrap of the same data, by hand, for the contrast
    g = np.random.default_rng(0)
    idx_a = g.integers(0, a.size, size=(4000, a.size))
    idx_b = g.integers(0, b.size, size=(4000, b.size))
    unpaired = np.percentile(a[idx_a].mean(1) / b[idx_b].mean(1) - 1.0, [2.5, 97.5])
    assert unpaired[1] - unpaired[0] > 3.0 * width


# ---------------------------------------------------------------------------------------
# summarize on synthetic rows: every figure one number per (controller, member, seed)

KEYS = (
    [k for k, _, _ in report.SUMMARY_COLUMNS]
    + [k for k, _, _ in report.MORE_COLUMNS]
    + [f"ss_rmse_{s}" for s in _config.STATES]
    + [k for k, _, _ in report.ACTUATION_KEYS]
    + ["settled_by_ta"]
)


def _row(controller: str, member: str, seed: int, value: float, terminated: bool = False):
    row = {k: value for k in KEYS}
    row.update(controller=controller, member=member, spec=controller, scenario="lvl", seed=seed,
               terminated=1 if terminated else 0, t_end=2.0 if terminated else 40.0,
               settled_by_ta=0)
    if terminated:
        for k in KEYS:
            if k not in ("actuator_saturation_fraction", "return", "rules_added",
                         "settled_by_ta"):
                row[k] = math.nan
    return row


SEEDS = (10, 11, 12, 13)
REF = {10: 1.0, 11: 4.0, 12: 2.0, 13: 8.0}  # far apart: any mispairing moves the result
MEMBER = {"s0": 0.5, "s1": -0.25}  # each member's offset from the reference, per seed


def _rows():
    rows = [_row("ref", "", s, REF[s]) for s in SEEDS]
    rows += [_row("two", m, s, REF[s] + off + 0.01 * s) for m, off in MEMBER.items()
             for s in SEEDS]
    return rows


def _hand_diffs(skip=()):
    """The paired differences of `two` against `ref` by hand: member by member, seed by seed."""
    return [off + 0.01 * s for m, off in MEMBER.items() for s in SEEDS if (m, s) not in skip]


def test_two_training_seeds_pair_each_members_episode_with_the_reference_of_its_seed():
    summary = ev.summarize(_rows(), "ref", seed=0)
    entry = summary["scenarios"]["lvl"]["controllers"]["two"]
    assert entry["members"] == ["s0", "s1"] and entry["n"] == 8
    got = entry["diff_vs_reference"]["pos_rmse_cm"]
    want = mean_ci(_hand_diffs())
    assert (got["estimate"], got["lo"], got["hi"]) == pytest.approx(
        (want.estimate, want.lo, want.hi), rel=1e-12)
    assert got["n"] == 8


def test_rows_in_any_order_with_a_missing_episode_are_paired_by_seed():
    rows = _rows()
    rows = [r for r in rows if not (r["member"] == "s1" and r["seed"] == 12)]
    random.Random(5).shuffle(rows)
    summary = ev.summarize(rows, "ref", seed=0)
    lvl = summary["scenarios"]["lvl"]
    assert lvl["seeds"] == list(SEEDS)
    entry = lvl["controllers"]["two"]
    assert entry["n"] == 7
    got = entry["diff_vs_reference"]["pos_rmse_cm"]
    want = mean_ci(_hand_diffs(skip={("s1", 12)}))
    assert (got["estimate"], got["lo"], got["hi"]) == pytest.approx(
        (want.estimate, want.lo, want.hi), rel=1e-12)
    # the relative change by hand: mean over the 7 pairs of each side
    a = [REF[s] + off + 0.01 * s for m, off in MEMBER.items() for s in SEEDS
         if (m, s) != ("s1", 12)]
    b = [REF[s] for m in MEMBER for s in SEEDS if (m, s) != ("s1", 12)]
    assert entry["relative_vs_reference"]["pos_rmse_cm"]["estimate"] == pytest.approx(
        sum(a) / sum(b) - 1.0, rel=1e-12)
    # each member's IQM over its own seeds (4 values: the middle 2; s1 has 3: int(0.75) = 0
    # cut, the mean)
    per = entry["protocol"]["iqm_per_member"]["pos_rmse_cm"]
    s0 = sorted(REF[s] + 0.5 + 0.01 * s for s in SEEDS)
    s1 = [REF[s] - 0.25 + 0.01 * s for s in SEEDS if s != 12]
    assert per["s0"] == pytest.approx((s0[1] + s0[2]) / 2, rel=1e-12)
    assert per["s1"] == pytest.approx(sum(s1) / 3, rel=1e-12)


def test_a_reference_termination_counts_once_per_training_seed():
    rows = [_row("ref", "", s, REF[s], terminated=(s == 11)) for s in SEEDS]
    rows += [_row("two", m, s, REF[s] + off) for m, off in MEMBER.items() for s in SEEDS]
    rows += [_row("one", "", s, REF[s], terminated=(s in (11, 13))) for s in SEEDS]
    per = ev.summarize(rows, "ref", seed=0)["scenarios"]["lvl"]["controllers"]
    # `two` lasts on seed 11 with both members, where the reference ended: 0 - 1 x 2
    assert per["two"]["terminations_vs_reference"] == -2
    assert per["one"]["terminations_vs_reference"] == 1
    # P(lasts longer) by hand: on seed 11 each member wins, elsewhere ties
    assert per["two"]["protocol"]["poi_lasted_vs_reference"]["estimate"] == pytest.approx(
        (1.0 + 0.5 * 3) / 4)


def test_survival_is_the_kaplan_meier_product_by_hand():
    from uam_gym.evaluation.figures import survival

    # 5 episodes: ends at 1 s, two at 2 s, two run to 40 s (censored there)
    t, s_t = survival([1.0, 2.0, 2.0, 40.0, 40.0], [1, 1, 1, 0, 0])
    assert t[0] == 0.0 and s_t[0] == 1.0
    at = dict(zip(t[1:-1], s_t[1:-1], strict=True))
    assert at[1.0] == pytest.approx(4 / 5)
    assert at[2.0] == pytest.approx(4 / 5 * (1 - 2 / 4))
    assert s_t[-1] == pytest.approx(0.4) and t[-1] == 40.0
    # censoring before an event shrinks the risk set (1 censored at 1 s: 2 at risk at 2 s)
    t, s_t = survival([1.0, 2.0, 3.0], [0, 1, 1])
    at = dict(zip(t[1:-1], s_t[1:-1], strict=True))
    assert at[2.0] == pytest.approx(0.5) and at[3.0] == pytest.approx(0.0)
    # nothing ended: flat at 1
    t, s_t = survival([40.0, 40.0], [0, 0])
    assert list(s_t) == [1.0, 1.0]
