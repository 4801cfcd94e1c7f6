"""The evaluation's summary and tables: ``summary.json``, ``summary.md``, ``table.md``,
``table.csv``, ``table.json``, the per-episode ``episodes.csv`` / ``episodes.json`` and the
figures (:func:`write`).

The summary (:func:`summarize`) gives means with 95 % t-intervals and, against a reference
controller, paired differences with their intervals (:mod:`uam_gym.evaluation.stats`), and the
protocol of Agarwal et al. (2021): the interquartile mean (IQM) of the steady-state RMSEs with
stratified bootstrap intervals over (training seed × test episode), the probability of
improvement over the reference, the termination rate with its Wilson interval, and performance
profiles (:func:`table`, ``profiles.png``).

**Terminated episodes.** The means and paired differences leave a terminated episode's RMSE
out (it is counted in *terminated*, and ``(n=k)`` marks a survivors' mean); the protocol
instead scores it +inf, the worst possible: it ranks below every episode that ran to
the end (IQM, probability of improvement: two terminated episodes tie), and it is below no
threshold of a performance profile. Nothing is dropped.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from uam_gym._config import STATES
from uam_gym.evaluation import stats

SUMMARY_COLUMNS = (
    ("pos_rmse_cm", "pos. RMSE (cm)", 3),
    ("att_rmse_rad", "att. RMSE (rad)", 4),
    ("joint_rmse_rad", "joint RMSE (rad)", 4),
    ("peak_pos_after_ta_cm", "peak pos. after t_a (cm)", 2),
    ("peak_joint_after_ta_rad", "peak joint after t_a (rad)", 3),
    ("effort_force_rms_N", "force RMS (N)", 2),
    ("effort_torque_rms_Nm", "torque RMS (N m)", 3),
)
MORE_COLUMNS = (
    ("max_abs_eps1_at_ta", "max |eps1| at t_a (m, rad)", 4),
    ("convergence_time_s", "convergence time (s; episodes that settle)", 2),
    ("estimation_rmse_force_N", "estimation RMSE, force (N)", 2),
    ("rules_added", "rules added", 1),
    ("return", "return", 1),
)
DIFF_COLUMNS = ("pos_rmse_cm", "att_rmse_rad", "joint_rmse_rad", "peak_pos_after_ta_cm",
                "effort_force_rms_N")


PROTOCOL_KEYS = (("pos_rmse_cm", "pos. RMSE (cm)", 3), ("joint_rmse_rad", "joint RMSE (rad)", 4))
"""The scores of the protocol (IQM, probability of improvement, performance profiles)."""
ACTUATION_KEYS = (("actuator_saturation_fraction", "saturated", 3),
                  ("rotor_power_proxy", "rotor power proxy", 1))


def _matrix(rows: Sequence[Mapping[str, Any]], controller: str, scenario: str, key: str,
            seeds: Sequence[int]) -> tuple[list[str], np.ndarray]:
    """``key`` of ``controller`` on ``scenario``: its members (training seeds) and a
    ``(members, seeds)`` array, NaN where a seed has no row."""
    mine = [r for r in rows if r["controller"] == controller and r["scenario"] == scenario]
    members = list(dict.fromkeys(r.get("member", "") for r in mine))
    col = {s: k for k, s in enumerate(seeds)}
    out = np.full((len(members), len(seeds)), math.nan)
    for r in mine:
        out[members.index(r.get("member", "")), col[r["seed"]]] = r[key]
    return members, out


def _scores(rows: Sequence[Mapping[str, Any]], controller: str, scenario: str, key: str,
            seeds: Sequence[int]) -> np.ndarray:
    """The protocol's scores: ``key`` with a terminated episode as +inf (the worst)."""
    _, v = _matrix(rows, controller, scenario, key, seeds)
    _, term = _matrix(rows, controller, scenario, "terminated", seeds)
    return np.where(term == 1, math.inf, v)


