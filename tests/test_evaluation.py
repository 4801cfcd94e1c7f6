"""Paired evaluation: the per-episode figures by hand, controller specs, pairing, determinism."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import uam_gym
from uam_gym import _config
from uam_gym import evaluation as ev
from uam_gym.evaluation import controllers

STATES = _config.STATES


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
    assert (c.estimator, c.post_ta, c.env_id, c.policy) == ("kfri", "hold", _config.RESIDUAL_ID,
                                                            None)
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

    for name, env_id in (("residual-ppo", _config.RESIDUAL_ID), ("gains-ppo", _config.GAINS_ID)):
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
    for name, env_id in (("residual-ppo", _config.RESIDUAL_ID), ("gains-ppo", _config.GAINS_ID)):
        c = ev.parse_controller(name)
        assert (c.name, c.env_id) == (name, env_id) and c.policy is not None
        assert c.policy(np.zeros((2, 36), np.float32)).shape == (2, 8 if "res" in name else 3)
    c = ev.parse_controller(f"mine=ppo:{baselines.path('gains-ppo')}")
    assert (c.name, c.env_id) == ("mine", _config.GAINS_ID)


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


# ---------------------------------------------------------------------------------------
# The protocol: levels, training seeds, the table

SHORT = 500  # 5-s episodes: past t_a = 3 s, so each has a steady state over [3, 5] s


def test_the_table_of_a_tiny_run_by_hand(tmp_path):
    from uam_gym.evaluation import stats

    # A "method" of two training seeds (members; here two estimators stand in for two
    # policies) beside the paper's controller and the estimator-free one, which terminates.
    two = [ev.Controller("two", "two", member="s0"),
           ev.Controller("two", "two", estimator="oracle", member="s1")]
    controllers = [ev.parse_controller("paper"), ev.parse_controller("paper:none"), *two]
    rows = ev.evaluate(controllers, [2000, 2001], ["randomized"], progress=False,
                       max_episode_steps=SHORT)
    assert {r["t_end"] for r in rows if not r["terminated"]} == {5.0}
    assert [(r["controller"], r["member"]) for r in rows[-4:]] == [
        ("two", "s0"), ("two", "s0"), ("two", "s1"), ("two", "s1")]
    summary = ev.summarize(rows, "paper", seed=0)
    paths = ev.write(tmp_path, rows, summary, "cmd")
    assert {p.name for p in paths} >= {"table.md", "table.csv", "table.json", "profiles.png",
                                       "survival.png"}

    def score(name, key):
        return [math.inf if r["terminated"] else r[key] for r in rows
                if r["controller"] == name]

    table = {r["controller"]: r for r in json.loads((tmp_path / "table.json").read_text())[
        "rows"]}
    # 4 episodes of `two`: int(0.25 * 4) = 1 cut from each end, the IQM is the middle two
    s = sorted(score("two", "pos_rmse_cm"))
    assert table["two"]["pos_rmse_iqm"]["estimate"] == pytest.approx((s[1] + s[2]) / 2)
    assert table["two"]["members"] == ["s0", "s1"] and table["two"]["episodes"] == 4
    # P(better) by hand: each member's episode against the paper's on the same seed
    ref = score("paper", "joint_rmse_rad")
    mine = score("two", "joint_rmse_rad")
    wins = [(m < ref[k % 2]) + 0.5 * (m == ref[k % 2]) for k, m in enumerate(mine)]
    assert table["two"]["poi_joint"]["estimate"] == pytest.approx(sum(wins) / 4)
    # paper:none terminates (at least once in 5 s): the worst score, so it loses that
    # episode, and with 2 episodes (nothing cut) its IQM is the mean, inf
    none = table["paper:none"]
    k = sum(r["terminated"] for r in rows if r["controller"] == "paper:none")
    assert k >= 1 and none["terminated_count"] == k
    ref = score("paper", "pos_rmse_cm")
    wins = [(m < r) + 0.5 * (m == r) for m, r in zip(score("paper:none", "pos_rmse_cm"), ref,
                                                     strict=True)]
    assert none["poi_pos"]["estimate"] == sum(wins) / 2 <= 0.5
    assert none["pos_rmse_iqm"]["estimate"] == "inf"
    assert none["terminated"]["lo"] == pytest.approx(stats.proportion_ci(k, 2).lo)
    # how long its episodes lasted: the median and quartiles of t_end, by hand
    t_none = sorted(r["t_end"] for r in rows if r["controller"] == "paper:none")
    assert none["lasted"]["estimate"] == pytest.approx(sum(t_none) / 2)
    assert (none["lasted"]["lo"], none["lasted"]["hi"]) == pytest.approx(
        (t_none[0] + 0.25 * (t_none[1] - t_none[0]), t_none[0] + 0.75 * (t_none[1] - t_none[0])))
    # P(lasts longer) by hand: paper:none against the paper, which ran to the end (5 s)
    longer = [(t > 5.0) + 0.5 * (t == 5.0) for t in
              (r["t_end"] for r in rows if r["controller"] == "paper:none")]
    assert none["poi_lasted"]["estimate"] == pytest.approx(sum(longer) / 2) and k >= 1
    assert none["poi_lasted"]["estimate"] <= 0.25
    assert table["two"]["poi_lasted"]["estimate"] == 0.5  # all to the end: ties
    assert table["paper"]["poi_pos"] is None  # the reference against itself: no figure
    assert table["paper"]["saturation"]["n"] == 0  # ideal plant: no actuation figures
    md = (tmp_path / "table.md").read_text()
    assert md.startswith("Generated by `cmd`.")
    line = next(ln for ln in md.splitlines() if ln.startswith("| `randomized` | paper:none"))
    assert f"| {k}/2 · {50 * k:.1f} % [" in line and "| ∞ " in line
    assert line.endswith("| — | — |")
    assert "| `randomized` | **paper** (reference) | — | 2 | 0/2 · 0.0 % [" in md
    assert "| 0/2 · 0.0 % [0.0, 65.8] | all |" in md  # nothing terminated: no time to show
    # two training seeds: each one's IQM beside the pooled one (n = 2: the mean of 2)
    per = [sorted(score("two", "pos_rmse_cm")[2 * k: 2 * k + 2]) for k in (0, 1)]
    assert table["two"]["pos_rmse_iqm_per_member"] == pytest.approx(
        {"s0": sum(per[0]) / 2, "s1": sum(per[1]) / 2})
    assert "| pos. RMSE IQM per training seed |" in md.splitlines()[4]
    head, *body = (tmp_path / "table.csv").read_text().splitlines()
    assert head.startswith("level,controller,members,episodes,terminated_count")
    assert len(body) == 3 and body[2].startswith("randomized,two,s0 s1,4,0,")
    assert (tmp_path / "profiles.png").stat().st_size > 10_000


def test_shipped_expands_per_level_and_a_shipped_policy_runs_on_two_seeds():
    plan = ev.plan(["paper", "shipped"], ["paper", "randomized"])
    for level in ("paper", "randomized"):
        names = [c.name for c in plan[level]]
        assert names == ["paper", "paper:tsk", "paper:none", "paper:oracle", "pd", "pd:kfri",
                         "pd:oracle", "geometric", "geometric:kfri", "tuned",
                         "residual-ppo", "gains-ppo"]
    assert [(c.law, c.estimator) for c in plan["paper"][4:9]] == [
        ("pd", "none"), ("pd", "kfri"), ("pd", "oracle"), ("geometric", "none"),
        ("geometric", "kfri")]
    # a name given explicitly keeps its place and its label; `shipped` adds the rest once
    plan = ev.plan(["residual-ppo", "paper", "shipped", "shipped"], ["randomized"])
    assert [c.name for c in plan["randomized"]][:3] == ["residual-ppo", "paper", "paper:tsk"]
    assert len(plan["randomized"]) == 12
    with pytest.raises(ValueError, match="labels repeat"):
        ev.plan(["paper", "paper"], ["randomized"])
    # the shipped residual policy on 2 test seeds: it runs, pairs and scores like the rest
    res = ev.parse_controllers("residual-ppo", "randomized")
    assert [c.member for c in res] == ["s0"]
    rows = ev.evaluate([ev.parse_controller("paper"), *res], [2000, 2001], ["randomized"],
                       progress=False, max_episode_steps=SHORT)
    assert [r["controller"] for r in rows] == ["paper"] * 2 + ["residual-ppo"] * 2
    assert all(r["terminated"] == 0 and math.isfinite(r["pos_rmse_cm"]) for r in rows)
    s = ev.summarize(rows, "paper")["scenarios"]["randomized"]["controllers"]["residual-ppo"]
    poi = s["protocol"]["poi_vs_reference"]["joint_rmse_rad"]
    paper = [r["joint_rmse_rad"] for r in rows[:2]]
    mine = [r["joint_rmse_rad"] for r in rows[2:]]
    assert poi["estimate"] == sum(m < p for m, p in zip(mine, paper, strict=True)) / 2


def test_the_hardware_levels_ship_their_own_baselines():
    from uam_gym import baselines

    for level in ("actuated", "realistic", "underactuated", "hard"):
        have = baselines.for_level(level)
        laws = {"actuated": {"tuned-pd"}, "realistic": {"tuned-pd", "tuned-geometric"},
                "underactuated": {"tuned-geometric"},
                "hard": {"tuned-pd", "tuned-geometric", "tuned-mpc"}}
        learned = {"realistic": {"residual-law-ppo", "direct-ppo"},
                   "underactuated": {"residual-law-ppo"}}
        assert set(have) == {"tuned", "residual-ppo", "gains-ppo", "sac-residual",
                             *laws[level], *learned.get(level, ())}, level
        for method in laws[level]:
            best = json.loads(have[method][0][1].read_text())
            assert (best["law"], best["scenario"]) == (method[len("tuned-"):], level)
            (c,) = ev.parse_controllers(method, level)
            assert (c.law, c.estimator, c.gains) == (best["law"], "none", best["best_params"])
        seeds = ["s0", "s16", "s32"] if level == "realistic" else ["s0"]
        for method in ("residual-ppo", "gains-ppo", "sac-residual"):
            assert [t for t, _ in have[method]] == seeds, (level, method)
        if "residual-law-ppo" in have:
            assert [t for t, _ in have["residual-law-ppo"]] == ["s0", "s16", "s32"]
        best = json.loads(have["tuned"][0][1].read_text())
        assert best["scenario"] == level and best["objective_kind"] == "absolute"
    # a realistic gain schedule acts on the gain range it was trained with, on 2 test seeds
    cs = ev.parse_controllers("gains-ppo", "realistic")
    assert [c.member for c in cs] == ["s0", "s16", "s32"]
    # (and the observation it was trained with: a record from before the actuation
    # observation names none of its keywords)
    assert cs[0].action_kwargs == {"gain_range": [[0.3, 1.25], [0.3, 1.25], [0.003, 3.0]],
                                   "action_history": 0, "attitude_matrix": False,
                                   "observe_actuation": False}
    rows = ev.evaluate([ev.parse_controller("paper"), cs[0]], [2000, 2001], ["realistic"],
                       progress=False, max_episode_steps=SHORT)
    assert [r["controller"] for r in rows] == ["paper"] * 2 + ["gains-ppo"] * 2
    assert all(0.0 < r["t_end"] <= 5.0 for r in rows)


def test_a_level_without_a_method_says_where_it_is_shipped(monkeypatch):
    from uam_gym import _core

    monkeypatch.setattr(_core, "PRESETS", [*_core.PRESETS, "moon"], raising=False)
    with pytest.raises(ValueError, match=r"no shipped 'residual-ppo' for level 'moon'.*"
                       r"shipped for paper, randomized, delayed, actuated, realistic, "
                       r"underactuated, hard: residual-ppo@LEVEL"):
        ev.parse_controllers("residual-ppo", "moon")
    # METHOD@LEVEL takes another level's baseline
    (c,) = ev.parse_controllers("residual-ppo@randomized", "moon")
    assert c.name == "residual-ppo@randomized" and c.member == "s0"
    (t,) = ev.parse_controllers("tuned@randomized:tsk", "moon")
    assert t.estimator == "tsk" and t.gains is not None


def test_level_baselines_are_found_by_their_files(tmp_path, monkeypatch):
    import importlib.resources
    import shutil

    from uam_gym import baselines

    pol = tmp_path / "data" / "levels" / "windy" / "residual-ppo"
    pol.mkdir(parents=True)
    for seed in (0, 1, 2):
        shutil.copy(baselines.path("residual-ppo"), pol / f"s{seed}.zip")
    (pol / "s0.json").write_text("{}")  # the training record: not a member
    tuned = tmp_path / "data" / "levels" / "windy" / "tuned"
    tuned.mkdir()
    shutil.copy(baselines.path("tuned"), tuned / "best.json")
    monkeypatch.setattr(importlib.resources, "files", lambda _pkg: tmp_path)
    found = baselines.for_level("windy")
    assert {m: [t for t, _ in v] for m, v in found.items()} == {
        "residual-ppo": ["s0", "s1", "s2"], "tuned": ["best"]}
    res = ev.parse_controllers("residual-ppo", "windy")
    assert [(c.name, c.member) for c in res] == [("residual-ppo", "s0"), ("residual-ppo", "s1"),
                                                 ("residual-ppo", "s2")]
    with pytest.raises(ValueError, match="3 training seeds"):
        ev.parse_controller("residual-ppo", "windy")
    assert baselines.for_level("nowhere") == {}


def test_the_table_command_on_every_level(tmp_path):
    from uam_gym import _core, cli

    out = tmp_path / "suite"
    rc = cli.main(["evaluate", "--controllers", "paper,shipped", "--seeds", "2000-2001",
                   "--scenarios", "all", "--max-episode-steps", "400", "--out", str(out),
                   "--no-progress"])
    assert rc == 0
    doc = json.loads((out / "table.json").read_text())
    assert doc["reference"] == "paper" and "--scenarios all" in doc["command"]
    levels = list(dict.fromkeys(r["level"] for r in doc["rows"]))
    assert levels == list(_core.PRESETS)
    for level in levels:
        names = [r["controller"] for r in doc["rows"] if r["level"] == level]
        assert names[:4] == list(controllers.REFERENCES)
        want = 1 if level == "paper" else 2
        assert {r["episodes"] for r in doc["rows"] if r["level"] == level} >= {want}
    md = (out / "table.md").read_text().splitlines()
    assert sum(ln.startswith("| `") for ln in md) == len(doc["rows"])
    assert (out / "profiles.png").is_file()


def test_actuation_figures_reach_the_rows():
    import copy

    from uam_gym import _core

    sc = json.loads(_core.default_scenario("paper"))
    ideal = _core.run_scenario(sc | {"sim": dict(sc["sim"], duration=0.2)})
    assert "rotor_power_proxy" not in ideal  # the ideal plant has no rotors
    hexa = copy.deepcopy(sc)
    hexa["actuation"]["model"] = "hexarotor"
    hexa["sim"]["duration"] = 0.2
    m = _core.run_scenario(hexa)
    # the allocation keeps every rotor in [0, thrust_max_n]; the RMS is below the peak
    assert 0.0 <= m["actuator_saturation_fraction"] <= 1.0
    assert 0.0 < m["rotor_thrust_rms"] <= m["rotor_thrust_peak"] <= hexa["actuation"][
        "thrust_max_n"] + 1e-9
    # sum_i f_i^1.5 over 6 rotors lies between 0 and 6 f_max^1.5
    assert 0.0 < m["rotor_power_proxy"] <= 6 * hexa["actuation"]["thrust_max_n"] ** 1.5 + 1e-9
    row = ev.episode_row(_metrics([1.0] * 8, [1.0] * 8, [1.0] * 8, conv=1.0) | {
        "actuator_saturation_fraction": 0.25, "rotor_power_proxy": 18.0}, t_a=3.0)
    assert (row["actuator_saturation_fraction"], row["rotor_power_proxy"]) == (0.25, 18.0)
    # a terminated episode keeps its saturated share (often why it ended), not its power
    row = ev.episode_row(_metrics([1.0] * 8, [1.0] * 8, [1.0] * 8, term="error_bound") | {
        "actuator_saturation_fraction": 0.9, "rotor_power_proxy": 18.0}, t_a=3.0)
    assert row["actuator_saturation_fraction"] == 0.9 and math.isnan(row["rotor_power_proxy"])
    assert math.isnan(ev.episode_row(_metrics([1.0] * 8, [1.0] * 8, [1.0] * 8), 3.0)[
        "rotor_power_proxy"])


def test_a_policy_is_evaluated_with_the_action_meaning_it_was_trained_with(tmp_path):
    # A shipped level policy's record (s<seed>.json) and a trainer's folder (train.json).
    rec = {"hyperparameters": {"env_kwargs": {
        "scenario": "realistic", "gain_range": [[0.3, 1.25], [0.3, 1.25], [0.003, 3.0]],
        "reward_weights": {"termination": 2000.0}}}}
    (tmp_path / "s0.json").write_text(json.dumps(rec))
    got = ev.training_action_kwargs(tmp_path / "s0.zip")
    # not the reward; the observation and authority of before the actuation observation
    assert got == {"gain_range": [[0.3, 1.25], [0.3, 1.25], [0.003, 3.0]],
                   "action_history": 0, "attitude_matrix": False, "observe_actuation": False,
                   "authority": list(uam_gym._core.DEFAULT_AUTHORITY)}
    run = tmp_path / "run"
    run.mkdir()
    (run / "train.json").write_text(json.dumps({"hyperparameters": {"env_kwargs": {
        "authority": [1.0] * 8}}}))
    assert ev.training_action_kwargs(run / "model.zip") == {
        "authority": [1.0] * 8, "action_history": 0, "attitude_matrix": False,
        "observe_actuation": False}
    assert ev.training_action_kwargs(tmp_path / "none" / "x.zip") == {}
    c = ev.Controller("g", "g", env_id=_config.GAINS_ID, action_kwargs=got)
    kw = c.env_kwargs("realistic")
    assert kw["gain_range"] == got["gain_range"] and kw["scenario"] == "realistic"
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(ValueError, match="not JSON"):
        ev.training_action_kwargs(tmp_path / "bad.zip")
