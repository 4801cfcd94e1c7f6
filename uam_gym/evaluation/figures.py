"""Figures in the manner of the paper's Figs 2–4, drawn from reproduction traces.

A trace is the CSV that ``uam-reproduce`` writes per estimator (``t``, then ``xi_*``,
``xi_d_*``, ``d_*``, ``d_hat_*``, ``tau_*`` for the eight states ``x … q2`` and ``rules``),
read by :func:`read_trace`. Each ``fig_*`` function takes ``{label: trace}`` so runs are drawn
over each other (K-FRI and the reference TSK, as in the paper), marks ``t_a`` and writes a PNG.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from uam_gym._config import STATES

_SYMBOL = {
    "x": "x",
    "y": "y",
    "z": "z",
    "phi": r"\phi",
    "theta": r"\theta",
    "psi": r"\psi",
    "q1": "q_1",
    "q2": "q_2",
}
_POS, _ATT, _JOINTS = STATES[:3], STATES[3:6], STATES[6:]
_STYLE = {"kfri": "-", "tsk": "--", "oracle": ":", "none": "-."}
_LABEL = {"kfri": "TSK with K-FRI", "tsk": "TSK without K-FRI (reference)", "oracle": "oracle",
          "none": "no estimate"}

Trace = dict[str, np.ndarray]


def read_trace(path: str | Path) -> Trace:
    """The columns of a reproduction CSV as float arrays, keyed by the header's names."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ValueError(f"{path}: empty trace")
    header, body = rows[0], rows[1:]
    data = np.array(body, dtype=float).reshape(len(body), len(header))
    return {name: data[:, k] for k, name in enumerate(header)}


def _unit(state: str, force: bool = False) -> str:
    if force:
        return "N" if state in _POS else "N·m"
    return "m" if state in _POS else "rad"


def _label(name: str) -> str:
    return _LABEL.get(name, name)


def _style(name: str) -> str:
    return _STYLE.get(name, "-")


def _mark_ta(ax, t_a: float | None) -> None:
    if t_a is not None:
        ax.axvline(t_a, color="0.5", lw=0.8, ls=":")


def _save(fig, path: str | Path, rect: tuple[float, float, float, float] | None = None) -> Path:
    """Lays out ``fig``, writes it to ``path`` (parents made) and closes it."""
    if rect is None:
        fig.tight_layout()
    else:
        fig.tight_layout(rect=rect)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def controller_colours(names) -> dict[str, str]:
    """One colour per controller, the same in every panel and figure of an evaluation: the
    reference palette (tab10, then tab20's light shades) in order of first appearance."""
    palette = [f"C{k}" for k in range(10)] + [plt.get_cmap("tab20")(2 * k + 1)
                                               for k in range(10)]
    return {n: palette[k % len(palette)] for k, n in enumerate(dict.fromkeys(names))}


