"""Smoke tests of the ``uam-gym`` command with tiny budgets."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import uam_gym
from uam_gym import _config, cli
from uam_gym.evaluation import figures


def _synthetic_trace(path, n=50, rules_from=25):
    t = np.linspace(0.0, 4.9, n)
    cols = ["t"]
    data = [t]
    for group in ("xi", "xi_d", "d", "d_hat", "tau"):
        for k, s in enumerate(_config.STATES):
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
        assert set(m["steady_state_rmse"]) == set(_config.STATES)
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


TINY = {
    "ppo": "n_envs: 2\n  n_timesteps: 256\n  policy: MlpPolicy\n  n_steps: 64\n  batch_size: 64\n"
           "  n_epochs: 1\n  vec_env_wrapper:\n    - uam_gym.training.train.SteadyStateReward:\n"
           "        transient_weight: 0.05\n"
           "  normalize: \"dict(norm_obs=False, norm_reward=True)\"\n"
           "  policy_kwargs: \"dict(net_arch=[16], activation_fn=nn.Tanh)\"\n",
    "sac": "n_envs: 2\n  n_timesteps: 200\n  policy: MlpPolicy\n  learning_starts: 50\n"
           "  batch_size: 32\n  train_freq: [4, step]\n  policy_kwargs: \"dict(net_arch=[16])\"\n",
    "td3": "n_envs: 2\n  n_timesteps: 200\n  policy: MlpPolicy\n  learning_starts: 50\n"
           "  batch_size: 32\n  noise_type: normal\n  noise_std: 0.1\n"
           "  policy_kwargs: \"dict(net_arch=[16])\"\n",
}


@pytest.mark.parametrize(("algo", "env"), [("ppo", "residual"), ("sac", "gains"),
                                           ("td3", "residual")])
def test_train_a_few_hundred_steps(tmp_path, algo, env):
    from uam_gym.evaluation.controllers import load_sb3

    env_id = {"residual": "uam_gym/UAMResidual-v0", "gains": "uam_gym/UAMGains-v0"}[env]
    cfg = tmp_path / f"{algo}.yml"
    cfg.write_text(f"{env_id}:\n  {TINY[algo]}")
    out = tmp_path / "run"
    rc = cli.main(["train", "--env", env, "--algo", algo, "--seed", "3", "--config", str(cfg),
                   "--checkpoint-freq", "128", "--out", str(out), "--no-progress"])
    assert rc == 0
    info = json.loads((out / "train.json").read_text())
    assert info["seed"] == 3 and info["algo"] == algo and info["timesteps"] >= 200
    assert any((out / "checkpoints").glob("*.zip"))
    assert any((out / "tb").rglob("events.out.tfevents.*"))
    model = load_sb3(out / "model.zip")  # algorithm detected from the zip
    assert type(model).__name__ == algo.upper()
    act, _ = model.predict(np.zeros(36, np.float32), deterministic=True)
    assert act.shape == ((8,) if env == "residual" else (3,))


def test_train_on_a_level_replaces_the_configs_scenario(tmp_path, monkeypatch):
    from uam_gym import sb3

    cfg = tmp_path / "ppo.yml"
    cfg.write_text(f"uam_gym/UAMResidual-v0:\n  {TINY['ppo']}  env_kwargs:\n"
                   "    scenario: randomized\n")
    made = []
    real = sb3.UAMSB3VecEnv.__init__

    def spy(self, *args, **kwargs):
        made.append(kwargs.get("scenario"))
        real(self, *args, **kwargs)

    monkeypatch.setattr(sb3.UAMSB3VecEnv, "__init__", spy)
    out = tmp_path / "run"
    assert cli.main(["train", "--env", "residual", "--scenario", "realistic", "--config",
                     str(cfg), "--out", str(out), "--no-progress"]) == 0
    assert made == ["realistic"]
    info = json.loads((out / "train.json").read_text())
    assert info["hyperparameters"]["env_kwargs"]["scenario"] == "realistic"
    assert "--scenario realistic" in info["command"]
    with pytest.raises(SystemExit) as e:
        cli.main(["train", "--env", "residual", "--scenario", "moon"])
    assert e.value.code == 2


def test_train_curriculum_runs_each_stage_in_order_on_the_last_levels_interface(
        tmp_path, monkeypatch):
    from uam_gym import _core, sb3

    cfg = tmp_path / "ppo.yml"
    cfg.write_text(f"uam_gym/UAMResidual-v0:\n  {TINY['ppo']}")
    made = []
    real = sb3.UAMSB3VecEnv.__init__

    def spy(self, *args, **kwargs):
        real(self, *args, **kwargs)
        made.append((kwargs["scenario"], self.num_envs, self.interface()))

    monkeypatch.setattr(sb3.UAMSB3VecEnv, "__init__", spy)
    out = tmp_path / "run"
    assert cli.main(["train", "--env", "residual", "--scenario", "realistic", "--curriculum",
                     "randomized:128,actuated:1.28e2", "--timesteps", "128", "--config",
                     str(cfg), "--out", str(out), "--no-progress"]) == 0
    # The last level probed for its interface, then one vector env per stage in order.
    assert [(m[0], m[1]) for m in made] == [("realistic", 1), ("randomized", 2),
                                            ("actuated", 2), ("realistic", 2)]
    want = made[0][2]
    assert want["authority"] == list(_core.LEVEL_AUTHORITY["realistic"])
    for _, _, i in made[1:]:
        # randomized would default to its own authority, its 36-entry observation and the
        # ideal plant's reward; every stage has realistic's
        assert i["authority"] == want["authority"]
        assert i["reward_weights"] == want["reward_weights"] == _core.HARDWARE_REWARD_WEIGHTS
        assert i["obs_layout"] == want["obs_layout"]
    info = json.loads((out / "train.json").read_text())
    assert info["curriculum"] == [{"scenario": "randomized", "timesteps": 128},
                                  {"scenario": "actuated", "timesteps": 128}]
    assert 384 <= info["timesteps"] < 384 + 3 * 128  # each stage whole rollouts of 2 x 64
    assert info["hyperparameters"]["env_kwargs"]["scenario"] == "realistic"


def test_train_curriculum_refuses_a_bad_stage():
    from uam_gym.training import train

    for text, match in (("moon:10", "LEVEL:STEPS"), ("actuated", "LEVEL:STEPS"),
                        ("actuated:0", "whole number"), ("actuated:1.5", "whole number"),
                        ("actuated:x", "whole number")):
        with pytest.raises(ValueError, match=match):
            train.parse_curriculum(text)
    # A quadrotor's direct action has six components, the hexarotor's eight.
    with pytest.raises(ValueError, match=r"stage 'underactuated'.*action"):
        train.plan("direct", "ppo", 10, config="ppo-law", scenario="realistic",
                   curriculum="underactuated:10")


def test_train_refuses_observation_normalisation(tmp_path, capsys):
    cfg = tmp_path / "ppo.yml"
    cfg.write_text("uam_gym/UAMResidual-v0:\n  n_envs: 1\n  n_timesteps: 64\n  normalize: true\n")
    rc = cli.main(["train", "--env", "residual", "--config", str(cfg), "--out", str(tmp_path),
                   "--no-progress"])
    assert rc == 2
    assert "norm_obs must be False" in capsys.readouterr().err


def test_rl_zoo3_trains_from_the_shipped_config(tmp_path):
    from uam_gym import baselines

    conf = baselines.config("ppo")
    proc = subprocess.run(
        [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env",
         "uam_gym/UAMResidual-v0", "--gym-packages", "uam_gym", "--conf-file", str(conf),
         "-n", "128", "--hyperparams", "n_envs:2", "n_steps:64", "batch_size:64",
         "--eval-freq", "-1", "--log-folder", str(tmp_path), "--seed", "0"],
        capture_output=True, text=True, timeout=300, check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert list(tmp_path.rglob("uam_gym-UAMResidual-v0.zip"))
    # ... and rl-zoo3's enjoy replays it (with the run's saved config and VecNormalize)
    proc = _enjoy(tmp_path, "1")
    assert proc.returncode == 0, proc.stderr[-3000:]


def _enjoy(folder, exp_id: str, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "rl_zoo3.enjoy", "--algo", "ppo", "--env",
         "uam_gym/UAMResidual-v0", "--gym-packages", "uam_gym", "-f", str(folder),
         "--exp-id", exp_id, "-n", "10", "--no-render", "--deterministic", "--seed", "0",
         *extra],
        capture_output=True, text=True, timeout=300, check=False,
    )


def test_rl_zoo3_enjoys_a_shipped_policy(tmp_path):
    import shutil

    from uam_gym import baselines

    # rl-zoo3's layout for --exp-id -1: FOLDER/ALGO/ENV.zip
    (tmp_path / "ppo").mkdir()
    shutil.copy(baselines.path("residual-ppo"), tmp_path / "ppo" / "uam_gym-UAMResidual-v0.zip")
    proc = _enjoy(tmp_path, "-1", "--env-kwargs", "scenario:'randomized'")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "uam_gym-UAMResidual-v0.zip" in proc.stdout


def test_bench_passes_its_arguments_through(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["bench", "--help"])
    assert exc.value.code == 0
    assert "uam_gym.bench" in capsys.readouterr().out


# ---------------------------------------------------------------------------------------
# What a user can get wrong: one line on stderr, exit code 2, before any work


def _cli(args, tmp_path, missing=()):
    """``uam-gym ARGS`` in a subprocess; ``missing`` modules fail to import (a missing extra)."""
    code = ("import sys\n"
            f"for m in {list(missing)!r}:\n    sys.modules[m] = None\n"
            "from uam_gym.cli import main\nsys.exit(main())")
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                          timeout=300, check=False, cwd=tmp_path)


def _notes(tmp_path):
    p = tmp_path / "notes.zip"
    p.write_text("not a zip")
    return p


USER_ERRORS = [
    # (arguments, modules that fail to import, what the one line says)
    (["train", "--env", "residual", "--algo", "dqn"], (), "invalid choice: 'dqn'"),
    (["train", "--env", "moon"], (), "invalid choice: 'moon'"),
    (["evaluate", "--controllers", "dqn:policy.zip"], (), "unknown algorithm 'dqn'"),
    (["evaluate", "--controllers", "paper,missing.zip"], (), "'missing.zip' not found"),
    (["evaluate", "--controllers", "NOTES"], (), "is not a zip"),
    (["evaluate", "--controllers", "paper,pid"], (), "unknown controller 'pid'"),
    (["evaluate", "--controllers", ","], (), "no controller in ','"),
    (["evaluate", "--controllers", "paper", "--reference", "mine"], (),
     "--reference 'mine' is not among the controllers"),
    (["evaluate", "--controllers", "paper", "--scenarios", "paper,moon"], (),
     "unknown scenario 'moon': allowed paper, randomized"),
    (["evaluate", "--controllers", "paper", "--seeds", "x"], (), "not a seed list"),
    (["evaluate", "--controllers", "paper,residual-ppo"], ("stable_baselines3",),
     "needs the rl extra (pip install 'uam-gym[rl]')"),
    (["evaluate", "--controllers", "tuned:missing.json"], (), "'missing.json' not found"),
    (["evaluate", "--controllers", "paper", "--scenarios", "realistic", "--max-episode-steps",
      "100", "--out", "unused"], (),
     "max_episode_steps = 100 (1 s) ends before t_a = 3 s of 'realistic': no steady state "
     "to score; allowed > 300"),
    (["train", "--env", "residual"], ("stable_baselines3",), "needs the rl extra"),
    (["train", "--env", "gains"], ("torch",), "needs the rl extra"),
    (["tune", "--trials", "1"], ("optuna",), "needs the rl extra"),
    (["train", "--env", "residual", "--timesteps", "0"], (),
     "--timesteps: 0 is out of range: allowed >= 1"),
    (["train", "--env", "residual", "--timesteps", "-5"], (),
     "--timesteps: -5 is out of range: allowed >= 1"),
    (["train", "--env", "residual", "--timesteps", "1e3"], (), "'1e3' is not an integer"),
    (["train", "--env", "residual", "--config", "missing.yml"], (), "'missing.yml' not found"),
    (["tune", "--trials", "0"], (), "--trials: 0 is out of range"),
    (["tune", "--scenario", "moon"], (), "invalid choice: 'moon'"),
    (["frobnicate"], (), "invalid choice: 'frobnicate'"),
]


@pytest.mark.parametrize(("args", "missing", "message"), USER_ERRORS,
                         ids=[" ".join(a) + (f" [no {m[0]}]" if m else "")
                              for a, m, _ in USER_ERRORS])
def test_a_user_error_is_one_line_and_exit_code_2(tmp_path, args, missing, message):
    args = [str(_notes(tmp_path)) if a == "NOTES" else a for a in args]
    out = tmp_path / "out"
    proc = _cli([*args, "--out", str(out)] if args[0] != "frobnicate" else args, tmp_path,
                missing)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("uam-gym")
    assert message in lines[0]
    assert proc.stdout == ""
    assert not out.exists()  # found before any work


def test_help_shows_the_defaults(tmp_path):
    for cmd, want in (("evaluate", ["(default: 2000-2099)", "(default: paper,randomized)",
                                    "(default: out/evaluate)"]),
                      ("train", ["(default: ppo)", "(default: 100000)", "(default: runs/train)"]),
                      ("tune", ["(default: 60)", "(default: 100-119)", "(default: kfri)"])):
        proc = _cli([cmd, "--help"], tmp_path)
        assert proc.returncode == 0
        text = " ".join(proc.stdout.split())  # argparse wraps lines
        for w in want:
            assert w in text, (cmd, w)


def test_version_is_the_package_and_core_version(tmp_path):
    from uam_gym import _core

    proc = _cli(["--version"], tmp_path)
    assert proc.returncode == 0
    pyproject = Path(__file__).resolve().parent.parent / "pyproject.toml"
    if pyproject.is_file():  # a source tree: the version it declares
        declared = re.search(r'^version = "([^"]+)"', pyproject.read_text(), re.M).group(1)
        assert uam_gym.__version__ == declared
    assert proc.stdout.strip() == f"uam-gym {uam_gym.__version__} (core {_core.__version__})"


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_off_policy_budget_below_learning_starts_warns(tmp_path, algo, capsys):
    env_id = "uam_gym/UAMResidual-v0"
    cfg = tmp_path / f"{algo}.yml"
    cfg.write_text(f"{env_id}:\n  {TINY[algo]}")  # learning_starts: 50
    rc = cli.main(["train", "--env", "residual", "--algo", algo, "--timesteps", "40",
                   "--config", str(cfg), "--out", str(tmp_path / "run"), "--no-progress"])
    assert rc == 0
    err = capsys.readouterr().err
    assert f"uam-gym train: warning: 40 timesteps <= learning_starts = 50: {algo.upper()}" in err
    rc = cli.main(["train", "--env", "residual", "--algo", algo, "--timesteps", "80",
                   "--config", str(cfg), "--out", str(tmp_path / "run2"), "--no-progress"])
    assert rc == 0
    assert "warning" not in capsys.readouterr().err


def test_evaluate_resolves_the_shipped_names(tmp_path):
    out = tmp_path / "ev"
    rc = cli.main(["evaluate", "--controllers", "paper,tuned,residual-ppo,gains-ppo", "--seeds",
                   "2000", "--scenarios", "randomized", "--out", str(out), "--no-progress",
                   "--no-figure"])
    assert rc == 0
    rows = json.loads((out / "episodes.json").read_text())
    assert [r["controller"] for r in rows] == ["paper", "tuned", "residual-ppo", "gains-ppo"]
    pos = {r["controller"]: r["pos_rmse_cm"] for r in rows}
    # the shipped baselines are what README's table says: all better than the paper's gains,
    # the tuned analytic controller best, the residual policy ahead of the bounded gain schedule
    assert pos["tuned"] < pos["residual-ppo"] < pos["gains-ppo"] < pos["paper"]


def test_the_training_record_holds_its_learning_curve(tmp_path):
    from uam_gym.evaluation.figures import fig_training_curves

    cfg = tmp_path / "ppo.yml"
    # 1 s episodes on `paper` (the agent period 0.01 s): 100 steps each, 2 x 64 per rollout
    cfg.write_text(f"uam_gym/UAMResidual-v0:\n  {TINY['ppo']}  env_kwargs:\n"
                   "    scenario: {name: paper, sim: {duration: 1.0}}\n")
    out = tmp_path / "run"
    assert cli.main(["train", "--env", "residual", "--config", str(cfg), "--timesteps", "640",
                     "--out", str(out), "--no-progress"]) == 0
    c = json.loads((out / "train.json").read_text())["curve"]
    assert c["steps"] == sorted(c["steps"]) and c["steps"][-1] == 640
    assert len(c["steps"]) == len(c["ep_len_mean"]) == len(c["ep_rew_mean"]) >= 3
    # the paper's law never terminates there: every episode is the whole second
    assert all(v == 100.0 for v in c["ep_len_mean"])
    rec = json.loads((out / "train.json").read_text())
    png = fig_training_curves({"a": rec, "b": {**rec, "curriculum": [
        {"scenario": "paper", "timesteps": 128}]}}, tmp_path / "curves.png")
    assert png.stat().st_size > 10_000
