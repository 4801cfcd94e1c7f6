"""The tuning objective against hand-computed values, and a tiny study on a hardware level."""

import csv
import json
import math

import pytest

from uam_gym.training import tune

pytest.importorskip("optuna")


def _row(seed, pos, joint, terminated=0, t_end=40.0):
    return {"seed": seed, "pos_rmse_cm": pos, "joint_rmse_rad": joint,
            "terminated": terminated, "t_end": t_end}


def test_relative_objective_by_hand():
    ref = {1: (2.0, 0.1), 2: (4.0, 0.2)}
    rows = [_row(1, 1.0, 0.3), _row(2, math.nan, math.nan, terminated=1, t_end=3.0)]
    # (1/2 + 0.3/0.1)/2 = 1.75; a terminated episode costs TERMINATION_COST whenever it ends
    assert tune._scores(rows, ref).tolist() == pytest.approx([1.75, tune.TERMINATION_COST])


def test_absolute_objective_by_hand():
    rows = [_row(1, 2 * tune.POS_UNIT_CM, tune.JOINT_UNIT_RAD),
            _row(2, math.nan, math.nan, terminated=1, t_end=10.0),
            _row(3, math.nan, math.nan, terminated=1, t_end=0.0)]
    s = tune._scores(rows, None, duration=40.0)
    # (2 + 1)/2; 100 (2 - 10/40); 100 (2 - 0): lasting longer costs less, never below survival
    assert s.tolist() == pytest.approx([1.5, 175.0, 200.0])


def test_relative_objective_refuses_a_level_where_the_paper_terminates(tmp_path):
    with pytest.raises(ValueError, match="--objective absolute"):
        tune.tune(1, [100], tmp_path, scenario="realistic", progress=False)


def test_absolute_study_on_a_hardware_level(tmp_path):
    res = tune.tune(3, [100, 101], tmp_path, scenario="realistic", objective="absolute",
                    progress=False)
    best = json.loads((tmp_path / "best.json").read_text())
    assert best["objective_kind"] == "absolute"
    # the paper's gains are trial 0: the best is never worse; every episode of theirs ends
    assert res["best_value"] <= res["paper_reference"]["objective"]
    assert res["paper_reference"]["terminated"] == 2
    assert 100.0 < res["paper_reference"]["objective"] <= 200.0
    lo, hi = tune.WIDE_SPACE["gamma_scale"]
    assert lo <= best["best_params"]["gamma_scale"] <= hi and lo == 0.001
    # the absolute study searches the law's own t_floor, from the paper's 0.01 s (trial 0)
    assert set(best["best_params"]) == {"rho_1", "rho_2", "s_hold", "gamma_scale", "t_floor"}
    assert tune.WIDE_SPACE["t_floor"] == (0.01, 1.0) and tune.WIDE_SPACE["rho_1"][0] == 0.3
    with open(tmp_path / "trials.csv") as f:
        first = next(csv.DictReader(f))
    assert float(first["t_floor"]) == 0.01 and float(first["rho_1"]) == 3.5
