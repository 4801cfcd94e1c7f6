"""``uam-gym train``: Stable-Baselines3 on the Rust-batched SB3 ``VecEnv``.

Hyperparameters live in rl-zoo3's YAML format, one file per algorithm shipped with the package
(``uam_gym/data/configs/ALGO.yml``, ``uam_gym.baselines.config(algo)``) with one entry per
environment id, so the same file drives both this trainer (``--config ppo``, by name or by
path) and ``python -m rl_zoo3.train --algo ppo --env uam_gym/UAMResidual-v0 --gym-packages
uam_gym --conf-file uam_gym.training.zoo.ppo`` (:mod:`uam_gym.training.zoo`). Keys understood
here, as rl-zoo3 reads them: ``n_envs``, ``n_timesteps``, ``policy``, ``policy_kwargs`` (a
Python expression string with ``nn`` = ``torch.nn``), ``env_kwargs``, ``vec_env_wrapper``,
``normalize``, ``noise_type`` / ``noise_std``, ``train_freq`` (list → tuple), ``lin_<x>``
linear schedules; everything else goes to the algorithm's constructor.

Observation normalisation lives in the environment (symlog features), so a saved zip is used
as is: ``PPO.load(path).predict(obs)`` on the raw observations of ``gym.make(id)``. A config's
``normalize`` may only normalise *rewards* (``norm_obs`` must be false): that shapes training
and leaves the policy's inputs alone.
"""

from __future__ import annotations

import json
import platform
import sys
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from stable_baselines3.common.vec_env import VecEnvWrapper

from uam_gym import _config, _core, baselines
from uam_gym._config import ALGOS, MODE_IDS

TIME_TO_GO: int = _core.OBS_LAYOUT["time_to_go"][0]
"""Index of the time-to-go feature ``clip((t_a - t) / (t_a - t_0), 0, 1)`` in the observation."""


class SteadyStateReward(VecEnvWrapper):
    """Training reward aligned with what the benchmark scores: the environment's reward,
    weighted by ``transient_weight`` while ``t < t_a`` and in full after; a termination keeps
    its full penalty whenever it happens.

    Why: before ``t_a`` the arbitrary-time law drives errors of up to 1 rad to zero, and those
    ~300 steps carry most of an episode's squared error (an episode's return is about -650 for
    the paper's controller, nearly all before ``t_a``), while the benchmark judges the
    steady state ``[t_a, T]``. Only the training reward changes; the policy sees the same
    observations as anywhere else. Usable from rl-zoo3 as
    ``vec_env_wrapper: [{uam_gym.training.train.SteadyStateReward: {transient_weight: 0.05}}]``.
    """

    def __init__(self, venv, transient_weight: float = 0.05) -> None:
        super().__init__(venv)
        self.transient_weight = float(transient_weight)

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        obs, reward, dones, infos = self.venv.step_wait()
        reward = np.asarray(reward, dtype=np.float64).copy()
        for k in range(len(reward)):
            o = infos[k].get("terminal_observation", obs[k]) if dones[k] else obs[k]
            terminated = bool(dones[k]) and not infos[k].get("TimeLimit.truncated", False)
            if o[TIME_TO_GO] > 0.0 and not terminated:
                reward[k] *= self.transient_weight
        return obs, reward.astype(np.float32), dones, infos


def _wrappers(spec: Any) -> list[tuple[Any, dict[str, Any]]]:
    """rl-zoo3's ``env_wrapper`` / ``vec_env_wrapper`` syntax: a dotted name, a one-key dict
    ``{name: kwargs}``, or a list of those."""
    import importlib

    if spec is None:
        return []
    out = []
    for item in spec if isinstance(spec, list) else [spec]:
        name, kwargs = (next(iter(item.items())) if isinstance(item, Mapping) else (item, {}))
        module, _, cls = str(name).rpartition(".")
        out.append((getattr(importlib.import_module(module), cls), dict(kwargs or {})))
    return out


SB3_LEARNING_STARTS = 100
"""SB3's default ``learning_starts`` of SAC and TD3."""


