"""What a new user runs into, from the installed package: a scenario name that is no
preset, a setting the chosen vehicle does not use, shipped configs by name, the bench's and
every subcommand's bad arguments, the episode length of ``make_vec``, the training record,
the evaluation's progress, messages in the user's terms."""

from __future__ import annotations

import importlib
import json
import subprocess
import sys
import warnings

import gymnasium as gym
import pytest

import uam_gym
from uam_gym import ConfigError, _core, baselines, cli
from uam_gym._config import RESIDUAL_ID

# ---------------------------------------------------------------------------------------
# Scenario dicts


@pytest.mark.parametrize("name", ["Realistic", "xyz", 3])
def test_a_scenario_name_that_is_no_preset_is_refused_naming_the_presets(name):
    with pytest.raises(ConfigError) as err:
        gym.make(RESIDUAL_ID, scenario={"name": name})
    assert err.value.loc == ("scenario", "name")
    assert "allowed " + ", ".join(repr(p) for p in uam_gym._core.PRESETS) in str(err.value)


def test_a_scenario_dict_without_a_name_is_read_over_the_paper():
    env = gym.make(RESIDUAL_ID, scenario={"sim": {"duration": 1.0}})
    assert env.unwrapped.scenario()["name"] == "paper"
    assert _core.Scenario({"sim": {"duration": 1.0}}).name == "paper"


@pytest.mark.parametrize(("scenario", "field"), [
    ({"name": "underactuated", "actuation": {"tilt_deg": 10.0}}, "tilt_deg"),
    ({"actuation": {"thrust_max_n": 5.0}}, "thrust_max_n"),
    ({"name": "realistic", "actuation": {"tilt_limit_deg": 30.0}}, "tilt_limit_deg"),
])
def test_a_setting_the_vehicle_does_not_use_is_a_warning_naming_it(scenario, field):
    with pytest.warns(UserWarning, match=rf"scenario.actuation: {field} unused by model"):
        gym.make(RESIDUAL_ID, scenario=scenario)


@pytest.mark.parametrize("level", list(_core.PRESETS))
def test_a_presets_full_dict_warns_of_nothing(level):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym.make(RESIDUAL_ID, scenario=_core.Scenario(level).to_dict())
        gym.make(RESIDUAL_ID, scenario={"name": "underactuated",
                                        "actuation": {"thrust_max_n": 13.0}})


# ---------------------------------------------------------------------------------------
# Messages in the user's terms


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"agent_period": "x"}, "agent_period: got str: allowed a number"),
    ({"estimator": 3}, "estimator.kind: got int: allowed a name"),
    ({"post_ta": ["x"]}, "controller.post_ta: got list: allowed a name"),
    ({"scenario": {"actuation": {"model": 3}}}, "actuation.model: got int: allowed a name"),
    ({"scenario": {"name": "underactuated", "actuation": {"thrust_max_n": 1.4}}},
     "needs 5.39 N per rotor"),
])
def test_errors_say_what_was_given_and_what_is_allowed(kwargs, message):
    with pytest.raises(ConfigError) as err:
        gym.make(RESIDUAL_ID, **kwargs)
    text = str(err.value)
    assert message in text
    for leak in ("TypeError", "must be real number", "for enum", "00000000"):
        assert leak not in text


def test_a_missing_scenario_file_is_named_without_the_os_error_code(tmp_path):
    missing = tmp_path / "none.toml"
    with pytest.raises(FileNotFoundError) as err:
        _core.reproduce(str(tmp_path / "out"), scenario=str(missing))
    assert str(err.value) == f"{missing}: no such file or directory"


# ---------------------------------------------------------------------------------------
# The command line


def _run(*args: str, module: str = "uam_gym.cli") -> subprocess.CompletedProcess:
    code = ("import sys\nfrom uam_gym.cli import main\nsys.exit(main())"
            if module == "uam_gym.cli" else None)
    cmd = [sys.executable, "-c", code, *args] if code else [sys.executable, "-m", module, *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, check=False)