def _ran(*mats: np.ndarray) -> np.ndarray:
    """The seeds (columns) on which every row of every matrix has an episode (NaN: none)."""
    return np.logical_and.reduce([~np.isnan(m).any(axis=0) for m in mats])


def _per_seed(m: np.ndarray) -> np.ndarray:
    """The mean over members (rows) of the finite values per seed; NaN where none is."""
    ok = np.isfinite(m)
    n = ok.sum(axis=0)
    total = np.where(ok, m, 0.0).sum(axis=0)
    return np.where(n > 0, total / np.maximum(n, 1), math.nan)


def summarize(rows: Sequence[Mapping[str, Any]], reference: str, seed: int = 0) -> dict[str, Any]:
    """Per level and controller: means with 95 % t-intervals and paired differences (absolute,
    t-interval; relative, seeded bootstrap) against ``reference`` on the same seeds, as
    before the protocol; and the protocol (``"protocol"``): the termination rate with its
    Wilson interval, the IQM of the position and joint steady-state RMSE with its stratified
    bootstrap interval (and each training seed's own IQM), the probability of improvement
    over ``reference`` with its interval, and the means of the actuation figures.

    A controller of several training seeds (members) enters the means and paired differences
    with every (member, seed) episode, each paired with the reference's episode of that seed
    (its mean over members, if it has several); the protocol's statistics treat the members
    as strata (:func:`uam_gym.evaluation.stats.stratified_bootstrap`)."""
    out: dict[str, Any] = {"reference": reference, "confidence": stats.CONFIDENCE,
                           "scenarios": {}}
    names = list(dict.fromkeys(r["controller"] for r in rows))
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for r in rows:  # each (controller, level) once, not a scan of every row per figure
        groups.setdefault((r["controller"], r["scenario"]), []).append(r)
    for sc in dict.fromkeys(r["scenario"] for r in rows):
        seeds = sorted({r["seed"] for r in rows if r["scenario"] == sc})
        here = [n for n in names if (n, sc) in groups]
        if reference not in here:
            raise ValueError(f"reference {reference!r} has no episode on {sc!r}")
        per: dict[str, Any] = {}
        for name in here:
            members, _ = _matrix(groups[name, sc], name, sc, "terminated", seeds)
            k_rows = len(members)

            def col(key: str, _name: str = name, _sc: str = sc, _seeds=seeds) -> np.ndarray:
                return _matrix(groups[_name, _sc], _name, _sc, key, _seeds)[1].ravel()

            def ref(key: str, _sc: str = sc, _seeds=seeds, _k: int = k_rows) -> np.ndarray:
                # the reference's per-seed value, once per member of the controller
                m = _matrix(groups[reference, _sc], reference, _sc, key, _seeds)[1]
                return np.tile(_per_seed(m), _k)

            term = col("terminated")
            n = int(np.isfinite(term).sum())
            entry: dict[str, Any] = {
                "n": n,
                "members": members,
                "terminated": stats.proportion_ci(int(np.nansum(term)), n).as_dict(),
                "settled_by_ta": stats.proportion_ci(int(np.nansum(col("settled_by_ta"))),
                                                     n).as_dict(),
                "mean": {},
                "diff_vs_reference": {},
                "relative_vs_reference": {},
            }
            keys = [k for k, _, _ in SUMMARY_COLUMNS] + [f"ss_rmse_{s}" for s in STATES] + [
                k for k, _, _ in MORE_COLUMNS]
            for key in keys:
                entry["mean"][key] = stats.mean_ci(col(key)).as_dict()
            if name != reference:
                for key in [*DIFF_COLUMNS, *(f"ss_rmse_{s}" for s in STATES)]:
                    a, b = col(key), ref(key)
                    entry["diff_vs_reference"][key] = stats.paired_difference(a, b).as_dict()
                    entry["relative_vs_reference"][key] = stats.paired_relative_change(
                        a, b, seed=seed).as_dict()
                ref_term = _matrix(groups[reference, sc], reference, sc, "terminated", seeds)[1]
                entry["terminations_vs_reference"] = int(np.nansum(term)) - int(
                    np.nansum(ref_term)) * k_rows
            proto: dict[str, Any] = {"iqm": {}, "iqm_per_member": {}, "poi_vs_reference": {}}
            for key, _, _ in PROTOCOL_KEYS:
                x = _scores(groups[name, sc], name, sc, key, seeds)
                # the protocol's strata share their test episodes: the seeds every member ran
                proto["iqm"][key] = stats.iqm_ci(x[:, _ran(x)], seed=seed).as_dict()
                proto["iqm_per_member"][key] = dict(zip(
                    members, (stats.iqm(r[~np.isnan(r)]) for r in x), strict=True))
                if name != reference:
                    y = _scores(groups[reference, sc], reference, sc, key, seeds)
                    both = _ran(x, y)
                    proto["poi_vs_reference"][key] = stats.poi_ci(x[:, both], y[:, both],
                                                                  seed=seed).as_dict()
            for key, _, _ in ACTUATION_KEYS:
                proto[key] = stats.mean_ci(col(key)).as_dict()
            # How long the episodes lasted: where every controller terminates (P(better)
            # ties at 1/2), the time to termination still ranks them.
            lasted = col("t_end")
            lasted = lasted[np.isfinite(lasted)]
            q1, med, q3 = (np.percentile(lasted, [25, 50, 75]) if lasted.size
                           else (math.nan,) * 3)
            proto["lasted_s"] = {"estimate": float(med), "lo": float(q1), "hi": float(q3),
                                 "n": int(lasted.size), "what": "median [Q1, Q3]"}
            if name != reference:
                # The paired ranking by time lasted (the longer, the better: scores -t_end).
                _, x = _matrix(groups[name, sc], name, sc, "t_end", seeds)
                _, y = _matrix(groups[reference, sc], reference, sc, "t_end", seeds)
                both = _ran(x, y)
                proto["poi_lasted_vs_reference"] = stats.poi_ci(-x[:, both], -y[:, both],
                                                                seed=seed).as_dict()
            entry["protocol"] = proto
            per[name] = entry
        out["scenarios"][sc] = {"seeds": seeds, "controllers": per}
    return out