def resolved_kwargs(venv: Any) -> dict[str, Any]:
    """The observation keywords and (residual) authority a ``UAMSB3VecEnv`` resolved from
    its level."""
    layout = venv.interface()["obs_layout"]
    hist = layout.get("action_history")
    out: dict[str, Any] = {
        "observe_actuation": "rotor_thrust" in layout,
        "action_history": 0 if hist is None else (hist[1] - hist[0]) // venv.action_space.shape[0],
        "attitude_matrix": "attitude_matrix" in layout,
    }
    if _config.ENV_MODES[venv.env_id] == "residual":
        out["authority"] = list(venv.interface()["authority"])
    return out


def default_config(algo: str) -> Path:
    """The shipped rl-zoo3 YAML of ``algo`` (package data)."""
    return baselines.config(algo)


def read_config(path: str | Path, env_id: str) -> dict[str, Any]:
    """The hyperparameters of ``env_id`` in an rl-zoo3 YAML file (or its ``default`` entry)."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"config file {str(path)!r} not found")
    try:
        data = yaml.safe_load(p.read_text())
    except (UnicodeDecodeError, yaml.YAMLError) as e:
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ValueError(f"{path}: not YAML ({first})") from None
    if not isinstance(data, Mapping):
        raise ValueError(f"{path}: not a mapping of env ids to hyperparameters")
    if env_id in data:
        return dict(data[env_id])
    if "default" in data:
        return dict(data["default"])
    raise ValueError(f"{path}: no entry for {env_id} (and no 'default')")


def _linear(value: float):
    def schedule(progress_remaining: float) -> float:
        return progress_remaining * value

    return schedule


def _eval_expr(text: str) -> Any:
    from torch import nn

    # The same expression strings rl-zoo3 evaluates (it has torch.nn as nn in scope).
    return eval(text, {"__builtins__": {"dict": dict, "list": list}, "nn": nn, "dict": dict})


def model_kwargs(hp: Mapping[str, Any], n_actions: int) -> dict[str, Any]:
    """The algorithm's constructor keywords from rl-zoo3 hyperparameters."""
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

    skip = {"n_envs", "n_timesteps", "env_kwargs", "normalize", "noise_type", "noise_std",
            "policy", "env_wrapper", "vec_env_wrapper", "callback", "frame_stack"}
    out: dict[str, Any] = {}
    for k, v in hp.items():
        if k in skip:
            continue
        if isinstance(v, str) and v.startswith("lin_"):
            v = _linear(float(v[4:]))
        elif k == "policy_kwargs" and isinstance(v, str):
            v = _eval_expr(v)
        elif k == "train_freq" and isinstance(v, list):
            v = tuple(v)
        out[k] = v
    noise = hp.get("noise_type")
    if noise:
        std = float(hp["noise_std"]) * np.ones(n_actions)
        cls = NormalActionNoise if "normal" in noise else OrnsteinUhlenbeckActionNoise
        out["action_noise"] = cls(mean=np.zeros(n_actions), sigma=std)
    return out


def _normalize_kwargs(hp: Mapping[str, Any]) -> dict[str, Any] | None:
    norm = hp.get("normalize", False)
    if not norm:
        return None
    kw = _eval_expr(norm) if isinstance(norm, str) else {}
    kw = dict(kw) if isinstance(kw, Mapping) else {}
    if kw.get("norm_obs", True):
        raise ValueError(
            "normalize: norm_obs must be False (the environments normalise their observations; "
            "a shipped policy must act on raw observations)"
        )
    if "gamma" in hp:
        kw.setdefault("gamma", hp["gamma"])
    return kw


@dataclass
class Plan:
    """A checked training run: what :func:`run` will do, known before anything starts."""

    env_id: str
    algo: str
    config: Path
    hyperparameters: dict[str, Any]
    n_envs: int
    timesteps: int
    warnings: list[str] = field(default_factory=list)
    base: dict[str, Any] | None = None
    """The analytic law under the agent when not the config's: ``law``, and for a tuned
    file its ``gains`` and ``estimator`` (:func:`resolve_base`)."""
    curriculum: list[tuple[str, int]] = field(default_factory=list)
    """Stages trained before the level of ``hyperparameters["env_kwargs"]["scenario"]``:
    ``(level, agent steps)`` in order, the same model, reward normaliser and spaces
    (:func:`parse_curriculum`); ``timesteps`` is the last stage's."""
    pinned: dict[str, Any] = field(default_factory=dict)
    """With a curriculum: the last level's interface keywords resolved (authority,
    observation, reward weights), which every stage is built with."""


