"""Paired evaluation: the per-episode figures by hand, controller specs, pairing, determinism."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from uam_gym import evaluation as ev

STATES = ev.STATES


def _metrics(rmse, peak, effort, conv=None, term=None, est=None, t_end=40.0):
    ch = lambda v: dict(zip(STATES, v, strict=True))  # noqa: E731
    return {
        "steady_state_rmse": ch(rmse),
        "steady_state_std": ch(rmse),
        "steady_state_peak": ch(peak),
        "convergence_time_s": conv,
        "convergence_tol": 0.01,
        "max_abs_eps1_at_ta": 0.5,
        "estimation_rmse": ch(est or [1.0] * 8),
        "effort_rms": ch(effort),
        "effort_peak": ch(effort),
        "rules_added": 3,
        "rule_count": 28,
        "t_end": t_end,
        "terminated": term,
    }


def test_episode_figures_of_a_synthetic_episode_by_hand():
    # position RMSE (3, 4, 12) cm -> |.| = 13 cm; joints (0.03, 0.04) rad -> 0.05 rad;
    # attitude (0.01, 0.02, 0.02) -> 0.03 rad; forces (1, 2, 2) N -> 3 N;
    # torques (0.1, 0.2, 0.2, 0.4, 0.4) N m -> sqrt(0.01+0.04+0.04+0.16+0.16) = 0.6403
    m = _metrics(
        rmse=[3.0, 4.0, 12.0, 0.01, 0.02, 0.02, 0.03, 0.04],
        peak=[5.0, 9.0, 7.0, 0.1, 0.1, 0.1, 0.2, 0.3],
        effort=[1.0, 2.0, 2.0, 0.1, 0.2, 0.2, 0.4, 0.4],
        conv=2.5,
        est=[2.0, 3.0, 6.0, 0, 0, 0, 0, 0],
    )
    row = ev.episode_row(m, t_a=3.0)
    assert row["pos_rmse_cm"] == pytest.approx(13.0)
    assert row["att_rmse_rad"] == pytest.approx(0.03)
    assert row["joint_rmse_rad"] == pytest.approx(0.05)
    assert row["peak_pos_after_ta_cm"] == 9.0
    assert row["peak_joint_after_ta_rad"] == 0.3
    assert row["effort_force_rms_N"] == pytest.approx(3.0)
    assert row["effort_torque_rms_Nm"] == pytest.approx(math.sqrt(0.41))
    assert row["estimation_rmse_force_N"] == pytest.approx(7.0)
    assert row["settled_by_ta"] == 1 and row["terminated"] == 0
    assert row["ss_rmse_z"] == 12.0
    # settles after t_a, or never
    assert ev.episode_row(dict(m, convergence_time_s=3.2), 3.0)["settled_by_ta"] == 0
    assert ev.episode_row(dict(m, convergence_time_s=None), 3.0)["settled_by_ta"] == 0


def test_a_terminated_episode_counts_as_terminated_not_as_an_rmse():
    m = _metrics([1.0] * 8, [1.0] * 8, [1e9] * 8, conv=None, term="attitude_singularity",
                 t_end=3.1)
    row = ev.episode_row(m, t_a=3.0)
    assert row["terminated"] == 1 and row["terminated_reason"] == "attitude_singularity"
    for key in ("pos_rmse_cm", "joint_rmse_rad", "peak_pos_after_ta_cm", "effort_force_rms_N"):
        assert math.isnan(row[key])
    assert row["settled_by_ta"] == 0


def test_controller_specs():
    c = ev.parse_controller("paper")
    assert (c.estimator, c.post_ta, c.env_id, c.policy) == ("kfri", "hold", ev.RESIDUAL_ID, None)
    c = ev.parse_controller("ref=paper:tsk:literal")
    assert (c.name, c.estimator, c.post_ta) == ("ref", "tsk", "literal")
    assert ev.parse_controller("paper:literal").post_ta == "literal"
    with pytest.raises(ValueError, match="estimator"):
        ev.parse_controller("paper:kalman")
    with pytest.raises(ValueError, match="unknown controller"):
        ev.parse_controller("pid")


def test_tuned_gains_go_into_the_scenario(tmp_path):
    path = tmp_path / "best.json"
    path.write_text(json.dumps({"best_params": {"rho_1": 5.0, "rho_2": 2.0, "s_hold": 0.3,
                                                "gamma_scale": 2.0}}))
    c = ev.parse_controller(f"tuned:{path}")
    sc = c.env_kwargs("randomized")["scenario"]
    assert sc["name"] == "randomized"
    assert (sc["controller"]["rho_1"], sc["controller"]["rho_2"]) == (5.0, 2.0)
    assert sc["controller"]["s_hold"] == 0.3
    assert sc["estimator"]["gamma"][0] == pytest.approx(400.0)  # 2 x the default 200
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    with pytest.raises(ValueError, match="rho_1"):
        ev.load_gains(bad)


def test_same_controller_twice_is_the_same_episode_per_seed():
    a, b = ev.parse_controller("a=paper"), ev.parse_controller("b=paper")
    rows = ev.evaluate([a, b], [3, 4], ["randomized"], progress=False)
    s = ev.summarize(rows, "a")
    d = s["scenarios"]["randomized"]["controllers"]["b"]["diff_vs_reference"]["pos_rmse_cm"]
    assert d["estimate"] == 0.0 and d["n"] == 2
    by_seed = {(r["controller"], r["seed"]): r["pos_rmse_cm"] for r in rows}
    assert by_seed["a", 3] == by_seed["b", 3] != by_seed["a", 4]


def test_evaluation_is_deterministic(tmp_path):
    specs = ["paper", "paper:tsk"]
    outs = []
    for k in range(2):
        controllers = [ev.parse_controller(s) for s in specs]
        rows = ev.evaluate(controllers, [11, 12], ["paper", "randomized"], progress=False)
        summary = ev.summarize(rows, "paper", seed=0)
        ev.write(tmp_path / str(k), rows, summary, "cmd", figure=k == 0)
        outs.append(tmp_path / str(k))
    for name in ("summary.md", "episodes.csv", "summary.json"):
        assert (outs[0] / name).read_text() == (outs[1] / name).read_text()
    text = (outs[0] / "summary.md").read_text()
    assert "## Scenario `randomized` (2 episodes, seeds 11-12)" in text
    assert (outs[0] / "rmse.png").stat().st_size > 10_000
    rows = json.loads((outs[0] / "episodes.json").read_text())
    assert {r["scenario"] for r in rows} == {"paper", "randomized"}
    assert len(rows) == 2 * (1 + 2)


def test_the_paper_run_matches_the_core_reproduction():
    from uam_gym import _core

    rows = ev.evaluate([ev.parse_controller("paper")], [0], ["paper"], progress=False)
    ref = _core.run_scenario("paper")
    x = ref["steady_state_rmse"]
    want = math.sqrt(x["x"] ** 2 + x["y"] ** 2 + x["z"] ** 2)
    assert rows[0]["pos_rmse_cm"] == pytest.approx(want, rel=1e-12)
    assert np.isfinite(rows[0]["return"])


def test_shipped_policies_act_on_raw_observations():
    import gymnasium as gym
    from stable_baselines3 import PPO

    import uam_gym  # noqa: F401
    from uam_gym import baselines

    for name, env_id in (("residual-ppo", ev.RESIDUAL_ID), ("gains-ppo", ev.GAINS_ID)):
        model = PPO.load(baselines.path(name), device="cpu")
        env = gym.make(env_id, scenario="randomized")
        obs, _ = env.reset(seed=2000)
        for _ in range(400):  # past t_a = 3 s
            action, _ = model.predict(obs, deterministic=True)
            assert action.shape == env.action_space.shape
            assert env.action_space.contains(action.astype(np.float32))
            obs, _, terminated, truncated, info = env.step(action)
            assert not (terminated or truncated)
        assert np.all(np.abs(info["eps1"][:3]) < 0.5)  # tracking, not diverging


def test_shipped_names_are_controllers(tmp_path):
    from uam_gym import baselines

    c = ev.parse_controller("tuned")
    assert c.name == "tuned" and c.policy is None
    assert c.gains == ev.load_gains(baselines.path("tuned"))
    assert c.gains["s_hold"] != 0.5  # the tuned gains, not the paper's
    c = ev.parse_controller("t=tuned:tsk:literal")
    assert (c.name, c.estimator, c.post_ta) == ("t", "tsk", "literal")
    assert c.gains == ev.load_gains(baselines.path("tuned"))
    # a file still works, and the old `tuned:FILE` form reads it, not the shipped one
    path = tmp_path / "best.json"
    path.write_text(json.dumps({"rho_1": 5.0, "rho_2": 2.0, "s_hold": 0.3, "gamma_scale": 2.0}))
    assert ev.parse_controller(f"tuned:{path}").gains["rho_1"] == 5.0
    for name, env_id in (("residual-ppo", ev.RESIDUAL_ID), ("gains-ppo", ev.GAINS_ID)):
        c = ev.parse_controller(name)
        assert (c.name, c.env_id) == (name, env_id) and c.policy is not None
        assert c.policy(np.zeros((2, 36), np.float32)).shape == (2, 8 if "res" in name else 3)
    c = ev.parse_controller(f"mine=ppo:{baselines.path('gains-ppo')}")
    assert (c.name, c.env_id) == ("mine", ev.GAINS_ID)


def test_bad_policy_files_are_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="not found"):
        ev.parse_controller(str(tmp_path / "missing.zip"))
    text = tmp_path / "notes.zip"
    text.write_text("not a zip")
    with pytest.raises(ValueError, match="is not a zip"):
        ev.parse_controller(str(text))
    import zipfile

    other = tmp_path / "other.zip"
    with zipfile.ZipFile(other, "w") as z:
        z.writestr("readme.txt", "hello")
    with pytest.raises(ValueError, match="not an SB3 model"):
        ev.parse_controller(str(other))
    with pytest.raises(ValueError, match="unknown algorithm 'dqn'"):
        ev.parse_controller(f"dqn:{other}")
    with pytest.raises(ValueError, match="not JSON"):
        ev.parse_controller(f"tuned:{text}")
