"""The bench command runs and reports every figure (a smoke run, not a timing test)."""

from __future__ import annotations

import json

from uam_gym import cli


def test_bench_reports_single_vector_and_overhead(tmp_path, capsys):
    out = tmp_path / "bench.json"
    argv = ["--quick", "--repeat", "1", "--sizes", "1,4", "--vector-agent-steps", "400"]
    argv += ["--json", str(out)]
    assert cli.main(["bench", *argv], prog="python -m uam_gym.bench") == 0
    text = capsys.readouterr().out
    assert text.startswith("# python -m uam_gym.bench --quick")
    assert "single env" in text and "Python layer" in text and "bare batch" in text
    res = json.loads(out.read_text())
    assert res["single"]["gym_make"] > 0 and res["single"]["bare_core"] > 0
    assert set(res["vector"]) == {"1", "4"}
    assert all(v["vector"] > 0 and v["bare_batch"] > 0 for v in res["vector"].values())
    # the two ratios, from the same run's figures
    assert "Pendulum-v1 through gym.make" in text and res["pendulum_gym_make"] > 0
    assert res["pendulum_over_gym_make"] == res["pendulum_gym_make"] / res["single"]["gym_make"]
    # make_vec against the single env over the same first steps of the same episodes
    assert res["single_same_steps"] > 0
    assert res["make_vec_over_single"] == res["vector"]["4"]["vector"] / res["single_same_steps"]
    assert f"over the same {res['vector']['4']['steps_per_env']} steps" in text
