"""Smoke tests of the ``uam-gym`` command with tiny budgets."""

from __future__ import annotations

import json

import numpy as np
import pytest

from uam_gym import cli, figures


def _synthetic_trace(path, n=50, rules_from=25):
    t = np.linspace(0.0, 4.9, n)
    cols = ["t"]
    data = [t]
    for group in ("xi", "xi_d", "d", "d_hat", "tau"):
        for k, s in enumerate(figures.STATES):
            cols.append(f"{group}_{s}")
            data.append(np.sin(t + k) * (0.1 if group != "xi_d" else 0.2))
    cols.append("rules")
    data.append(rules_from + (t > 2).astype(float))
    arr = np.column_stack(data)
    with open(path, "w") as f:
        f.write(",".join(cols) + "\n")
        for row in arr:
            f.write(",".join(repr(float(v)) for v in row) + "\n")


def test_figures_are_drawn_from_traces(tmp_path):
    _synthetic_trace(tmp_path / "kfri.csv")
    _synthetic_trace(tmp_path / "tsk.csv", rules_from=25)
    tr = figures.read_trace(tmp_path / "kfri.csv")
    assert tr["t"].shape == (50,) and tr["rules"][-1] == 26.0
    traces = {"kfri": tr, "tsk": figures.read_trace(tmp_path / "tsk.csv")}
    paths = figures.reproduction_figures(traces, tmp_path / "fig", t_a=3.0)
    assert len(paths) == 4
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_seed_lists_parse_ranges():
    assert cli._ints("0-3,10") == [0, 1, 2, 3, 10]
    assert cli._ints("7") == [7]


def test_reproduce_a_few_seconds(tmp_path, capsys):
    out = tmp_path / "rep"
    rc = cli.main(["reproduce", "--out", str(out), "--duration", "3.5",
                   "--estimators", "kfri,tsk"])
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    for est in ("kfri", "tsk"):
        m = summary[est]
        assert m["t_end"] == pytest.approx(3.5, abs=2e-3)
        assert set(m["steady_state_rmse"]) == set(figures.STATES)
    assert "K-FRI RMSE (paper)" in (out / "table_i.md").read_text()
    for name in ("fig2_estimation_errors", "fig3_position_attitude", "fig4_joints",
                 "fig5_rule_count"):
        assert (out / f"{name}.png").stat().st_size > 10_000
    assert "wrote" in capsys.readouterr().out


def test_tune_two_trials_then_evaluate_the_tuned_controller(tmp_path):
    out = tmp_path / "tune"
    assert cli.main(["tune", "--trials", "2", "--seeds", "100-101", "--out", str(out),
                     "--no-progress"]) == 0
    best = json.loads((out / "best.json").read_text())
    assert set(best["best_params"]) == {"rho_1", "rho_2", "s_hold", "gamma_scale"}
    assert best["best_value"] <= 1.0  # the paper's gains are trial 0 and score 1
    assert (out / "trials.csv").read_text().startswith("trial,rho_1")
    ev_out = tmp_path / "ev"
    assert cli.main(["evaluate", "--controllers", f"paper,tuned=tuned:{out}/best.json",
                     "--seeds", "1000-1001", "--scenarios", "randomized", "--out",
                     str(ev_out), "--no-progress", "--no-figure"]) == 0
    text = (ev_out / "summary.md").read_text()
    assert "| tuned |" in text and "Paired difference against **paper**" in text


def test_evaluate_rejects_an_unknown_controller(tmp_path, capsys):
    rc = cli.main(["evaluate", "--controllers", "pid", "--seeds", "1", "--out", str(tmp_path)])
    assert rc == 2
    assert "unknown controller 'pid'" in capsys.readouterr().err