def plan(
    env: str,
    algo: str,
    timesteps: int | None = None,
    config: str | Path | None = None,
    n_envs: int | None = None,
    scenario: str | None = None,
    base: str | Path | None = None,
    curriculum: str | Sequence[tuple[str, int]] | None = None,
) -> Plan:
    """Checks a training run without starting it: the names, the config file and its entry,
    the budget. ``scenario`` replaces the entry's ``env_kwargs.scenario`` (the level trained
    on); ``base`` the law under the agent (:func:`resolve_base`); ``curriculum`` the levels
    trained on first (:func:`parse_curriculum`), whose spaces must be the last level's.
    Raises ``ValueError`` /
    ``FileNotFoundError`` naming what is wrong; returns the :class:`Plan` with its warnings
    (SAC/TD3 budgets that never leave ``learning_starts``)."""
    if env not in MODE_IDS:
        raise ValueError(f"--env {env!r}: allowed {', '.join(MODE_IDS)}")
    if algo not in ALGOS:
        raise ValueError(f"--algo {algo!r}: allowed {', '.join(ALGOS)}")
    env_id = MODE_IDS[env]
    cfg_path = baselines.config_file(config) if config is not None else default_config(algo)
    hp = read_config(cfg_path, env_id)
    if scenario is not None:
        if scenario not in _core.PRESETS:
            raise ValueError(f"scenario {scenario!r}: allowed {', '.join(_core.PRESETS)}")
        hp["env_kwargs"] = {**dict(hp.get("env_kwargs") or {}), "scenario": scenario}
    n = int(n_envs if n_envs is not None else hp.get("n_envs", 1))
    if n < 1:
        raise ValueError(f"n_envs = {n}: allowed >= 1")
    if timesteps is None and "n_timesteps" not in hp:
        raise ValueError(f"{cfg_path}: no n_timesteps for {env_id} (give --timesteps)")
    steps = int(timesteps if timesteps is not None else float(hp["n_timesteps"]))
    if steps < 1:
        raise ValueError(f"timesteps = {steps}: allowed >= 1")
    _normalize_kwargs(hp)  # refuses observation normalisation before any work
    for key in ("policy_kwargs",):
        if isinstance(hp.get(key), str):
            try:
                _eval_expr(hp[key])
            except Exception as e:
                raise ValueError(f"{cfg_path}: {key} {hp[key]!r} does not evaluate: "
                                 f"{type(e).__name__}: {e}") from None
    notes = []
    if algo in ("sac", "td3"):
        starts = int(hp.get("learning_starts", SB3_LEARNING_STARTS))
        if steps <= starts:
            notes.append(f"{steps} timesteps <= learning_starts = {starts}: {algo.upper()} "
                         "only collects random actions and never updates its networks")
    under = None
    if base is not None:
        if env == "direct":
            raise ValueError("--base: the direct env has no law under the agent")
        under = resolve_base(base)
        kw = {**dict(hp.get("env_kwargs") or {}), "controller": under["law"]}
        if "estimator" in under:
            kw["estimator"] = under["estimator"]
        hp["env_kwargs"] = kw
    stages = parse_curriculum(curriculum) if isinstance(curriculum, str) else list(
        curriculum or [])
    pinned = (_check_stage_spaces(env_id, dict(hp.get("env_kwargs") or {}), under, stages)
              if stages else {})
    return Plan(env_id, algo, cfg_path, hp, n, steps, notes, under, stages, pinned)


