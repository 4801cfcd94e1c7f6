"""``uam-gym tune``: the analytic controller's gains tuned with Optuna on training seeds.

A benchmark that compares a learned policy only with the paper's hand-set gains flatters the
policy; this tunes ``rho_1``, ``rho_2`` (E14/E17), ``s_hold`` (the post-``t_a`` time to go),
a scale on the estimator's ``Gamma`` (E18) and, with the absolute objective, the law's
``t_floor``, for the same criterion the learned policies are judged by: the steady-state
position and joint RMSE on the randomised scenario.

Objective (lower is better), over the tuning seeds, each episode paired with the paper
controller's episode of the same seed::

    J = mean_i [ pos_rmse_i / pos_rmse_paper_i + joint_rmse_i / joint_rmse_paper_i ] / 2

so the paper's gains score 1.0; an episode that terminates scores ``TERMINATION_COST``.
That needs the paper's controller to finish every tuning episode, which it does on the ideal
levels only: on the hardware levels (``actuated`` and harder) it terminates in every episode
within a second, so there the objective is *absolute* (``objective="absolute"``)::

    J = mean_i [ pos_rmse_i / POS_UNIT_CM + joint_rmse_i / JOINT_UNIT_RAD ] / 2   (survived)
    J_i = TERMINATION_COST * (2 - t_end_i / T)                                  (terminated)

in units of the paper controller's mean RMSE on the ideal ``randomized`` tuning seeds, so the
scales mean the same on every level; a terminated episode costs more than any survived one,
and less the longer it lasted, which gives the search a slope where nothing survives yet. The
absolute objective searches the Gamma scale down to ``0.001`` (:data:`WIDE_SPACE`): under
actuator lag only small estimator gains survive (the survival map, ``docs/survival.md``).
The sampler is Optuna's TPE seeded with ``--sampler-seed``, and every trial's episodes are
seeded, so a tuning run is reproducible. Use seeds disjoint from the evaluation seeds.

On Ray (``--ray``) the study stays in this process and asks Optuna for ``parallel`` trials at
a time (ask-and-tell; TPE with the constant liar when ``parallel > 1``); their episodes run
as Ray tasks of ``chunk_size`` seeds, and the results are told in trial order. The trials
then depend on ``parallel`` but not on the cluster, the chunking or the order in which tasks
finish: the same command gives the same study anywhere, and ``--parallel 1`` gives exactly
the local run's. (Ray Tune's ``OptunaSearch`` and Optuna's shared storage both report trials
in completion order, so a seeded parallel search there is not reproducible; and a trial here
is a sub-second Rust batch, less than Tune's per-trial bookkeeping.)
"""

from __future__ import annotations

import csv
import json
import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from uam_gym import _config, _core
from uam_gym.evaluation import episodes
from uam_gym.evaluation.controllers import Controller

SPACE = {
    # name: (low, high), all sampled on a log scale
    "rho_1": (1.0, 12.0),
    "rho_2": (1.0, 12.0),
    "s_hold": (0.05, 2.0),
    "gamma_scale": (0.1, 10.0),
}
"""Search ranges. The paper's values: rho_1 = 3.5, rho_2 = 3, s_hold = 0.5 (our default),
gamma_scale = 1."""
WIDE_SPACE = {**SPACE, "rho_1": (0.3, 12.0), "rho_2": (0.3, 12.0), "t_floor": (0.01, 1.0),
              "gamma_scale": (0.001, 10.0)}
