"""``_core.reproduce``, the library reproduction behind ``uam-gym reproduce``: it is the bare
core's run of the same scenario (and so the environments' zero action), its traces are the
decimated control updates, and the command needs no Rust toolchain."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from _uam import assert_releases_the_interpreter

import uam_gym
from uam_gym import _config, _core
from uam_gym.evaluation import figures

DURATION = 4.0  # past the paper's t_a = 3 s, so the steady-state figures are defined
ROOT = Path(__file__).resolve().parents[1]


def scenario(estimator: str, duration: float = DURATION) -> dict:
    sc = uam_gym.default_scenario("paper")
    sc["sim"]["duration"] = duration
    sc["estimator"]["kind"] = estimator
    return sc


def no_nan(m: dict) -> dict:
    """Metrics with NaN as None, as summary.json holds them (JSON has no NaN)."""
    return json.loads(json.dumps(m).replace("NaN", "null"))


@pytest.fixture(scope="module")
def short() -> dict:
    return _core.reproduce(duration=DURATION, estimators=["kfri", "tsk", "none", "oracle"])


@pytest.mark.parametrize("estimator", ["kfri", "tsk", "none", "oracle"])
def test_each_run_is_the_bare_core_run_of_the_scenario(short, estimator):
    ours = short["summary"][estimator]
    assert ours == no_nan(_core.run_scenario(scenario(estimator)))
    if estimator != "none":  # `none` diverges at 2.99 s, before t_a
        assert ours["t_end"] == pytest.approx(DURATION) and ours["terminated"] is None
        assert all(math.isfinite(v) for v in ours["steady_state_rmse"].values())


@pytest.mark.parametrize("estimator", ["kfri", "tsk"])
def test_each_run_is_the_environments_zero_action(short, estimator):
    env = gym.make("uam_gym/UAMResidual-v0", scenario=scenario(estimator), estimator=estimator)
    env.reset(seed=0)
    while True:
        _, _, terminated, truncated, info = env.step(np.zeros(8, np.float32))
        if terminated or truncated:
            break
    assert short["summary"][estimator] == info["metrics"]


def test_traces_keep_every_tenth_control_update(short):
    n = round(DURATION / 1e-3)  # control updates at dt = 1 ms, control_divisor 1
    for estimator, tr in short["traces"].items():
        m = short["summary"][estimator]
        rows = math.ceil(round(m["t_end"] / 1e-3) / 10)
        assert tr["t"].shape == (rows,)
        # Update k is at step k, t = k dt; rows are updates 0, 10, 20, ...
        np.testing.assert_array_equal(tr["t"], np.arange(rows) * 10 * 1e-3)
        for group in ("xi", "xi_d", "d", "d_hat", "tau"):
            assert tr[group].shape == (rows, 8) and tr[group].dtype == np.float64
        assert tr["rules"].dtype == np.int64
    assert short["traces"]["kfri"]["t"].shape == (n // 10,)
    # K-FRI only adds rules; the rule count it ends with is the metric's.
    rules = short["traces"]["kfri"]["rules"]
    assert np.all(np.diff(rules) >= 0) and rules[-1] <= short["summary"]["kfri"]["rule_count"]
    kfri, tsk = short["summary"]["kfri"], short["summary"]["tsk"]
    initial = tsk["rule_count"]  # TSK without K-FRI keeps its initial base
    assert tsk["rules_added"] == 0 and set(np.unique(short["traces"]["tsk"]["rules"])) == {initial}
    assert kfri["rules_added"] > 0 and kfri["rule_count"] - kfri["rules_added"] == initial
    assert initial <= rules[0] and rules[-1] > initial
    # The oracle's estimate is the true disturbance; `none` estimates nothing.
    oracle = short["traces"]["oracle"]
    np.testing.assert_array_equal(oracle["d_hat"], oracle["d"])
    np.testing.assert_array_equal(short["traces"]["none"]["d_hat"], 0.0)
    assert set(short["rule_bases"]) == {"kfri", "tsk"}
    assert len(short["rule_bases"]["kfri"]["rules"]) == short["summary"]["kfri"]["rule_count"]


def test_table_i_and_report_speak_plainly(short):
    table = short["table_i"]
    assert "| x (cm) |" in table and "| q2 (rad) |" in table
    assert "(paper: 1056)" in table and "Neither run terminated." in table
    lines = short["report"]
    assert [ln.split(":")[0].strip() for ln in lines] == ["kfri", "tsk", "none", "oracle"]
    assert "terminated (attitude_singularity)" in lines[2]
    for text in [table, *lines]:
        assert "None" not in text and "Some(" not in text and "NaN" not in text
    # A run that ends early is said so, with the snake_case reason.
    early = _core.reproduce(duration=8.0, s_hold=2.0)  # TSK diverges at s_hold = 2 (README)
    tsk = early["summary"]["tsk"]
    assert tsk["terminated"] == "attitude_singularity" and tsk["t_end"] < 8.0
    end = f"K-FRI ran to the end; TSK terminated at {tsk['t_end']:.3f} s (attitude_singularity)."
    assert end in early["table_i"]


def test_written_files_are_the_returned_values(tmp_path, short):
    out = tmp_path / "rep"
    r = _core.reproduce(out, duration=DURATION, estimators=["kfri", "tsk", "none", "oracle"])
    assert r["summary"] == short["summary"]
    names = ["table_i.md", "kfri.csv", "kfri_rules.json", "tsk.csv", "tsk_rules.json",
             "none.csv", "oracle.csv", "summary.json"]
    assert r["files"] == [str(out / n) for n in names]
    assert json.loads((out / "summary.json").read_text()) == r["summary"]
    assert (out / "table_i.md").read_text() == r["table_i"]
    assert json.loads((out / "kfri_rules.json").read_text()) == r["rule_bases"]["kfri"]
    csv = figures.read_trace(out / "kfri.csv")
    tr = r["traces"]["kfri"]
    np.testing.assert_array_equal(csv["t"], tr["t"])
    for k, s in enumerate(_config.STATES):
        np.testing.assert_allclose(csv[f"tau_{s}"], tr["tau"][:, k], rtol=1e-9, atol=0)
    np.testing.assert_array_equal(csv["rules"], tr["rules"])


def test_the_scenario_is_a_dict_or_a_file(tmp_path):
    base = _core.reproduce(duration=1.0, estimators=["tsk"])["summary"]
    sc = uam_gym.default_scenario("paper")
    assert _core.reproduce(duration=1.0, estimators=["tsk"], scenario=sc)["summary"] == base
    path = tmp_path / "paper.json"
    path.write_text(json.dumps(sc))
    assert _core.reproduce(duration=1.0, estimators=["tsk"], scenario=path)["summary"] == base
    sc["controller"]["t_a"] = 0.5
    moved = _core.reproduce(duration=1.0, estimators=["tsk"], scenario=sc, post_ta="literal",
                            s_hold=0.2)["summary"]
    ctl = moved["meta"]["scenario"]["controller"]
    assert (ctl["t_a"], ctl["post_ta"], ctl["s_hold"]) == (0.5, "literal", 0.2)
    assert moved["tsk"] != base["tsk"]


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"duration": -1.0}, "sim.duration"),
    ({"duration": True}, "sim.duration"),
    ({"duration": 2e5}, "sim.duration"),  # a valid scenario, but too long a trace
    ({"s_hold": float("nan")}, "controller.s_hold"),
    ({"post_ta": "later"}, "controller.post_ta"),
    ({"estimators": "kfri"}, "estimators"),
    ({"estimators": []}, "estimators"),
    ({"estimators": ["kfri", "kfri"]}, "estimators"),
    ({"estimators": ["fuzzy"]}, "estimators"),
    ({"scenario": 3}, "scenario"),
    ({"scenario": {"sim": {"dt": 0.0}}}, "sim.dt"),
])  # fmt: skip
def test_bad_settings_name_the_field(kwargs, field, tmp_path):
    with pytest.raises(_core.ConfigError) as e:
        _core.reproduce(tmp_path / "never", **kwargs)
    assert e.value.field == field and field in str(e.value)
    assert not (tmp_path / "never").exists()


def test_a_missing_scenario_file_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"nowhere\.toml"):
        _core.reproduce(scenario=tmp_path / "nowhere.toml")


def test_uam_gym_reproduce_runs_without_cargo(tmp_path, short):
    env = {k: v for k, v in os.environ.items() if k != "UAM_REPRODUCE_BIN"}
    env["PATH"] = os.pathsep.join(
        d for d in env.get("PATH", "").split(os.pathsep)
        if d and shutil.which("cargo", path=d) is None
    )  # fmt: skip
    assert shutil.which("cargo", path=env["PATH"]) is None
    # The package under test (this checkout's), whichever directory the command starts in.
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    out = tmp_path / "rep"
    proc = subprocess.run(
        [sys.executable, "-m", "uam_gym.cli", "reproduce", "--out", str(out),
         "--duration", str(DURATION), "--estimators", "kfri,tsk,none,oracle"],
        cwd=tmp_path, env=env, capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary == short["summary"]
    for name in ("table_i.md", "kfri.csv", "tsk.csv", "none.csv", "oracle.csv",
                 "kfri_rules.json", "fig2_estimation_errors.png", "fig5_rule_count.png"):
        assert (out / name).stat().st_size > 0, name
    assert proc.stdout.splitlines()[:4] == short["report"]


def test_the_reproduction_releases_the_interpreter():
    # Four 40-s runs, ~0.1 s of Rust.
    assert_releases_the_interpreter(
        lambda: _core.reproduce(estimators=["kfri", "tsk", "none", "oracle"])
    )

