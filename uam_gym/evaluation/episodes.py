"""Paired, seeded evaluation of controllers: ``uam-gym evaluate``.

Every controller runs on the *same* episodes of each level (scenario preset,
``uam_gym._core.PRESETS``): one episode per seed (an episode is fully determined by its seed,
so controller A's episode 7 and controller B's episode 7 see the same disturbance, mismatch,
sensor noise and initial offset), except on ``paper``, the paper's single deterministic run.
The per-episode figures are the core's docs/model.md §7 metrics (``info["metrics"]`` at the
episode's end) plus a few derived here (:func:`episode_row`); their summary and tables are
:mod:`uam_gym.evaluation.report`'s, the controllers' specs :mod:`uam_gym.evaluation.controllers`'.

**The evaluation's chunks** are :func:`run_episodes` calls, ``(controller, scenario, seeds)``
(:func:`jobs`): one Rust batch each, whose result :func:`chunk_rows` turns into rows; a
controller of several training seeds is one chunk per seed (``Controller.member``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from uam_gym import _config, _core
from uam_gym._config import DEFAULT_LEVELS, STATES
from uam_gym.evaluation.controllers import Controller

# ---------------------------------------------------------------------------------------
# One batch of episodes


def _member(info: Mapping[str, Any], k: int) -> dict[str, Any]:
    """Member ``k`` of a Gymnasium vector info dict (nested dicts of masked arrays)."""
    out: dict[str, Any] = {}
    for key, v in info.items():
        if key.startswith("_"):
            continue
        if isinstance(v, Mapping):
            out[key] = _member(v, k)
        else:
            x = v[k]
            out[key] = x.item() if isinstance(x, np.generic) else x
    return out


def run_episodes(
    controller: Controller,
    scenario: str,
    seeds: Sequence[int],
    progress: Callable[[int], None] | None = None,
    max_episode_steps: int | None = None,
) -> list[dict[str, Any]]:
    """One episode per seed, in one Rust batch; returns per episode ``seed``,
    ``terminated_reason``, ``return`` and the core's ``metrics``. ``max_episode_steps``
    shortens (or lengthens) every episode to that many agent steps (the core runs the
    scenario for that long; default: the scenario's 40 s)."""
    import gymnasium as gym

    import uam_gym  # noqa: F401  (registers the ids)

    n = len(seeds)
    env = gym.make_vec(
        controller.env_id,
        num_envs=n,
        vectorization_mode="vector_entry_point",
        **controller.env_kwargs(scenario),
        **({} if max_episode_steps is None else {"max_episode_steps": max_episode_steps}),
    )
    try:
        obs, _ = env.reset(seed=[int(s) for s in seeds])
        act_dim = int(env.single_action_space.shape[0])
        zero = np.zeros((n, act_dim), np.float32)
        done = np.zeros(n, bool)
        ret = np.zeros(n)
        out: list[dict[str, Any] | None] = [None] * n
        steps = 0
        while not done.all():
            act = zero if controller.policy is None else controller.policy(obs)
            obs, reward, term, trunc, info = env.step(act)
            ret += np.where(done, 0.0, reward)
            ended = (term | trunc) & ~done
            for k in np.flatnonzero(ended):
                m = _member(info["metrics"], int(k))
                reason = None
                if "terminated_reason" in info and info["_terminated_reason"][k]:
                    reason = str(info["terminated_reason"][k])
                out[k] = {"seed": int(seeds[k]), "terminated_reason": reason,
                          "return": float(ret[k]), "metrics": m}
            done |= ended
            steps += 1
            if progress is not None and steps % 100 == 0:
                progress(100 * n)
        return [o for o in out if o is not None]
    finally:
        env.close()


# ---------------------------------------------------------------------------------------
# Per-episode figures


def _norm(values: Sequence[float | None]) -> float:
    v = np.array([math.nan if x is None else x for x in values], dtype=float)
    return float(np.sqrt(np.sum(v * v)))


def _opt(v: float | None) -> float:
    return math.nan if v is None else float(v)


def episode_row(metrics: Mapping[str, Any], t_a: float) -> dict[str, Any]:
    """The flat per-episode record of the summary tables, from the core's §7 ``metrics``.

    Steady-state figures (over ``[t_a, T]``; cm for x, y, z, rad otherwise) of an episode
    that *terminated* are set to NaN: a divergence is counted in ``terminated``, not averaged
    into an RMSE over a truncated window. Group figures are Euclidean norms of the per-state
    ones, i.e. the RMS of the error vector's length: ``pos_rmse_cm = sqrt(x² + y² + z²)``,
    ``att_rmse_rad`` over phi, theta, psi, ``joint_rmse_rad`` over q1, q2; ``peak_*`` the
    largest per-state peak ``|eps1_i|`` after ``t_a``. ``settled_by_ta`` is 1 when
    ``max_i |eps1_i|`` stays below the convergence tolerance from ``t_a`` on (convergence
    time ``<= t_a``). Effort: norms of the per-channel RMS force (N) and torque (N m), also
    NaN for a terminated episode (a diverging run's force says nothing about the controller),
    as is the estimation RMSE (norm over x, y, z of the per-channel RMSE of ``d - d_hat``).
    """
    term = metrics.get("terminated")
    ss = {k: (math.nan if term else metrics["steady_state_rmse"].get(k)) for k in STATES}
    peak = {k: (math.nan if term else metrics["steady_state_peak"].get(k)) for k in STATES}
    conv = metrics.get("convergence_time_s")
    eff = {k: (math.nan if term else metrics["effort_rms"][k]) for k in STATES}
    row: dict[str, Any] = {
        "t_end": float(metrics["t_end"]),
        "terminated": 1 if term else 0,
        "terminated_reason": term or "",
        "pos_rmse_cm": _norm([ss[k] for k in STATES[:3]]),
        "att_rmse_rad": _norm([ss[k] for k in STATES[3:6]]),
        "joint_rmse_rad": _norm([ss[k] for k in STATES[6:]]),
        "peak_pos_after_ta_cm": max((peak[k] for k in STATES[:3]), default=math.nan),
        "peak_joint_after_ta_rad": max((peak[k] for k in STATES[6:]), default=math.nan),
        "settled_by_ta": 1 if (conv is not None and not term and conv <= t_a + 1e-9) else 0,
        "convergence_time_s": math.nan if conv is None else float(conv),
        "max_abs_eps1_at_ta": math.nan if metrics.get("max_abs_eps1_at_ta") is None
        else float(metrics["max_abs_eps1_at_ta"]),
        "effort_force_rms_N": _norm([eff[k] for k in STATES[:3]]),
        "effort_torque_rms_Nm": _norm([eff[k] for k in STATES[3:]]),
        "estimation_rmse_force_N": math.nan if term
        else _norm([metrics["estimation_rmse"][k] for k in STATES[:3]]),
        "rules_added": int(metrics["rules_added"]),
        # Actuation (None on the ideal plant -> NaN): the saturated share of the allocation's
        # updates is kept for a terminated episode too (often why it ended); the power proxy
        # (mean sum f_i^1.5) of a diverging run says nothing, like its effort.
        "actuator_saturation_fraction": _opt(metrics.get("actuator_saturation_fraction")),
        "rotor_power_proxy": math.nan if term else _opt(metrics.get("rotor_power_proxy")),
    }
    for k in STATES:
        v = ss[k]
        row[f"ss_rmse_{k}"] = math.nan if v is None else float(v)
    # Python's max over NaN is order-dependent; make a NaN peak NaN.
    for key in ("peak_pos_after_ta_cm", "peak_joint_after_ta_rad"):
        group = STATES[:3] if "pos" in key else STATES[6:]
        if any(peak[k] is None or not math.isfinite(peak[k]) for k in group):
            row[key] = math.nan
    return row


# ---------------------------------------------------------------------------------------
# The whole evaluation


def jobs(
    controllers: Sequence[Controller] | Mapping[str, Sequence[Controller]],
    seeds: Sequence[int],
    scenarios: Sequence[str] = DEFAULT_LEVELS,
) -> list[tuple[Controller, str, list[int]]]:
    """The evaluation's chunks ``(controller, scenario, seeds)``, each one
    :func:`run_episodes` call: every controller (every training seed of a method is its own
    controller) on every level, one episode per seed, and on ``paper`` (the paper's
    deterministic run) one episode, its seed the first. ``controllers`` is one list for every
    level or, as :func:`plan` gives, a list per level."""
    out = []
    for sc in scenarios:
        per = controllers[sc] if isinstance(controllers, Mapping) else controllers
        js = list(map(int, seeds)) if sc != "paper" else [int(seeds[0])]
        out += [(c, sc, js) for c in per]
    return out


def evaluate(
    controllers: Sequence[Controller] | Mapping[str, Sequence[Controller]],
    seeds: Sequence[int],
    scenarios: Sequence[str] = DEFAULT_LEVELS,
    progress: bool = True,
    max_episode_steps: int | None = None,
    ray: str | None = None,
    chunk_size: int | None = None,
) -> list[dict[str, Any]]:
    """Runs the chunks of :func:`jobs` (:func:`run_episodes` each, ``max_episode_steps``
    passed on); returns one flat row per episode (``controller``, ``member``, ``scenario``,
    ``seed``, then :func:`episode_row`).

    ``ray``: run the episodes as Ray tasks of ``chunk_size`` seeds on the cluster at this
    address (``""``: a local Ray, or ``RAY_ADDRESS``; :mod:`uam_gym.evaluation.distributed`),
    with the same rows as the local run."""
    work = jobs(controllers, seeds, scenarios)
    t_a = {sc: _config.t_a(sc) for sc in dict.fromkeys(sc for _, sc, _ in work)}
    if max_episode_steps is not None:
        # The figures are over the steady state [t_a, T]: an episode cut before t_a has none.
        for c, sc, _ in work:
            period = float(c.action_kwargs.get("agent_period",
                                               _core.DEFAULT_AGENT_CONFIG["agent_period"]))
            if max_episode_steps * period <= t_a[sc] + 1e-9:
                raise ValueError(
                    f"max_episode_steps = {max_episode_steps} ({max_episode_steps * period:g} "
                    f"s) ends before t_a = {t_a[sc]:g} s of {sc!r}: no steady state to score; "
                    f"allowed > {round(t_a[sc] / period)}")
    per_episode = max_episode_steps or _core.EPISODE_STEPS
    total = sum(len(js) for _, _, js in work) * per_episode
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=total, unit="step", desc="evaluate", dynamic_ncols=True)
    rows: list[dict[str, Any]] = []

    def local():
        for c, sc, js in work:
            chunk = _ChunkProgress(bar, len(js) * per_episode)
            if bar is not None:
                bar.set_postfix_str(f"{c.name}{'/' + c.member if c.member else ''} on {sc}")
            t0 = time.perf_counter()
            eps = run_episodes(c, sc, js, chunk.update if bar is not None else None,
                               max_episode_steps)
            chunk.finish()
            yield eps, time.perf_counter() - t0

    try:
        if ray is not None:
            from uam_gym.evaluation import distributed

            results = distributed.run_jobs(work, run_episodes, ray, chunk_size,
                                           bar.update if bar is not None else None,
                                           max_episode_steps)
        else:
            results = local()
        for (c, sc, _), (eps, wall) in zip(work, results, strict=True):
            rows += chunk_rows(c, sc, eps, t_a[sc], wall)
    finally:
        if bar is not None:
            bar.close()
    return rows


class _ChunkProgress:
    """A chunk's share of the progress bar: its member-steps as they run, and at its end
    whatever its episodes did not step (those that terminated early, or were shorter), so
    that the bar ends at its total."""

    def __init__(self, bar: Any, share: int) -> None:
        self.bar, self.left = bar, share

    def update(self, n: int) -> None:
        n = min(n, self.left)
        self.left -= n
        if n and self.bar is not None:
            self.bar.update(n)

    def finish(self) -> None:
        self.update(self.left)


def chunk_rows(c: Controller, scenario: str, episodes: Sequence[Mapping[str, Any]], t_a: float,
               wall_s: float) -> list[dict[str, Any]]:
    """The flat rows of one chunk's :func:`run_episodes` result."""
    rows = []
    for ep in episodes:
        row = {"controller": c.name, "member": c.member, "spec": c.spec, "scenario": scenario,
               "seed": ep["seed"], "return": ep["return"]}
        row.update(episode_row(ep["metrics"], t_a))
        row["_metrics"] = ep["metrics"]
        row["_wall_s"] = wall_s / max(len(episodes), 1)
        rows.append(row)
    return rows