def parse_curriculum(text: str) -> list[tuple[str, int]]:
    """``LEVEL:STEPS[,LEVEL:STEPS...]`` (``actuated:1000000``; ``1e6`` is read too): the
    stages trained, in order, before the run's own level."""
    stages = []
    for item in text.split(","):
        level, sep, n = item.strip().partition(":")
        if not sep or level not in _core.PRESETS:
            raise ValueError(f"--curriculum {item.strip()!r}: expected LEVEL:STEPS with LEVEL "
                             f"one of {', '.join(_core.PRESETS)}")
        try:
            steps = float(n)
        except ValueError:
            steps = float("nan")
        if not (steps >= 1 and steps == int(steps)):
            raise ValueError(f"--curriculum {item.strip()!r}: STEPS {n!r} is not a whole "
                             "number >= 1")
        stages.append((level, int(steps)))
    return stages


def _stage_kwargs(env_kw: Mapping[str, Any], base: Mapping[str, Any] | None,
                  level: Any) -> dict[str, Any]:
    """The env keywords of one stage: the run's, on ``level`` (a level's name or a scenario;
    a tuned base's gains go onto the named level)."""
    kw = dict(env_kw, scenario=level)
    if base is not None and "gains" in base:
        from uam_gym.evaluation.controllers import tuned_scenario

        kw["scenario"] = tuned_scenario(str(level), base["gains"], base["law"])
    return kw


def _pinned(env_id: str, env_kw: Mapping[str, Any], base: Mapping[str, Any] | None,
            level: str) -> dict[str, Any]:
    """The interface keywords of ``level`` resolved (authority, observation, reward), which a
    curriculum gives every stage so that an action and a reward mean the same on each."""
    from uam_gym.envs.sb3 import UAMSB3VecEnv

    probe = UAMSB3VecEnv(env_id, num_envs=1, seed=0, **_stage_kwargs(env_kw, base, level))
    out = {**resolved_kwargs(probe), "reward_weights": probe.interface()["reward_weights"]}
    probe.close()
    return out


def _check_stage_spaces(env_id: str, env_kw: Mapping[str, Any],
                        base: Mapping[str, Any] | None,
                        stages: Sequence[tuple[str, int]]) -> dict[str, Any]:
    """One policy goes through every stage: on the last level's interface (returned) their
    spaces must be the last level's."""
    import gymnasium as gym

    last = env_kw.get("scenario", "randomized")
    iface = _pinned(env_id, env_kw, base, last)
    pinned = {**env_kw, **iface}

    def spaces(level: str):
        try:
            e = gym.make(env_id, **_stage_kwargs(pinned, base, level))
        except _core.ConfigError as err:
            raise ValueError(f"--curriculum stage {level!r} does not take {last!r}'s "
                             f"interface: {err}") from None
        out = (e.observation_space, e.action_space)
        e.close()
        return out

    want = spaces(last)
    for level, _ in stages:
        got = spaces(level)
        if got != want:
            raise ValueError(
                f"--curriculum stage {level!r}: its spaces (observation {got[0].shape}, action "
                f"{got[1].shape}) are not those of {last!r} ({want[0].shape}, {want[1].shape}); "
                "a stage must have the same vehicle and observation as the run's level")
    return iface


def resolve_base(base: str | Path) -> dict[str, Any]:
    """The law under the agent: a law name (its default gains; ``pd``, ``geometric``, ...,
    optionally with an estimator: ``paper:kfri``) or a ``uam-gym tune`` result (its law,
    gains and estimator, e.g. a level's shipped ``tuned-pd/s0.json``), so that a residual can
    ride on the level's best analytic law."""
    from uam_gym.evaluation.controllers import _tuned_estimator, load_tuned

    law, _, est = str(base).partition(":")
    if law in _config.LAWS:
        if est and est not in _config.ESTIMATORS:
            raise ValueError(f"--base {str(base)!r}: estimator {est!r}: allowed "
                             f"{', '.join(_config.ESTIMATORS)}")
        return {"law": law, **({"estimator": est} if est else {})}
    path = Path(base)
    if not path.is_file():
        raise ValueError(f"--base {str(base)!r}: not a law ({', '.join(_config.LAWS)}) "
                         "nor a tuned gains file")
    law, gains = load_tuned(path)
    return {"law": law, "gains": gains, "estimator": _tuned_estimator(path), "file": path.name}