"""The absolute objective's ranges: ``rho`` down to 0.3, the law's own ``t_floor`` (the floor
of the time to go in E13-E17; the paper's 0.01 s makes the gain ``rho / t_floor`` 350 s^-1 at
``t_a``, which under 1 ms of latency ends 30 % of the episodes there) up to 1 s, and Gamma
scales down to 0.001. ``s_hold`` below ``t_floor`` is raised to it (the core allows no
less)."""
PAPER = {"rho_1": 3.5, "rho_2": 3.0, "s_hold": 0.5, "gamma_scale": 1.0}
PAPER_T_FLOOR = 0.01
"""The paper's ``t_floor`` (s): the first trial of a study that searches it."""
TERMINATION_COST = 100.0
"""Objective of a terminated episode (the paper's gains score 1 per episode); the absolute
objective's ranges from it (terminated at ``T``) to twice it (at 0)."""
POS_UNIT_CM = 8.415
JOINT_UNIT_RAD = 0.04991
"""The absolute objective's units: the paper controller's mean steady-state position and joint
RMSE on ``randomized`` seeds 100-119 (``uam_gym/data/tuned/best.json``, ``paper_reference``)."""
OBJECTIVES = ("relative", "absolute")
LAW_SPACE = {
    "omega_position": (1.0, 15.0),
    "omega_attitude": (4.0, 40.0),
    # the joints' inertia is small: a disturbance of the paper's size needs tens of rad/s
    "omega_joint": (3.0, 60.0),
    "zeta": (0.5, 2.0),
    "ki_ratio": (0.0, 0.5),
    "gamma_scale": (0.001, 10.0),
}
"""The computed-torque PD's and the geometric cascade's ranges (``--law pd|geometric``): one
natural frequency per channel group (rad/s), one damping ratio, the PD's integral gain as
``ki = ki_ratio * omega^3`` per channel (linear scale, from 0: no integral; the geometric
cascade has none), the estimator's Gamma scale (searched only with an adaptive estimator,
else fixed at 1). Sampled on a log scale but ``ki_ratio``."""
LINEAR = ("ki_ratio", "horizon")
MPC_SPACE = {
    "q_position": (50.0, 5000.0),
    "q_attitude": (10.0, 1000.0),
    "q_joint": (10.0, 1000.0),
    "rate_scale": (0.2, 5.0),
    "r_scale": (0.1, 10.0),
    "horizon": (10.0, 40.0),
    "gamma_scale": (0.001, 10.0),
}
"""The MPC's ranges (``--law mpc``): the weights on the position, attitude and joint errors
(``q_xi`` per group, 1/m^2 and 1/rad^2), multipliers of the default rate and input weights,
and the horizon in prediction steps (sampled linearly, rounded), the estimator's Gamma scale
as for the other laws."""


def law_defaults(law: str) -> dict[str, float]:
    """The core's default gains of ``law`` in the tuner's terms (the first trial)."""
    if law == "paper":
        return {**PAPER, "t_floor": PAPER_T_FLOOR}
    d = _core.DEFAULT_LAW_GAINS[law]
    if law == "mpc":
        return {"q_position": d["q_xi"][0], "q_attitude": d["q_xi"][3],
                "q_joint": d["q_xi"][6], "rate_scale": 1.0, "r_scale": 1.0,
                "horizon": float(d["horizon"]), "gamma_scale": 1.0}
    if law == "pd":
        w, z = d["omega"], d["zeta"]
        return {"omega_position": w[0], "omega_attitude": w[3], "omega_joint": w[6],
                "zeta": z[0], "ki_ratio": d["ki"][0] / w[0] ** 3, "gamma_scale": 1.0}
    return {"omega_position": d["position_omega"], "omega_attitude": d["attitude_omega"],
            "omega_joint": d["joint_omega"], "zeta": d["position_zeta"], "gamma_scale": 1.0}


def search_space(law: str, objective: str, estimator: str) -> dict[str, tuple[float, float]]:
    """The ranges of a study: the paper's :data:`SPACE` (:data:`WIDE_SPACE` for the absolute
    objective), :data:`LAW_SPACE` or :data:`MPC_SPACE`, without ``gamma_scale`` when the
    estimator does not adapt (``none``, ``oracle``, ``observer``)."""
    if law == "paper":
        return SPACE if objective == "relative" else WIDE_SPACE
    space = dict(MPC_SPACE if law == "mpc" else LAW_SPACE)
    if estimator in ("none", "oracle", "observer"):
        del space["gamma_scale"]
    if law == "geometric":
        del space["ki_ratio"]
    return space


def _scores(rows: Sequence[dict[str, Any]], ref: dict[int, tuple[float, float]] | None,
            duration: float | None = None) -> np.ndarray:
    """Per-episode objective: relative to ``ref`` (seed -> the paper's position and joint
    RMSE), or absolute when ``ref`` is None (then ``duration`` is the episode's ``T``)."""
    out = []
    for r in rows:
        if r["terminated"]:
            if ref is None:
                assert duration is not None
                out.append(TERMINATION_COST * (2.0 - min(r["t_end"] / duration, 1.0)))
            else:
                out.append(TERMINATION_COST)
            continue
        p0, q0 = ref[r["seed"]] if ref is not None else (POS_UNIT_CM, JOINT_UNIT_RAD)
        out.append(0.5 * (r["pos_rmse_cm"] / p0 + r["joint_rmse_rad"] / q0))
    return np.array(out, dtype=float)


