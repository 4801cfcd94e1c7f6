"""The shipped baselines are package data, reachable by name."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import pytest

import uam_gym
from uam_gym import _config, baselines
from uam_gym.evaluation import controllers as ev

PACKAGE = Path(uam_gym.__file__).resolve().parent


def test_every_shipped_name_is_a_file_inside_the_package():
    files = baselines.shipped()
    assert set(files) == {"tuned", "residual-ppo", "gains-ppo", "ppo-config", "sac-config",
                          "td3-config", "rllib-ppo-config", "ppo-suite-config",
                          "sac-suite-config", "ppo-law-config"}
    for name, path in files.items():
        assert path.is_file(), name
        assert path.resolve().is_relative_to(PACKAGE / "data"), path
    assert baselines.config("sac") == files["sac-config"]
    assert set(baselines.CONTROLLERS) <= set(files)


def test_an_unknown_name_lists_the_allowed_ones():
    with pytest.raises(KeyError, match="allowed tuned, residual-ppo"):
        baselines.path("best")


def test_the_shipped_files_are_what_their_names_say():
    best = json.loads(baselines.path("tuned").read_text())
    assert set(best["best_params"]) == set(ev.TUNED_KEYS)
    for name in ("residual-ppo", "gains-ppo"):
        with zipfile.ZipFile(baselines.path(name)) as z:
            assert "policy.pth" in z.namelist()
        assert ev.sb3_algorithm(baselines.path(name)) == "ppo"


def test_the_default_training_configs_are_the_shipped_ones():
    from uam_gym.training import train

    for algo in train.ALGOS:
        assert train.default_config(algo) == baselines.config(algo)
        # The direct id has no shipped training configuration yet (its search is still to
        # be run); `train --env direct` says so (test below).
        for env, env_id in _config.MODE_IDS.items():
            if env == "direct":
                with pytest.raises(ValueError, match="no entry for uam_gym/UAMDirect-v0"):
                    train.read_config(baselines.config(algo), env_id)
                continue
            hp = train.read_config(baselines.config(algo), env_id)
            assert hp["env_kwargs"]["scenario"] == "randomized"
            p = train.plan(env, algo)
            assert p.config == baselines.config(algo)
            assert p.timesteps == int(float(hp["n_timesteps"])) and not p.warnings
