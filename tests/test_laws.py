"""The controller family from Python: the ``controller`` keyword, the evaluation's law specs,
tuned gains of every law, and the laws that fly the hardware levels (their witnesses)."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import uam_gym
from uam_gym import ConfigError, _config, baselines
from uam_gym.evaluation import controllers, episodes


def test_the_laws_come_from_the_core():
    assert _config.LAWS == ("paper", "pd", "geometric", "mpc")


def test_the_controller_keyword_selects_the_law_and_an_unknown_one_is_named():
    env = gym.make("uam_gym/UAMResidual-v0", scenario="realistic", controller="pd")
    assert env.unwrapped.scenario()["controller"]["law"] == "pd"
    env.close()
    with pytest.raises(ConfigError, match=r"controller\.law.*paper.*pd.*geometric.*mpc"):
        gym.make("uam_gym/UAMResidual-v0", controller="lqr")


def test_law_specs_parse_with_their_estimator():
    c = controllers.parse_controller("pd")
    assert (c.law, c.estimator) == ("pd", "none")
    c = controllers.parse_controller("geometric:oracle")
    assert (c.law, c.estimator) == ("geometric", "oracle")
    kw = controllers.parse_controller("pd:kfri").env_kwargs("realistic")
    # the evaluation scores with the reward weights of before the survival reward
    assert kw.pop("reward_weights") == dict(uam_gym._core.LEGACY_REWARD_WEIGHTS)
    assert kw == {"scenario": "realistic", "controller": "pd", "estimator": "kfri",
                  "post_ta": "hold"}
    for bad in ("pd:hold", "pd:kfri:hold", "geometric:xyz"):
        with pytest.raises(ValueError, match="controller"):
            controllers.parse_controller(bad)


def test_tuned_pd_gains_set_every_channel_by_hand():
    gains = {"omega_position": 3.0, "omega_attitude": 15.0, "omega_joint": 30.0, "zeta": 0.8,
             "ki_ratio": 0.25, "gamma_scale": 0.5}
    sc = controllers.tuned_scenario("realistic", gains, "pd")
    pd = sc["controller"]["pd"]
    assert sc["controller"]["law"] == "pd"
    assert pd["omega"] == [3.0] * 3 + [15.0] * 3 + [30.0] * 2
    assert pd["zeta"] == [0.8] * 8
    assert pd["ki"] == pytest.approx([0.25 * 27.0] * 3 + [0.25 * 3375.0] * 3
                                     + [0.25 * 27000.0] * 2)
    base = json.loads(uam_gym._core.default_scenario("realistic"))["estimator"]["gamma"]
    assert sc["estimator"]["gamma"] == pytest.approx([0.5 * g for g in base])
    geo = controllers.tuned_scenario("underactuated", {**gains, "ki_ratio": 0.0}, "geometric")
    assert geo["controller"]["geometric"] == {
        "position_omega": 3.0, "attitude_omega": 15.0, "joint_omega": 30.0,
        "position_zeta": 0.8, "attitude_zeta": 0.8, "joint_zeta": 0.8}


def test_a_tuned_file_names_its_law(tmp_path):
    f = tmp_path / "best.json"
    f.write_text(json.dumps({"law": "geometric", "best_params": {
        "omega_position": 4, "omega_attitude": 12, "omega_joint": 12, "zeta": 1,
        "gamma_scale": 1}}))
    law, gains = controllers.load_tuned(f)
    assert law == "geometric" and gains["omega_attitude"] == 12.0
    # `tuned:FILE` runs the file's law, not the paper's with its gains
    (c,) = controllers.parse_controllers(f"tuned:{f}:none", "realistic")
    assert (c.law, c.estimator, c.gains["omega_attitude"]) == ("geometric", "none", 12.0)
    assert c.env_kwargs("realistic")["scenario"]["controller"]["law"] == "geometric"
    f.write_text(json.dumps({"law": "pd", "best_params": {"omega_position": 4}}))
    with pytest.raises(ValueError, match="no omega_attitude"):
        controllers.load_tuned(f)
    f.write_text(json.dumps({"law": "lqr", "best_params": {}}))
    with pytest.raises(ValueError, match="law 'lqr'"):
        controllers.load_tuned(f)


def test_a_pd_study_starts_from_the_cores_default_gains(tmp_path):
    pytest.importorskip("optuna")
    from uam_gym.training import tune

    res = tune.tune(2, [100, 101], tmp_path, scenario="realistic", estimator="none",
                    progress=False, objective="absolute", law="pd")
    d = uam_gym._core.DEFAULT_LAW_GAINS["pd"]
    assert res["law"] == "pd"
    assert res["default_params"]["omega_attitude"] == d["omega"][3]
    assert set(res["best_params"]) == set(controllers.LAW_GAINS["pd"])
    assert "ki_ratio" in res["search_space_log"] and "gamma_scale" not in res["search_space_log"]
    law, _ = controllers.load_tuned(tmp_path / "best.json")
    assert law == "pd"


def test_tuned_mpc_weights_and_horizon_set_the_mpc_table_by_hand():
    gains = {"q_position": 800.0, "q_attitude": 50.0, "q_joint": 300.0, "rate_scale": 2.0,
             "r_scale": 0.5, "horizon": 13.6, "gamma_scale": 1.0}
    sc = controllers.tuned_scenario("hard", gains, "mpc")
    d = uam_gym._core.DEFAULT_LAW_GAINS["mpc"]
    m = sc["controller"]["mpc"]
    assert sc["controller"]["law"] == "mpc"
    assert m["q_xi"] == [800.0] * 3 + [50.0] * 3 + [300.0] * 2
    assert m["q_xi_dot"] == [2.0 * v for v in d["q_xi_dot"]]
    assert m["r_thrust"] == 0.5 * d["r_thrust"] and m["r_rate_servo"] == 0.5 * d["r_rate_servo"]
    assert (m["horizon"], m["moves"]) == (14, min(d["moves"], 14))
    assert uam_gym._core.Scenario(sc).to_dict()["controller"]["mpc"]["horizon"] == 14
    c = controllers.parse_controller("mpc:oracle")
    assert (c.law, c.estimator) == ("mpc", "oracle")


@pytest.mark.parametrize("env_id", ["uam_gym/UAMResidual-v0", "uam_gym/UAMGains-v0"])
def test_both_envs_run_on_the_mpc_and_report_its_solves(env_id):
    env = gym.make(env_id, scenario="realistic", controller="mpc", estimator="none")
    env.reset(seed=3)
    for _ in range(30):
        _, _, terminated, _, info = env.step(0.5 * env.action_space.sample())
        assert not terminated
    assert info["mpc_status"] == "solved" and info["mpc_fallbacks"] == 0
    assert info["mpc_iterations"] > 0
    env.close()
    # The other laws have no MPC keys; the ideal plant runs the MPC without bounds.
    env = gym.make(env_id, scenario="realistic", controller="pd", estimator="none")
    env.reset(seed=3)
    assert "mpc_status" not in env.step(env.action_space.sample())[4]
    env = gym.make(env_id, scenario="paper", controller="mpc")
    env.reset(seed=3)
    assert env.step(0 * env.action_space.sample())[4]["mpc_status"] == "solved"


def test_an_mpc_study_searches_weights_and_horizon(tmp_path):
    pytest.importorskip("optuna")
    from uam_gym.training import tune

    res = tune.tune(1, [100], tmp_path, scenario="realistic", estimator="none",
                    progress=False, objective="absolute", law="mpc")
    d = uam_gym._core.DEFAULT_LAW_GAINS["mpc"]
    assert res["law"] == "mpc"
    assert res["default_params"]["horizon"] == d["horizon"]
    assert set(res["best_params"]) == set(controllers.LAW_GAINS["mpc"])
    assert "horizon" in res["search_space_log"] and "gamma_scale" not in res["search_space_log"]
    assert controllers.load_tuned(tmp_path / "best.json")[0] == "mpc"


@pytest.mark.parametrize(("level", "spec"), [("actuated", "pd"), ("realistic", "pd"),
                                             ("realistic", "geometric"),
                                             ("actuated", "tuned-pd"), ("realistic", "tuned-pd"),
                                             ("underactuated", "geometric"),
                                             ("underactuated", "tuned-geometric"),
                                             ("delayed", "pd"), ("delayed", "tuned"),
                                             ("limited", "geometric"), ("hard", "mpc"),
                                             ("hard", "tuned-mpc")])
def test_an_analytic_law_flies_the_hardware_level(level, spec):
    # The levels' witnesses (the shipped tuned laws, the MPC on `hard`) and the laws'
    # defaults, kept alive on three test seeds for the whole 40-s episode (the paper's law
    # loses every one of them within 1.1 s on the hardware levels). On the quadrotor the
    # cascade needs the yaw-last allocation, the tilt-prioritised error and the yaw limit
    # together (docs/model.md §5.1): without any one of them it is lost within 14 s.
    c = controllers.parse_controller(spec, level)
    out = episodes.run_episodes(c, level, [2000, 2001, 2002])
    assert [o["terminated_reason"] for o in out] == [None] * 3
    for o in out:
        m = o["metrics"]
        assert m["t_end"] == pytest.approx(40.0)
        assert np.isfinite(m["steady_state_rmse"]["x"])


def test_the_paper_laws_own_t_floor_flies_the_delayed_rung():
    # On `delayed` the paper's law dies at t_a (the gain rho / t_floor = 350 s^-1 against
    # 1 ms of latency): seed 2010 terminates with the paper's t_floor = 0.01 s and lasts
    # with 0.1 s, all else the paper's; the tuned file searched t_floor and carries it.
    def lasted(t_floor):
        gains = {"rho_1": 3.5, "rho_2": 3.0, "s_hold": 0.5, "gamma_scale": 1.0,
                 "t_floor": t_floor}
        c = controllers.Controller("p", "tuned", estimator="kfri", gains=gains)
        return episodes.run_episodes(c, "delayed", [2010])[0]["terminated_reason"] is None

    assert not lasted(0.01) and lasted(0.1)
    law, gains = controllers.load_tuned(
        dict(baselines.for_level("delayed")["tuned"])["s0"])
    assert law == "paper" and 0.01 < gains["t_floor"] <= 1.0
    sc = controllers.tuned_scenario("delayed", {**gains, "s_hold": 0.001}, "paper")
    assert sc["controller"]["t_floor"] == gains["t_floor"]
    assert sc["controller"]["s_hold"] == gains["t_floor"]  # raised to the floor



def test_the_observer_is_an_estimator_of_every_interface_and_its_time_constant_is_checked():
    # named by the core, so the CLI's specs and --estimator take it without a list of ours
    assert "observer" in _config.ESTIMATORS
    c = controllers.parse_controller("pd:observer")
    assert (c.law, c.estimator) == ("pd", "observer")
    sc = uam_gym.default_scenario("paper")
    assert sc["estimator"]["observer_tau_s"] == 0.05
    env = gym.make("uam_gym/UAMResidual-v0", scenario=sc, estimator="observer",
                   controller="pd")
    _, info = env.reset(seed=0)
    assert np.all(info["d_hat"] == 0.0)
    for _ in range(10):
        _, _, term, _, info = env.step(np.zeros(8, np.float32))
    assert not term and np.all(np.isfinite(info["d_hat"])) and np.any(info["d_hat"] != 0.0)
    env.close()
    for bad in (0.0, -0.05, float("nan"), 11.0):
        sc["estimator"]["observer_tau_s"] = bad
        with pytest.raises(ConfigError, match=r"estimator\.observer_tau_s.*\(0, 10\]"):
            gym.make("uam_gym/UAMResidual-v0", scenario=sc, estimator="observer")