def _log_axis(ax, axis: str = "x") -> None:
    """A log axis whose labels do not collide, after the data is drawn: decades only over a
    wide range, 1-2-5 over one or two decades, a few plain ticks within one; labels ``:g``,
    minor ticks unlabelled (matplotlib labels minors on a short range, and they overlap as
    ``7×10⁻² 8×10⁻²…``)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, MaxNLocator, NullFormatter

    a = ax.xaxis if axis == "x" else ax.yaxis
    (ax.set_xscale if axis == "x" else ax.set_yscale)("log")
    lo, hi = sorted(ax.get_xlim() if axis == "x" else ax.get_ylim())
    decades = np.log10(hi / lo) if lo > 0 else np.inf
    if decades > 1.8:
        a.set_major_locator(LogLocator(base=10, numticks=12))
    elif decades > 0.8:
        a.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0), numticks=12))
    else:
        a.set_major_locator(MaxNLocator(4))
    a.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    a.set_minor_formatter(NullFormatter())


def _finish(fig, axes, path: Path, title: str) -> Path:
    """Grid, one legend for the figure under its title, layout, PNG."""
    for ax in np.ravel(axes):
        ax.grid(True, lw=0.3, alpha=0.6)
    fig.suptitle(title, fontsize=11, y=0.99)
    handles, labels = np.ravel(axes)[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.96),
                   ncol=min(len(labels), 4), frameon=False, fontsize=9)
    return _save(fig, path, (0, 0, 1, 0.92))


def _tracking_panels(ax, err, traces: Mapping[str, Trace], s: str, unit: str,
                     t_a: float | None) -> None:
    """One state: desired against actual on ``ax``, the tracking error on ``err``."""
    first = next(iter(traces.values()))
    ax.plot(first["t"], first[f"xi_d_{s}"], color="k", lw=1.0, label="desired")
    for k, (name, tr) in enumerate(traces.items()):
        ax.plot(tr["t"], tr[f"xi_{s}"], _style(name), color=f"C{k}", lw=0.9,
                label=_label(name))
        err.plot(tr["t"], tr[f"xi_d_{s}"] - tr[f"xi_{s}"], _style(name), color=f"C{k}",
                 lw=0.9)
    ax.set_ylabel(f"${_SYMBOL[s]}$ ({unit})")
    err.set_ylabel(f"$\\varepsilon_{{1,{_SYMBOL[s]}}}$ ({unit})")
    _mark_ta(ax, t_a)
    _mark_ta(err, t_a)


def fig_estimation_errors(traces: Mapping[str, Trace], path: str | Path,
                          t_a: float | None = None) -> Path:
    """Fig. 2: the estimation error ``d - d_hat`` per channel, grouped position / attitude /
    arm; left the whole run, right the steady state ``t >= t_a`` (the transient's spikes would
    hide it)."""
    from matplotlib.lines import Line2D

    fig, axes = plt.subplots(3, 2, figsize=(12, 8), sharex="col")
    groups = (_POS, _ATT, _JOINTS)
    titles = ("position channels", "attitude channels", "joint channels")
    for row, (group, title) in enumerate(zip(groups, titles, strict=True)):
        unit = "N" if group is _POS else "N·m"
        for col in (0, 1):
            ax = axes[row, col]
            for name, tr in traces.items():
                keep = tr["t"] >= (t_a or 0.0) if col == 1 else slice(None)
                for k, s in enumerate(group):
                    ax.plot(tr["t"][keep], (tr[f"d_{s}"] - tr[f"d_hat_{s}"])[keep], _style(name),
                            lw=0.8, color=f"C{k}")
            ax.set_title(f"{title}, {'whole run' if col == 0 else 't ≥ t_a'}", fontsize=9)
            if col == 0:
                _mark_ta(ax, t_a)
                ax.set_ylabel(f"$d - \\hat d$ ({unit})")
        axes[row, 0].legend(
            [Line2D([], [], color=f"C{k}") for k in range(len(group))],
            [f"${_SYMBOL[s]}$" for s in group], fontsize=8, loc="upper right",
        )
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    style = [Line2D([], [], color="k", ls=_style(n), lw=0.9) for n in traces]
    fig.legend(style, [_label(n) for n in traces], loc="upper center",
               bbox_to_anchor=(0.5, 0.96), ncol=len(style), frameon=False, fontsize=9)
    for ax in np.ravel(axes):
        ax.grid(True, lw=0.3, alpha=0.6)
    fig.suptitle("Estimation errors (cf. paper Fig. 2)", fontsize=11, y=0.99)
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def fig_base_tracking(traces: Mapping[str, Trace], path: str | Path,
                      t_a: float | None = None) -> Path:
    """Fig. 3: position and attitude, desired against actual, and their errors."""
    fig, axes = plt.subplots(4, 3, figsize=(12, 9), sharex=True)
    for col, s in enumerate(_POS + _ATT):
        ax = axes[2 * (col // 3), col % 3]
        err = axes[2 * (col // 3) + 1, col % 3]
        _tracking_panels(ax, err, traces, s, _unit(s), t_a)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    return _finish(fig, axes, Path(path), "Position and attitude tracking (cf. paper Fig. 3)")


def fig_joint_tracking(traces: Mapping[str, Trace], path: str | Path,
                       t_a: float | None = None) -> Path:
    """Fig. 4: the arm's joints, desired against actual, and their tracking errors."""
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    for col, s in enumerate(_JOINTS):
        ax, err = axes[0, col], axes[1, col]
        _tracking_panels(ax, err, traces, s, "rad", t_a)
        err.set_xlabel("t (s)")
    return _finish(fig, axes, Path(path), "Joint tracking and errors (cf. paper Fig. 4)")