def _iv(d: Mapping[str, Any], digits: int = 4, percent: bool = False,
        total: int | None = None) -> str:
    """An interval cell; ``(n=k)`` is appended when it stands on fewer than ``total`` episodes
    (the others terminated)."""
    text = stats.Interval(d["estimate"], d["lo"], d["hi"], d["n"]).format(digits, percent)
    if total is not None and 0 < d["n"] < total:
        text += f" (n={d['n']})"
    return text


def markdown(summary: Mapping[str, Any], rows: Sequence[Mapping[str, Any]],
             command: str | None = None) -> str:
    """The summary tables as markdown."""
    ref = summary["reference"]
    specs = {r["controller"]: r["spec"] for r in rows}
    lines: list[str] = []
    if command:
        lines += [f"Generated by `{command}`.", ""]
    lines += [
        f"Reference: **{ref}**. Means over episodes with 95 % Student-t intervals; paired "
        "differences are per seed against the reference (t-interval on the mean difference; "
        "relative change `mean(a)/mean(b) - 1` with a seeded paired-bootstrap percentile "
        "interval). Steady-state figures are over `[t_a, T]` and only for episodes that ran "
        "to the end (a terminated episode counts in *terminated*; `(n=k)` marks a figure that "
        "stands on the k episodes, or pairs, that did, so it is biased toward the survivors). "
        "Group RMSEs are the "
        "Euclidean norms of the per-state RMSEs (cm for position, rad otherwise).",
        "",
        "| controller | spec |",
        "|---|---|",
    ]
    lines += [f"| {n} | `{s}` |" for n, s in specs.items()]
    for sc, block in summary["scenarios"].items():
        ctrls = block["controllers"]
        nseeds = len(block["seeds"])
        single = nseeds == 1
        lines += ["", f"## Scenario `{sc}` ({nseeds} episode{'s' if nseeds != 1 else ''}"
                  f"{', seeds ' + _seed_text(block['seeds']) if not single else ''})", ""]
        head = ["controller", "terminated", "settled by t_a"] + [h for _, h, _ in SUMMARY_COLUMNS]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for name, e in ctrls.items():
            t = e["terminated"]
            s = e["settled_by_ta"]
            cells = [name, f"{round(t['estimate'] * t['n'])}/{t['n']}",
                     f"{round(s['estimate'] * s['n'])}/{s['n']}"]
            cells += [_iv(e["mean"][k], d, total=e["n"]) for k, _, d in SUMMARY_COLUMNS]
            lines.append("| " + " | ".join(cells) + " |")
        lines += ["", "Steady-state RMSE per state (cm for x, y, z; rad otherwise):", ""]
        head = ["controller", *STATES]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for name, e in ctrls.items():
            cells = [name] + [_iv(e["mean"][f"ss_rmse_{s}"], 3 if s in STATES[:3] else 4,
                                  total=e["n"]) for s in STATES]
            lines.append("| " + " | ".join(cells) + " |")
        lines += ["", "The other docs/model.md §7 figures (estimation RMSE: norm over x, y, z "
                  "of the whole run's per-channel RMSE; return: the environment's default "
                  "reward):", ""]
        head = ["controller"] + [h for _, h, _ in MORE_COLUMNS]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for name, e in ctrls.items():
            cells = [name] + [_iv(e["mean"][k], d, total=e["n"]) for k, _, d in MORE_COLUMNS]
            lines.append("| " + " | ".join(cells) + " |")
        others = [n for n in ctrls if n != ref]
        if others and not single:
            lines += ["", f"Paired difference against **{ref}** (negative = lower than the "
                      "reference), absolute and relative:", ""]
            head = ["controller", "Δ terminated"] + [
                f"Δ {dict((k, h) for k, h, _ in SUMMARY_COLUMNS)[k]}" for k in DIFF_COLUMNS
            ] + ["rel. pos. RMSE", "rel. joint RMSE"]
            lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
            for name in others:
                e = ctrls[name]
                digits = dict((k, d) for k, _, d in SUMMARY_COLUMNS)
                cells = [name, f"{e['terminations_vs_reference']:+d}"]
                cells += [_iv(e["diff_vs_reference"][k], digits[k], total=e["n"])
                          for k in DIFF_COLUMNS]
                cells += [_iv(e["relative_vs_reference"][k], percent=True, total=e["n"])
                          for k in ("pos_rmse_cm", "joint_rmse_rad")]
                lines.append("| " + " | ".join(cells) + " |")
            lines += ["", "Relative change of the steady-state RMSE per state against "
                      f"**{ref}** (bootstrap 95 % interval):", ""]
            head = ["controller", *STATES]
            lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
            for name in others:
                e = ctrls[name]
                cells = [name] + [_iv(e["relative_vs_reference"][f"ss_rmse_{s}"], percent=True,
                                      total=e["n"]) for s in STATES]
                lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