@pytest.mark.parametrize(("args", "message"), [
    (["bench", "--sizes", "0"], "uam-gym bench: error: argument --sizes: N = 0 is out of range"),
    (["bench", "--sizes", "-1"], "argument --sizes: N = -1 is out of range: allowed >= 1"),
    (["bench", "--sizes", "1,x"], "is not a list of integers"),
    (["bench", "--repeat", "0"], "--repeat: 0 is out of range"),
    (["bench", "--scenario", "moon"], "invalid choice: 'moon'"),
    (["bench-render", "--frames", "0"], "uam-gym bench-render: error: argument --frames"),
    (["bench-ray", "--chunk-size", "0"], "uam-gym bench-ray: error: argument --chunk-size"),
    (["reproduce", "--estimators", "kfri,magic"], "unknown estimator 'magic'"),
    (["reproduce", "--scenario", "none.toml", "--out", "unused"],
     "none.toml: no such file or directory"),
])
def test_a_bad_argument_of_any_subcommand_is_one_line_and_exit_2(args, message, tmp_path):
    proc = subprocess.run([sys.executable, "-c", "import sys\nfrom uam_gym.cli import main\n"
                           "sys.exit(main())", *args], capture_output=True, text=True,
                          timeout=300, check=False, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert message in lines[0]
    assert not (tmp_path / "unused").exists()


def test_python_m_bench_is_the_bench_subcommand_under_its_own_name():
    proc = _run("--sizes", "0", module="uam_gym.bench")
    assert proc.returncode == 2
    assert proc.stderr.startswith("python -m uam_gym.bench: error: argument --sizes")
    proc = _run("--help", module="uam_gym.bench")
    assert proc.returncode == 0 and proc.stdout.startswith("usage: python -m uam_gym.bench")
    assert "(default: 1,64,1024)" in " ".join(proc.stdout.split())


def test_every_subcommands_help_shows_its_defaults_and_name(capsys):
    for command in ("reproduce", "train", "evaluate", "tune", "bench", "bench-render",
                    "bench-ray"):
        with pytest.raises(SystemExit) as exc:
            cli.main([command, "--help"])
        assert exc.value.code == 0
        out = capsys.readouterr().out
        assert out.startswith(f"usage: uam-gym {command}")
        assert "(default:" in out


@pytest.mark.parametrize("name", ["ppo-suite", "ppo-suite-config", "sac", "td3-config"])
def test_a_shipped_config_is_taken_by_name(name):
    path = baselines.config_file(name)
    assert path.is_file() and path.suffix == ".yml"


def test_a_config_by_name_or_path_that_does_not_exist_names_the_shipped_ones(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"'moon' not found: allowed a YAML file or a "
                       r"shipped config \(ppo, sac, td3, ppo-suite, sac-suite"):
        baselines.config_file("moon")
    own = tmp_path / "mine.yml"
    own.write_text("{}")
    assert baselines.config_file(own) == own


def test_train_plans_with_a_shipped_config_by_name():
    from uam_gym.training import train

    p = train.plan("residual", "ppo", config="ppo-suite")
    assert p.config == baselines.path("ppo-suite-config")


@pytest.mark.parametrize("module", ["ppo", "sac", "td3", "ppo_suite", "sac_suite"])
def test_rl_zoo3_reads_each_shipped_config_as_a_package(module):
    # rl-zoo3's --conf-file with a module name: importlib.import_module(name).hyperparams
    import yaml

    hp = importlib.import_module(f"uam_gym.training.zoo.{module}").hyperparams
    shipped = baselines.config_file(module.replace("_", "-"))
    assert hp == yaml.safe_load(shipped.read_text()) and RESIDUAL_ID in hp


# ---------------------------------------------------------------------------------------
# Episode length, training record, progress


def test_make_vec_has_its_episode_length_in_the_spec():
    venv = gym.make_vec(RESIDUAL_ID, 2, vectorization_mode="vector_entry_point")
    assert venv.spec.max_episode_steps == _core.EPISODE_STEPS
    venv = gym.make_vec(RESIDUAL_ID, 2, vectorization_mode="vector_entry_point",
                        max_episode_steps=300)
    assert venv.spec.max_episode_steps == 300


def test_the_training_record_has_the_runs_own_n_timesteps(tmp_path):
    pytest.importorskip("stable_baselines3")
    cfg = tmp_path / "ppo.yml"
    cfg.write_text(f"{RESIDUAL_ID}:\n  n_envs: 2\n  n_timesteps: 3000000\n  policy: MlpPolicy\n"
                   "  n_steps: 32\n  batch_size: 64\n  n_epochs: 1\n")
    out = tmp_path / "run"
    assert cli.main(["train", "--env", "residual", "--config", str(cfg), "--timesteps", "64",
                     "--out", str(out), "--no-progress"]) == 0
    info = json.loads((out / "train.json").read_text())
    assert info["hyperparameters"]["n_timesteps"] == 64
    assert info["hyperparameters"]["n_envs"] == 2


def test_the_evaluation_progress_bar_ends_at_its_total(monkeypatch):
    import tqdm.auto

    from uam_gym import evaluation

    bars = []

    class Bar(tqdm.auto.tqdm):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs, disable=True)
            self.done = 0
            bars.append(self)

        def update(self, n=1):
            self.done += n

    monkeypatch.setattr(tqdm.auto, "tqdm", Bar)
    # The estimator-free controller terminates early on the hard level: its episodes
    # step less than the bar's share of them.
    cs = [evaluation.parse_controller("paper"), evaluation.parse_controller("paper:none")]
    evaluation.evaluate(cs, [0, 1], ["hard"], progress=True, max_episode_steps=450)
    assert bars and bars[0].done == bars[0].total == 2 * 2 * 450


def test_the_package_names_its_rooms():
    assert uam_gym.ENV_IDS == tuple(uam_gym._config.ENV_MODES)
    assert set(uam_gym._config.ENV_MODES.values()) == set(_core.ACTION_MODES)
    assert uam_gym._config.STATES == tuple(_core.STATE_NAMES)
