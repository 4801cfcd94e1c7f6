"""The zero action is the paper's controller: an episode of scenario="paper" reproduces the
Rust reproduction's run, metric for metric, bit for bit."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from _uam import ACT_DIM, ENV_IDS

import uam_gym
from uam_gym import _core

ROOT = Path(__file__).resolve().parents[1]


def episode_metrics(env_id: str, estimator: str) -> dict:
    env = gym.make(env_id, scenario="paper", estimator=estimator)
    env.reset(seed=123)  # the paper scenario draws nothing: any seed
    zero = np.zeros(ACT_DIM[env_id], np.float32)
    while True:
        _, _, terminated, truncated, info = env.step(zero)
        if terminated or truncated:
            return info["metrics"]


def paper_json(estimator: str) -> str:
    sc = uam_gym.default_scenario("paper")
    sc["estimator"]["kind"] = estimator
    return json.dumps(sc)


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("estimator", ["kfri", "tsk"])
def test_zero_action_reproduces_the_bare_core_paper_run(env_id, estimator):
    m = episode_metrics(env_id, estimator)
    assert m == _core.run_scenario(json.loads(paper_json(estimator)))
    assert m["t_end"] == pytest.approx(40.0) and m["terminated"] is None


@pytest.fixture(scope="module")
def reproduction(tmp_path_factory) -> dict:
    cargo = shutil.which("cargo")
    if cargo is None:
        pytest.skip("cargo not on PATH: the Rust reproduction cannot be run")
    out = tmp_path_factory.mktemp("reproduce")
    subprocess.run(
        [cargo, "run", "--release", "--quiet", "--bin", "uam-reproduce", "--",
         "--out", str(out), "--estimators", "kfri,tsk"],
        cwd=ROOT, check=True, capture_output=True,
    )  # fmt: skip
    return json.loads((out / "summary.json").read_text())


@pytest.mark.parametrize("estimator", ["kfri", "tsk"])
def test_zero_residual_matches_the_uam_reproduce_binary(reproduction, estimator):
    ours = episode_metrics("uam_gym/UAMResidual-v0", estimator)
    theirs = reproduction[estimator]
    shared = set(ours) & set(theirs)
    assert {"steady_state_rmse", "estimation_rmse", "rules_added", "t_end"} <= shared
    for key in shared:
        assert ours[key] == theirs[key], key


def test_the_paper_option_of_a_randomized_env_is_the_paper_run():
    env = gym.make("uam_gym/UAMResidual-v0")  # scenario="randomized"
    env.reset(seed=0, options={"scenario": "paper"})
    zero = np.zeros(8, np.float32)
    while True:
        _, _, terminated, truncated, info = env.step(zero)
        if terminated or truncated:
            break
    assert info["metrics"] == _core.run_scenario("paper")