TABLE_COLUMNS = ("level", "controller", "training seeds", "episodes", "terminated",
                 "lasted (s)", "P(lasts longer)", "pos. RMSE IQM (cm)", "joint RMSE IQM (rad)",
                 "P(better pos.)", "P(better joint)", "saturated", "rotor power proxy")


SPREAD_COLUMN = "pos. RMSE IQM per training seed"
"""Shown when a controller has several training seeds: the spread the bootstrap leaves out."""


def _cell(d: Mapping[str, Any] | None, digits: int, total: int | None = None) -> str:
    """An interval cell of the table; "—" where the figure does not exist (no reference to
    compare with, no actuation model); an infinite IQM or bound is "∞"."""
    if d is None or d["n"] == 0 or d["estimate"] is None or (
            isinstance(d["estimate"], float) and math.isnan(d["estimate"])):
        return "—"
    return _iv(d, digits, total=total)


def table(summary: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The table across levels × controllers, one record per cell row: the protocol's figures
    of :func:`summarize` (intervals as dicts) plus the markdown cell of each."""
    ref = summary["reference"]
    out = []
    for sc, block in summary["scenarios"].items():
        for name, e in block["controllers"].items():
            p = e["protocol"]
            t = e["terminated"]
            k = round(t["estimate"] * t["n"]) if t["n"] else 0
            rec: dict[str, Any] = {
                "level": sc, "controller": name, "members": e["members"], "episodes": e["n"],
                "terminated": t, "terminated_count": k, "lasted": p["lasted_s"],
                "poi_lasted": p.get("poi_lasted_vs_reference"),
                "pos_rmse_iqm": p["iqm"]["pos_rmse_cm"],
                "joint_rmse_iqm": p["iqm"]["joint_rmse_rad"],
                "poi_pos": p["poi_vs_reference"].get("pos_rmse_cm"),
                "poi_joint": p["poi_vs_reference"].get("joint_rmse_rad"),
                "saturation": p["actuator_saturation_fraction"],
                "rotor_power": p["rotor_power_proxy"],
                "pos_rmse_iqm_per_member": p["iqm_per_member"]["pos_rmse_cm"],
                "joint_rmse_iqm_per_member": p["iqm_per_member"]["joint_rmse_rad"],
            }
            rate = stats.Interval(t["estimate"], t["lo"], t["hi"], t["n"])
            rec["cells"] = dict(zip(TABLE_COLUMNS, [
                f"`{sc}`", name if name != ref else f"**{name}** (reference)",
                ", ".join(m for m in e["members"] if m) or "—", str(e["n"]),
                f"{k}/{t['n']} · {rate.format(percent=True)}" if t["n"] else "—",
                _cell(rec["lasted"], 3) if k else "all", _cell(rec["poi_lasted"], 2),
                _cell(rec["pos_rmse_iqm"], 3), _cell(rec["joint_rmse_iqm"], 4),
                _cell(rec["poi_pos"], 2), _cell(rec["poi_joint"], 2),
                _cell(rec["saturation"], 3, e["n"]), _cell(rec["rotor_power"], 1, e["n"]),
            ], strict=True))
            per = rec["pos_rmse_iqm_per_member"]
            rec["cells"][SPREAD_COLUMN] = " / ".join(
                stats.Interval(v, math.nan, math.nan, 1).format(3) for v in per.values()
            ) if len(per) > 1 else "—"
            out.append(rec)
    return out


def table_markdown(summary: Mapping[str, Any], command: str | None = None) -> str:
    """:func:`table` as markdown, with what each column means."""
    ref = summary["reference"]
    lines = [f"Generated by `{command}`.", ""] if command else []
    lines += [
        f"Per level, every controller on the same test episodes (paired by seed) against "
        f"**{ref}**. *terminated*: count, rate and 95 % Wilson interval. *RMSE IQM*: "
        "interquartile mean of the steady-state RMSE over `[t_a, T]` across every training "
        "seed's test episodes, with a 95 % stratified bootstrap interval (percentile, 2000 "
        "resamples of the test episodes, the training seeds as strata); a terminated episode "
        "is the worst score (+inf), so it is never dropped and an IQM is ∞ once more than a "
        "quarter of the episodes terminated. *P(better)*: probability that the controller's "
        "RMSE is lower than the reference's on the same test episode (ties, e.g. both "
        "terminated, count 1/2), with its bootstrap interval. *lasted*: median [first, third "
        "quartile] of the time the episodes lasted, s (\"all\": none terminated); *P(lasts "
        "longer)*: probability that the controller's episode lasts longer than the "
        "reference's on the same test seed (ties, e.g. both to the end, 1/2), with its "
        "bootstrap interval: the ranking where every controller terminates. "
        "*saturated*: mean share of the allocation's updates that saturated (every episode); "
        "*rotor power proxy*: mean of "
        "`Σ f_i^1.5` (N^1.5) over the episodes that ran to the end; — on the ideal plant, "
        "which has no rotors. `paper` is one deterministic run: no interval.",
    ]
    recs = table(summary)
    cols = list(TABLE_COLUMNS)
    if any(len(r["members"]) > 1 for r in recs):
        cols.insert(cols.index("pos. RMSE IQM (cm)") + 1, SPREAD_COLUMN)
        lines[-1] += (" *per training seed*: each seed's own IQM (the interval resamples test "
                      "episodes, not training seeds).")
    lines += ["", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for rec in recs:
        lines.append("| " + " | ".join(rec["cells"][c] for c in cols) + " |")
    return "\n".join(lines) + "\n"


def _table_csv(summary: Mapping[str, Any], path: Path) -> None:
    cols = ["level", "controller", "members", "episodes", "terminated_count"]
    ivs = ["terminated", "lasted", "poi_lasted", "pos_rmse_iqm", "joint_rmse_iqm", "poi_pos",
           "poi_joint", "saturation", "rotor_power"]
    head = cols + [f"{k}_{p}" for k in ivs for p in ("estimate", "lo", "hi")]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(head)
        for rec in table(summary):
            vals = [rec["level"], rec["controller"], " ".join(rec["members"]), rec["episodes"],
                    rec["terminated_count"]]
            for k in ivs:
                d = rec[k]
                vals += ["" if d is None else _csv_num(d[p]) for p in ("estimate", "lo", "hi")]
            w.writerow(vals)


def _csv_num(v: Any) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    return repr(float(v))


def _seed_text(seeds: Sequence[int]) -> str:
    s = list(seeds)
    if s == list(range(s[0], s[0] + len(s))):
        return f"{s[0]}-{s[-1]}"
    return ",".join(map(str, s))


def _plain(v: Any) -> Any:
    """JSON-ready: NaN (no such figure) is null, an infinite IQM or bound the string "inf"."""
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, Mapping):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    return v


def write(out: str | Path, rows: Sequence[Mapping[str, Any]], summary: Mapping[str, Any],
          command: str | None = None, figure: bool = True) -> list[Path]:
    """``episodes.csv`` (one flat row per episode), ``episodes.json`` (the same with the
    core's full metrics), ``summary.json``, ``summary.md``, the table across levels ×
    controllers (``table.md``, ``table.csv``, ``table.json``: :func:`table`), ``rmse.png`` and
    the performance profiles ``profiles.png`` into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    flat = [{k: v for k, v in r.items() if not k.startswith("_")} for r in rows]
    cols = list(flat[0]) if flat else []
    with open(out / "episodes.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for r in flat:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    records = [dict(f, metrics=r["_metrics"]) for f, r in zip(flat, rows, strict=True)]
    (out / "episodes.json").write_text(json.dumps(_plain(records), indent=1) + "\n")
    (out / "summary.json").write_text(json.dumps(_plain(summary), indent=1) + "\n")
    (out / "summary.md").write_text(markdown(summary, rows, command))
    (out / "table.md").write_text(table_markdown(summary, command))
    _table_csv(summary, out / "table.csv")
    recs = [{k: v for k, v in r.items() if k != "cells"} for r in table(summary)]
    doc = {"command": command, "reference": summary["reference"], "rows": recs}
    (out / "table.json").write_text(json.dumps(_plain(doc), indent=1) + "\n")
    paths = [out / n for n in ("episodes.csv", "episodes.json", "summary.json", "summary.md",
                               "table.md", "table.csv", "table.json")]
    if figure:
        from uam_gym.evaluation import figures

        paths.append(figures.fig_rmse_bars(summary, out / "rmse.png"))
        paths.append(figures.fig_performance_profiles(rows, out / "profiles.png"))
        paths.append(figures.fig_survival(rows, out / "survival.png"))
        ladder = figures.fig_ladder(summary, out / "ladder.png")
        if ladder is not None:
            paths.append(ladder)
    return paths
