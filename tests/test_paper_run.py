"""The zero action is the paper's controller: an episode of scenario="paper" reproduces the
core's reproduction (``_core.reproduce``, behind ``uam-gym reproduce``), metric for metric, bit
for bit."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
from _uam import ACT_DIM, LAW_IDS

import uam_gym
from uam_gym import _core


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


@pytest.mark.parametrize("env_id", LAW_IDS)
@pytest.mark.parametrize("estimator", ["kfri", "tsk"])
def test_zero_action_reproduces_the_bare_core_paper_run(env_id, estimator):
    m = episode_metrics(env_id, estimator)
    assert m == _core.run_scenario(json.loads(paper_json(estimator)))
    assert m["t_end"] == pytest.approx(40.0) and m["terminated"] is None


@pytest.fixture(scope="module")
def reproduction() -> dict:
    # The library code behind `uam-gym reproduce` and the uam-reproduce binary.
    return _core.reproduce(estimators=["kfri", "tsk"])["summary"]


@pytest.mark.parametrize("estimator", ["kfri", "tsk"])
def test_zero_residual_matches_the_core_reproduction(reproduction, estimator):
    ours = episode_metrics("uam_gym/UAMResidual-v0", estimator)
    theirs = reproduction[estimator]
    assert ours.keys() == theirs.keys()
    assert {"steady_state_rmse", "estimation_rmse", "rules_added", "t_end"} <= set(ours)
    for key in ours:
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