def fig_rule_count(traces: Mapping[str, Trace], path: str | Path,
                   t_a: float | None = None) -> Path:
    """The size of the rule base over time (K-FRI grows it from the 25-rule grid)."""
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for k, (name, tr) in enumerate(traces.items()):
        ax.step(tr["t"], tr["rules"], _style(name), where="post", color=f"C{k}", lw=1.0,
                label=_label(name))
    _mark_ta(ax, t_a)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("rules in the base")
    ax.set_title("Rule count over time", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(True, lw=0.3, alpha=0.6)
    return _save(fig, path)


def reproduction_figures(traces: Mapping[str, Trace], out: str | Path,
                         t_a: float | None = None) -> list[Path]:
    """All four figures of a reproduction into ``out``; returns their paths."""
    out = Path(out)
    return [
        fig_estimation_errors(traces, out / "fig2_estimation_errors.png", t_a),
        fig_base_tracking(traces, out / "fig3_position_attitude.png", t_a),
        fig_joint_tracking(traces, out / "fig4_joints.png", t_a),
        fig_rule_count(traces, out / "fig5_rule_count.png", t_a),
    ]


def fig_rmse_bars(summary: Mapping, path: str | Path) -> Path:
    """Mean steady-state position and joint RMSE per controller, with 95 % intervals, one row
    per scenario of an evaluation summary (``uam_gym.evaluation.summarize``)."""
    scen = summary["scenarios"]
    colour = controller_colours(n for b in scen.values() for n in b["controllers"])
    keys = (("pos_rmse_cm", "position RMSE (cm)"), ("joint_rmse_rad", "joint RMSE (rad)"),
            ("att_rmse_rad", "attitude RMSE (rad)"))
    fig, axes = plt.subplots(len(scen), len(keys), figsize=(4.2 * len(keys), 0.6 + 2.8 * len(scen)),
                             squeeze=False)
    for row, (sc, block) in enumerate(scen.items()):
        names = list(block["controllers"])
        for col, (key, label) in enumerate(keys):
            ax = axes[row, col]
            m = [block["controllers"][n]["mean"][key] for n in names]
            est = np.array([d["estimate"] if d["estimate"] is not None else np.nan for d in m],
                           dtype=float)
            lo = np.array([d["lo"] if d["lo"] is not None else np.nan for d in m], dtype=float)
            hi = np.array([d["hi"] if d["hi"] is not None else np.nan for d in m], dtype=float)
            # Log axis: the controllers' errors span orders of magnitude (oracle to none);
            # an interval reaching below zero is drawn down to a tenth of its mean; a single
            # episode has no interval.
            lo = np.where(np.isnan(lo), est, np.where(lo > 0, lo, est / 10))
            hi = np.where(np.isnan(hi), est, hi)
            err = np.vstack([np.nan_to_num(est - lo), np.nan_to_num(hi - est)])
            y = np.arange(len(names))
            for k in y:
                if np.isfinite(est[k]) and est[k] > 0:
                    ax.errorbar(est[k], k, xerr=err[:, k : k + 1], fmt="o",
                                color=colour[names[k]],
                                capsize=3, ms=5)
                    # every (training seed, test seed) episode of the controller
                    n_k, total = m[k]["n"], block["controllers"][names[k]]["n"]
                    if n_k < total:  # the others terminated: a survivors' mean
                        ax.annotate(f"{n_k}/{total} ran", (est[k], k), xytext=(6, 4),
                                    textcoords="offset points", fontsize=7)
                else:
                    ax.text(0.02, k, "all terminated", va="center", fontsize=7,
                            transform=ax.get_yaxis_transform())
            _log_axis(ax)
            ax.set_ylim(len(names) - 0.5, -0.5)
            ax.set_yticks(y, names if col == 0 else [""] * len(names), fontsize=8)
            ax.set_xlabel(label, fontsize=9)
            ax.grid(True, axis="x", lw=0.3, alpha=0.6)
            n = len(block["seeds"])
            ax.set_title(f"level {sc} ({n} episode{'s' if n != 1 else ''})", fontsize=9,
                         loc="left")
    fig.suptitle("Steady-state tracking error over [t_a, T], mean with 95 % interval",
                 fontsize=10)
    return _save(fig, path, (0, 0, 1, 1 - 0.35 / fig.get_figheight()))


def fig_performance_profiles(rows, path: str | Path, n_thresholds: int = 400) -> Path:
    """Performance profiles of an evaluation (``uam_gym.evaluation.evaluate`` rows): per level
    (one row of panels) and score (position, joint steady-state RMSE), the fraction of a
    controller's episodes — every training seed × test episode — whose RMSE is at most tau,
    against tau on a log axis. A terminated episode is below no tau, so a controller's curve
    ends at its survival rate; higher and further left is better."""
    from uam_gym.evaluation import stats

    keys = (("pos_rmse_cm", "position RMSE τ (cm)"), ("joint_rmse_rad", "joint RMSE τ (rad)"))
    levels = list(dict.fromkeys(r["scenario"] for r in rows))
    colour = controller_colours(r["controller"] for r in rows)
    fig, axes = plt.subplots(len(levels), len(keys), figsize=(5.2 * len(keys),
                                                               0.8 + 3.0 * len(levels)),
                             squeeze=False)
    for i, level in enumerate(levels):
        mine = [r for r in rows if r["scenario"] == level]
        names = list(dict.fromkeys(r["controller"] for r in mine))
        for j, (key, label) in enumerate(keys):
            ax = axes[i, j]
            score = {n: np.array([np.inf if r["terminated"] else r[key] for r in mine
                                  if r["controller"] == n], dtype=float) for n in names}
            finite = np.concatenate([v[np.isfinite(v) & (v > 0)] for v in score.values()])
            ax.set_title(f"level {level}", fontsize=9, loc="left")
            if finite.size == 0:
                ax.text(0.5, 0.5, "every episode terminated", ha="center",
                        transform=ax.transAxes, fontsize=8)
                continue
            lo, hi = finite.min() / 1.5, finite.max() * 1.5
            taus = np.geomspace(lo, hi, n_thresholds)
            for n in names:
                prof = stats.performance_profile(score[n], taus)
                ax.step(taus, prof, where="post", color=colour[n], lw=1.1,
                        label=f"{n} (n={score[n].size})")
            _log_axis(ax)
            ax.set_ylim(-0.02, 1.02)
            ax.set_xlabel(label, fontsize=9)
            if j == 0:
                ax.set_ylabel("fraction of episodes ≤ τ", fontsize=9)
            ax.grid(True, lw=0.3, alpha=0.6)
            if j == len(keys) - 1:
                ax.legend(fontsize=7, loc="lower right")
    fig.suptitle("Performance profiles (terminated episodes never count as below τ)",
                 fontsize=10)
    return _save(fig, path, (0, 0, 1, 1 - 0.35 / fig.get_figheight()))


def survival(t_end: np.ndarray, terminated: np.ndarray):
    """The Kaplan–Meier estimate of the fraction of episodes still flying against time
    (``scipy.stats.ecdf`` on right-censored data: an episode that ran to its end is censored
    there, a terminated one is an event at ``t_end``). Returns ``(t, S(t))`` as a step function
    starting at ``(0, 1)``."""
    from scipy import stats as st

    t_end = np.asarray(t_end, dtype=float)
    term = np.asarray(terminated, dtype=bool)
    if not term.any():
        return np.array([0.0, t_end.max()]), np.array([1.0, 1.0])
    data = st.CensoredData(uncensored=t_end[term], right=t_end[~term])
    sf = st.ecdf(data).sf
    t = np.concatenate([[0.0], sf.quantiles, [t_end.max()]])
    s_t = np.concatenate([[1.0], sf.probabilities, [sf.probabilities[-1]]])
    return t, s_t


T0 = 0.01
"""Left end of the survival figure's log time axis, s."""


def fig_survival(rows, path: str | Path) -> Path:
    """Survival per level (one panel each): the fraction of a controller's episodes — every
    training seed × test episode — still flying at time t (:func:`survival`), the picture of
    *when* episodes end on levels where they do. A curve that stays at 1 ran every episode to
    the end."""
    levels = list(dict.fromkeys(r["scenario"] for r in rows))
    colour = controller_colours(r["controller"] for r in rows)
    horizon = max(r["t_end"] for r in rows)  # the episodes' duration (one ran to its end)
    ncol = min(len(levels), 3)
    nrow = -(-len(levels) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.6 * ncol, 0.8 + 3.0 * nrow),
                             squeeze=False)
    for ax in np.ravel(axes)[len(levels):]:
        ax.set_visible(False)
    for ax, level in zip(np.ravel(axes), levels, strict=False):
        mine = [r for r in rows if r["scenario"] == level]
        names = list(dict.fromkeys(r["controller"] for r in mine))
        for n in names:
            t_end = np.array([r["t_end"] for r in mine if r["controller"] == n], dtype=float)
            term = np.array([bool(r["terminated"]) for r in mine if r["controller"] == n])
            t, s_t = survival(t_end, term)
            # the log axis starts at T0 (no episode here ends before its first control update)
            ax.step(np.maximum(t, T0), s_t, where="post", color=colour[n], lw=1.1,
                    label=f"{n} ({int((~term).sum())}/{term.size} to the end)")
        ax.set_xlim(T0, horizon)
        _log_axis(ax)
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel("t (s)", fontsize=9)
        ax.set_ylabel("fraction still flying", fontsize=9)
        ax.set_title(f"level {level}", fontsize=9, loc="left")
        ax.grid(True, lw=0.3, alpha=0.6)
        ax.legend(fontsize=6.5, loc="lower left", framealpha=0.6)
    fig.suptitle("Survival: episodes still flying against time (Kaplan-Meier; log time axis)",
                 fontsize=10)
    return _save(fig, path, (0, 0, 1, 1 - 0.35 / fig.get_figheight()))