def train(
    env: str,
    algo: str,
    seed: int,
    timesteps: int | None,
    out: str | Path,
    config: str | Path | None = None,
    n_envs: int | None = None,
    checkpoint_freq: int = 100_000,
    progress_bar: bool = True,
    verbose: int = 0,
    command: str | None = None,
    scenario: str | None = None,
    base: str | Path | None = None,
    curriculum: str | Sequence[tuple[str, int]] | None = None,
) -> Path:
    """Trains ``algo`` on ``env`` (``residual`` or ``gains``) and returns the saved zip.

    ``out`` receives ``model.zip``, ``checkpoints/`` (every ``checkpoint_freq`` steps),
    ``tb/`` (tensorboard), ``config.yml`` (the hyperparameters used) and ``train.json``
    (command, seed, steps, wall time, versions). :func:`plan` then :func:`run`.
    """
    p = plan(env, algo, timesteps, config, n_envs, scenario, base, curriculum)
    for note in p.warnings:
        warnings.warn(note, stacklevel=2)
    return run(p, seed, out, checkpoint_freq=checkpoint_freq, progress_bar=progress_bar,
               verbose=verbose, command=command)


def run(
    p: Plan,
    seed: int,
    out: str | Path,
    checkpoint_freq: int = 100_000,
    progress_bar: bool = True,
    verbose: int = 0,
    command: str | None = None,
) -> Path:
    """Runs a checked :class:`Plan` (see :func:`train`)."""
    import stable_baselines3 as sb3
    import torch
    from stable_baselines3.common.callbacks import CheckpointCallback
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from uam_gym.envs.sb3 import UAMSB3VecEnv

    # One torch thread: the small MLPs gain nothing from a second, and on a loaded 2-core
    # machine OpenMP's waiting makes a 1024-sample backward pass 30x slower (measured 1.3 ms
    # with one thread, 39 ms with two); the Rust batch has its own threads.
    torch.set_num_threads(1)
    env_id, algo, hp, n, steps, cfg_path = (p.env_id, p.algo, p.hyperparameters, p.n_envs,
                                            p.timesteps, p.config)
    env = _config.ENV_MODES[env_id]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)

    env_kw = dict(hp.get("env_kwargs") or {})
    last = env_kw.get("scenario", "randomized")
    stages = [*p.curriculum, (last, steps)]

    pinned = p.pinned

    def stage_env(level: str, prev: Any) -> tuple[Any, dict[str, Any]]:
        raw = UAMSB3VecEnv(env_id, num_envs=n, seed=seed,
                           **_stage_kwargs({**env_kw, **pinned}, p.base, level))
        resolved = resolved_kwargs(raw)
        v = VecMonitor(raw)
        for cls_, kw in _wrappers(hp.get("vec_env_wrapper")):
            v = cls_(v, **kw)
        norm = _normalize_kwargs(hp)
        if norm is not None:
            v = VecNormalize(v, **norm)
            if prev is not None:
                # The reward's scale carries over: the value function was fitted to it (the
                # observation is never normalised, _normalize_kwargs).
                v.ret_rms = prev.ret_rms
        return v, resolved

    venv, resolved = stage_env(stages[0][0], None)
    # The record states the observation and authority the policy was trained with (the
    # level's defaults resolved), so that its evaluation builds the same spaces.
    hp = dict(hp, env_kwargs={**resolved, **env_kw,
                              **{k: v for k, v in pinned.items() if k != "reward_weights"}})
    cls = {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3}[algo]
    kwargs = model_kwargs(hp, int(venv.action_space.shape[0]))
    model = cls(hp.get("policy", "MlpPolicy"), venv, seed=seed, tensorboard_log=str(out / "tb"),
                verbose=verbose, device="cpu", **kwargs)
    ckpt = CheckpointCallback(save_freq=max(checkpoint_freq // n, 1),
                              save_path=str(out / "checkpoints"), name_prefix=f"{algo}_{env}")
    (out / "config.yml").write_text(yaml.safe_dump({env_id: dict(hp, n_envs=n,
                                                                 n_timesteps=steps)}))
    t0 = time.perf_counter()
    done = 0
    for k, (level, stage_steps) in enumerate(stages):
        if k > 0:
            prev = venv
            venv, _ = stage_env(level, prev)
            model.set_env(venv)  # resets the environments at the next learn
            prev.close()
        done += stage_steps
        # Each stage's budget counted from where the last ended: SB3 runs whole rollouts.
        model.learn(total_timesteps=max(done - model.num_timesteps, 1), callback=ckpt,
                    progress_bar=progress_bar, tb_log_name=f"{algo}_{env}_seed{seed}",
                    reset_num_timesteps=k == 0)
    wall = time.perf_counter() - t0
    path = out / "model.zip"
    model.save(path)

    (out / "train.json").write_text(json.dumps({
        "command": command,
        "env_id": env_id,
        "algo": algo,
        "seed": seed,
        "timesteps": int(model.num_timesteps),
        "n_envs": n,
        "config": str(cfg_path),
        "hyperparameters": dict(hp, n_envs=n, n_timesteps=steps),
        **({} if p.base is None else {"base": p.base}),
        **({} if not p.curriculum else {"curriculum": [
            {"scenario": lv, "timesteps": t} for lv, t in p.curriculum]}),
        "wall_time_s": round(wall, 1),
        "steps_per_s": round(model.num_timesteps / wall, 1),
        "curve": read_curve(out),
        "versions": {"python": platform.python_version(), "stable_baselines3": sb3.__version__,
                     "torch": torch.__version__, "platform": platform.platform()},
    }, indent=1, default=str) + "\n")
    venv.close()
    print(f"trained {model.num_timesteps} steps in {wall:.0f} s "
          f"({model.num_timesteps / wall:.0f} steps/s); wrote {path}", file=sys.stderr)
    return path


def read_curve(out: str | Path) -> dict[str, list[float]]:
    """The learning curve of a run directory from its tensorboard log: agent steps, and at
    each the rolling means SB3 logs over the last 100 finished episodes, their length (agent
    steps) and return. Empty lists before the first episode ends."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    curve: dict[str, list[float]] = {"steps": [], "ep_len_mean": [], "ep_rew_mean": []}
    files = sorted(Path(out, "tb").rglob("events.out.tfevents.*"))
    if not files:
        return curve
    series = {}
    for f in files:
        ea = EventAccumulator(str(f), size_guidance={"scalars": 0})
        ea.Reload()
        for tag in ("rollout/ep_len_mean", "rollout/ep_rew_mean"):
            if tag in ea.Tags()["scalars"]:
                series.setdefault(tag, {}).update({e.step: e.value for e in ea.Scalars(tag)})
    lens, rews = series.get("rollout/ep_len_mean", {}), series.get("rollout/ep_rew_mean", {})
    for step in sorted(set(lens) & set(rews)):
        curve["steps"].append(int(step))
        curve["ep_len_mean"].append(round(float(lens[step]), 2))
        curve["ep_rew_mean"].append(round(float(rews[step]), 3))
    return curve


def strip_optimizer(src: str | Path, dst: str | Path) -> Path:
    """Writes the SB3 zip ``src`` to ``dst`` without its optimizers' moments: the policy
    acts the same (its weights are untouched) and ``ALGO.load`` still reads it (each
    optimizer is there, freshly built over the same parameters, with no state), at about a
    third of the size. What the package ships; a training run keeps its full ``model.zip``
    to resume from."""
    import torch

    from uam_gym.evaluation.controllers import load_sb3

    model = load_sb3(src)

    def fresh(opt: torch.optim.Optimizer) -> torch.optim.Optimizer:
        return type(opt)([{"params": g["params"]} for g in opt.param_groups], **opt.defaults)

    owners = [model.policy, getattr(model.policy, "actor", None),
              getattr(model.policy, "critic", None)]
    for owner in owners:
        if isinstance(getattr(owner, "optimizer", None), torch.optim.Optimizer):
            owner.optimizer = fresh(owner.optimizer)
    if isinstance(getattr(model, "ent_coef_optimizer", None), torch.optim.Optimizer):
        model.ent_coef_optimizer = fresh(model.ent_coef_optimizer)
    dst = Path(dst)
    dst.parent.mkdir(parents=True, exist_ok=True)
    model.save(dst)
    return dst