def _duration(scenario: str) -> float:
    return float(_core.Scenario(scenario).duration)


def _episodes(gains: dict[str, float] | None, seeds: Sequence[int], scenario: str,
              estimator: str, law: str = "paper") -> list[dict[str, Any]]:
    c = Controller("trial", "tuned", law=law, estimator=estimator, gains=gains)
    t_a = _config.t_a(scenario)
    return [dict(seed=e["seed"], **episodes.episode_row(e["metrics"], t_a))
            for e in episodes.run_episodes(c, scenario, seeds)]


def _ray_episodes(ray: Any, gains_list: Sequence[dict[str, float] | None],
                  seeds: Sequence[int], scenario: str, estimator: str,
                  chunk_size: int | None, law: str = "paper") -> list[list[dict[str, Any]]]:
    """:func:`_episodes` of each gains, as Ray tasks of ``chunk_size`` seeds, in order."""
    from uam_gym.evaluation import distributed

    task = ray.remote(num_cpus=1)(_episodes)
    parts = distributed.chunks(seeds, chunk_size or len(seeds))
    refs = [[task.remote(g, part, scenario, estimator, law) for part in parts]
            for g in gains_list]
    return [[r for ref in trial for r in ray.get(ref)] for trial in refs]


def tune(
    trials: int,
    seeds: Sequence[int],
    out: str | Path,
    sampler_seed: int = 0,
    scenario: str = "randomized",
    estimator: str = "kfri",
    progress: bool = True,
    command: str | None = None,
    ray: str | None = None,
    parallel: int = 8,
    chunk_size: int | None = None,
    objective: str = "relative",
    law: str = "paper",
) -> dict[str, Any]:
    """Runs the study and writes ``DIR/best.json`` (``best_params`` is what
    ``uam-gym evaluate --controllers tuned:DIR/best.json`` reads) and ``DIR/trials.csv``.

    ``ray``: the cluster's address (``""``: a local Ray or ``RAY_ADDRESS``); then ``parallel``
    trials are sampled at a time and each trial's seeds run in tasks of ``chunk_size`` (default:
    all of them in one task); see the module's docstring. ``objective``: ``relative`` (to the
    paper's gains, which must finish every tuning episode) or ``absolute`` (see the module's
    docstring). ``law``: whose gains (``paper``; ``pd``, ``geometric``: :data:`LAW_SPACE`;
    ``mpc``: :data:`MPC_SPACE`); the reference of the relative objective and the first trial
    are that law's defaults."""
    import optuna

    if objective not in OBJECTIVES:
        raise ValueError(f"objective = {objective!r}: allowed {', '.join(OBJECTIVES)}")
    if law not in _config.LAWS:
        raise ValueError(f"law = {law!r}: allowed {', '.join(_config.LAWS)}")
    space = search_space(law, objective, estimator)
    first = law_defaults(law)
    fixed = {k: v for k, v in first.items() if k not in space and k != "t_floor"}
    duration = _duration(scenario)

    if isinstance(parallel, bool) or not isinstance(parallel, int) or parallel < 1:
        raise ValueError(f"parallel = {parallel!r} is out of range: allowed integer >= 1")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    seeds = [int(s) for s in seeds]
    if ray is not None:
        from uam_gym.evaluation import distributed

        ray_mod = distributed.init(ray)
        ref_rows = _ray_episodes(ray_mod, [None], seeds, scenario, estimator, chunk_size,
                                 law)[0]
    else:
        ref_rows = _episodes(None, seeds, scenario, estimator, law)
    bad = [r["seed"] for r in ref_rows if r["terminated"]]
    if bad and objective == "relative":
        raise ValueError(f"the {law} law's default gains terminate on seeds {bad}: choose "
                         "other seeds or the absolute objective (--objective absolute)")
    ref = ({r["seed"]: (r["pos_rmse_cm"], r["joint_rmse_rad"]) for r in ref_rows}
           if objective == "relative" else None)
    log: list[dict[str, Any]] = []

    def suggest(trial: optuna.Trial) -> dict[str, float]:
        return {**{k: trial.suggest_float(k, lo, hi, log=k not in LINEAR)
                   for k, (lo, hi) in space.items()}, **fixed}

    def score(trial: optuna.Trial, rows: list[dict[str, Any]] | None = None) -> float:
        gains = suggest(trial)
        if rows is None:
            rows = _episodes(gains, seeds, scenario, estimator, law)
        s = _scores(rows, ref, duration)
        value = float(s.mean())
        ok = [r for r in rows if not r["terminated"]]
        rec = {"trial": trial.number, **gains, "objective": value,
               "terminated": sum(r["terminated"] for r in rows),
               "t_end_median_s": float(np.median([r["t_end"] for r in rows])),
               "pos_rmse_cm": float(np.mean([r["pos_rmse_cm"] for r in ok])) if ok else math.nan,
               "joint_rmse_rad": float(np.mean([r["joint_rmse_rad"] for r in ok])) if ok
               else math.nan,
               "effort_force_rms_N": float(np.mean([r["effort_force_rms_N"] for r in ok])) if ok
               else math.nan}
        log.append(rec)
        for k in ("terminated", "t_end_median_s", "pos_rmse_cm", "joint_rmse_rad",
                  "effort_force_rms_N"):
            trial.set_user_attr(k, rec[k])
        return value

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    liar = ray is not None and parallel > 1
    sampler = (optuna.samplers.TPESampler(seed=sampler_seed, constant_liar=True) if liar
               else optuna.samplers.TPESampler(seed=sampler_seed))
    study = optuna.create_study(direction="minimize", sampler=sampler)
    # The law's default gains are the first trial, so the best is never worse than them.
    study.enqueue_trial({k: first[k] for k in space})
    t0 = time.perf_counter()
    if ray is None:
        study.optimize(score, n_trials=trials, show_progress_bar=progress)
    else:
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=trials, unit="trial", desc="tune", dynamic_ncols=True)
        while len(study.trials) < trials:
            batch = [study.ask() for _ in range(min(parallel, trials - len(study.trials)))]
            # Sampled before any of them runs; score() below reads the same values back.
            gains = [suggest(t) for t in batch]
            results = _ray_episodes(ray_mod, gains, seeds, scenario, estimator, chunk_size,
                                    law)
            for t, rows in zip(batch, results, strict=True):
                study.tell(t, score(t, rows))
            if bar is not None:
                bar.update(len(batch))
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    best = study.best_trial
    result = {
        "law": law,
        "best_params": {**{k: best.params[k] for k in space}, **fixed},
        "best_value": best.value,
        "best_trial": best.number,
        "best_user_attrs": best.user_attrs,
        # the law's default gains (the first trial) and how they did: the paper's for its law
        f"{'paper' if law == 'paper' else 'default'}_params": first,
        f"{'paper' if law == 'paper' else 'default'}_reference": _reference(ref_rows, duration,
                                                                            objective),
        "objective": ("mean over seeds of (pos/pos_paper + joint/joint_paper)/2; "
                      f"terminated episode = {TERMINATION_COST}") if objective == "relative"
        else (f"mean over seeds of (pos/{POS_UNIT_CM} cm + joint/{JOINT_UNIT_RAD} rad)/2; "
              f"terminated episode = {TERMINATION_COST} * (2 - t_end/{duration:g} s)"),
        "objective_kind": objective,
        "search_space_log": space,
        "n_trials": trials,
        "seeds": seeds,
        "scenario": scenario,
        "estimator": estimator,
        "sampler": f"optuna TPESampler(seed={sampler_seed}"
                   f"{', constant_liar=True' if liar else ''})",
        "parallel": parallel if ray is not None else 1,
        "wall_time_s": round(wall, 1),
        "command": command,
    }
    (out / "best.json").write_text(json.dumps(result, indent=1) + "\n")
    with open(out / "trials.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(log[0]))
        w.writeheader()
        w.writerows(log)
    return result


def _reference(rows: Sequence[dict[str, Any]], duration: float, objective: str) -> dict[str, Any]:
    """The paper's gains on the tuning seeds: mean RMSE of the episodes it finished, how many
    it did not, and (absolute objective) its score."""
    ok = [r for r in rows if not r["terminated"]]
    out: dict[str, Any] = {
        "pos_rmse_cm": float(np.mean([r["pos_rmse_cm"] for r in ok])) if ok else None,
        "joint_rmse_rad": float(np.mean([r["joint_rmse_rad"] for r in ok])) if ok else None,
        "terminated": len(rows) - len(ok),
        "t_end_median_s": float(np.median([r["t_end"] for r in rows])),
    }
    if objective == "absolute":
        out["objective"] = float(_scores(rows, None, duration).mean())
    return out