LADDER = ("randomized", "delayed", "limited", "actuated", "realistic")
"""The ladder across the paper's edge, in order: the randomised family, one control period of
latency, the hexarotor's limits without lag, fast motors, the hardware level
(docs/suite.md, the ladder)."""


def law_of(name: str) -> str | None:
    """The analytic law a controller name of the evaluation runs (``paper``, ``tuned``,
    ``pd:kfri``, ``tuned-geometric``, ...), or None for a learned policy."""
    base = name.split(":", 1)[0]
    if base in ("paper", "tuned"):
        return "paper"
    base = base.removeprefix("tuned-")
    return base if base in ("pd", "geometric") else None


def _best_per_law(block: Mapping) -> dict[str, tuple[str, Mapping]]:
    """Per law, its controller of the highest survival, ties broken by the lower mean
    position RMSE (its best estimator and gains on the level). The oracle estimator
    (``d_hat = d``, privileged) is left out: the ladder compares what could be flown."""
    best: dict[str, tuple[tuple[float, float], str, Mapping]] = {}
    for name, c in block["controllers"].items():
        law = law_of(name)
        if law is None or name.endswith(":oracle"):
            continue
        rmse = c["mean"]["pos_rmse_cm"]["estimate"]
        key = (c["terminated"]["estimate"], math.inf if rmse is None else rmse)
        if law not in best or key < best[law][0]:
            best[law] = (key, name, c)
    return {law: (name, c) for law, (_, name, c) in best.items()}


