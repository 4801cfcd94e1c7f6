"""``uam-gym reproduce``: the paper's comparison by the Rust core, then its figures.

The numbers come from ``uam_gym._core.reproduce``, the library code behind the core's
``uam-reproduce`` binary, so ``summary.json``, the per-estimator CSV traces and ``table_i.md``
(ours beside the paper's Table I) are exactly the Rust reproduction's, from an installed wheel
with no Rust toolchain. This module only adds the PNG figures drawn from those traces.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from uam_gym import _core
from uam_gym.evaluation import figures


def run(
    out: str | os.PathLike[str],
    estimators: Sequence[str] = ("kfri", "tsk", "none", "oracle"),
    duration: float | None = None,
    s_hold: float | None = None,
    post_ta: str | None = None,
    scenario: str | os.PathLike[str] | Mapping[str, Any] | None = None,
    figure_estimators: Sequence[str] = ("kfri", "tsk"),
    quiet: bool = False,
) -> dict:
    """Runs the reproduction into ``out`` and draws its figures; returns ``summary.json``.

    ``scenario`` is a scenario dict or the path of a TOML/JSON file (default: the paper's).
    Figures are drawn for those of ``figure_estimators`` that ran (the paper's pair by default:
    the diverging ``none`` run would swamp every axis), or for all that ran if none of them did.
    """
    out = Path(out)
    result = _core.reproduce(
        str(out),
        duration=None if duration is None else float(duration),
        s_hold=None if s_hold is None else float(s_hold),
        post_ta=post_ta,
        estimators=list(estimators),
        scenario=dict(scenario) if isinstance(scenario, Mapping) else scenario,
    )
    if not quiet:
        for line in result["report"]:
            print(line)
        print(f"wrote {out / 'summary.json'}")
    summary = result["summary"]
    t_a = summary["meta"]["scenario"]["controller"]["t_a"]
    names = [e for e in figure_estimators if e in estimators] or list(estimators)
    # Drawn from the CSVs just written (nine digits) rather than the returned arrays, so the
    # figures are exactly those DIR's traces give.
    traces = {e: figures.read_trace(out / f"{e}.csv") for e in names}
    paths = figures.reproduction_figures(traces, out, t_a)
    if not quiet:
        for p in paths:
            print(f"wrote {p}")
        if result["table_i"] is not None:
            print(f"wrote {out / 'table_i.md'}")
    return summary