def fig_ladder(summary: Mapping, path: str | Path) -> Path | None:
    """Survival (with its Wilson interval) and mean steady-state position RMSE of each
    analytic law, its best controller per level, across the :data:`LADDER` levels present in
    an evaluation summary; None when fewer than two are."""
    scen = summary["scenarios"]
    levels = [lv for lv in LADDER if lv in scen]
    if len(levels) < 2:
        return None
    best = {lv: _best_per_law(scen[lv]) for lv in levels}
    laws = [law for law in ("paper", "pd", "geometric") if any(law in b for b in best.values())]
    colour = controller_colours(laws)
    fig, (ax_s, ax_r) = plt.subplots(1, 2, figsize=(10, 3.6))
    x = np.arange(len(levels))
    for j, law in enumerate(laws):
        dx = (j - (len(laws) - 1) / 2) * 0.08
        surv, lo, hi, rmse = [], [], [], []
        for lv in levels:
            if law not in best[lv]:
                surv.append(np.nan), lo.append(np.nan), hi.append(np.nan), rmse.append(np.nan)
                continue
            t = best[lv][law][1]["terminated"]
            surv.append(1 - t["estimate"])
            lo.append(1 - t["hi"])
            hi.append(1 - t["lo"])
            r = best[lv][law][1]["mean"]["pos_rmse_cm"]["estimate"]
            rmse.append(np.nan if r is None else r)
        surv, lo, hi = np.array(surv), np.array(lo), np.array(hi)
        ax_s.errorbar(x + dx, 100 * surv, yerr=100 * np.vstack([surv - lo, hi - surv]),
                      fmt="o-", color=colour[law], capsize=3, ms=5, label=law)
        ax_r.plot(x + dx, rmse, "o-", color=colour[law], ms=5, label=law)
    ax_s.set_ylabel("episodes flown to the end (%)", fontsize=9)
    ax_s.set_ylim(-5, 105)
    ax_r.set_ylabel("position RMSE over [t_a, T] (cm), survivors", fontsize=9)
    ax_r.set_yscale("log")
    for ax in (ax_s, ax_r):
        ax.set_xticks(x, levels, fontsize=8)
        ax.grid(True, lw=0.3, alpha=0.6)
        ax.legend(fontsize=8)
    fig.suptitle("The ladder: each law's best controller per level (estimator and gains)",
                 fontsize=10)
    return _save(fig, path, (0, 0, 1, 0.93))


def fig_training_curves(records: Mapping[str, Mapping], path: str | Path) -> Path:
    """Learning curves of training runs: the mean episode length (s) and return of the last
    100 rollout episodes against agent steps, one line per run (``records``: label to a
    ``train.json`` record with its ``curve``, :func:`uam_gym.training.train.read_curve`), a
    dotted line where a curriculum stage ends."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    colours = controller_colours(records)
    for name, rec in records.items():
        c = rec.get("curve") or {}
        if not c.get("steps"):
            continue
        steps = np.asarray(c["steps"], float) / 1e6
        from uam_gym import _core

        kw = rec.get("hyperparameters", {}).get("env_kwargs", {})
        period = float(kw.get("agent_period", _core.AgentConfig({}).agent_period))
        axes[0].plot(steps, np.asarray(c["ep_len_mean"]) * period, color=colours[name],
                     lw=1.2, label=name)
        axes[1].plot(steps, c["ep_rew_mean"], color=colours[name], lw=1.2)
        done = 0
        for stage in rec.get("curriculum", []):
            done += int(stage["timesteps"])
            for ax in axes:
                ax.axvline(done / 1e6, color=colours[name], lw=0.8, ls=":")
    axes[0].set_ylabel("episode length (s), mean of the last 100")
    axes[1].set_ylabel("episode return, mean of the last 100")
    for ax in axes:
        ax.set_xlabel("agent steps (millions)")
    return _finish(fig, axes, Path(path), "Training curves (rollout episodes)")
