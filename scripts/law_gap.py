"""The residual authority each hardware level needs: the gap between a level's flying
analytic law and the paper's law along the surviving episodes flown by the former
(``_core.law_gap``: the laws' ``h + G + M a - d_hat`` at the same measured state). The
flying law is the one of the default PD (no estimate), the shipped ``tuned-pd`` and
``tuned-geometric`` (with their estimators) that survives most seeds. Prints, per level and
channel, the RMS, the 95th percentile (the largest over seeds) and the maximum of
``|tau_law - tau_paper|`` over the control updates, and the authority that covers the 95th
percentile (rounded up to two significant digits, at least the default): what
``LEVEL_AUTHORITY`` (``rust_env/src/agent/env.rs``) holds where it is finite.

Before ``t_a`` the paper's gains ``rho / (t_a - t)`` grow without bound on any state that
is not the paper's own converging one, so the whole-episode gap (``--window all``) is not
a residual any actuator could apply; the default measures ``[t_a, T]``.

    PYTHONPATH=. python scripts/law_gap.py --seeds 1000-1009
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from uam_gym import _core, baselines
from uam_gym._config import STATES, t_a
from uam_gym.evaluation.controllers import _tuned_estimator, load_tuned, tuned_scenario

LEVELS = ("actuated", "realistic", "underactuated", "hard")


def candidates(level: str) -> list[tuple[str, object]]:
    """The level's analytic laws other than the paper's, as labels and scenarios: the
    default PD (no estimate, as ``evaluate``'s ``pd``) and the shipped tuned laws."""
    out: list[tuple[str, object]] = [
        ("pd", _core.Scenario(level, {"controller": {"law": "pd"}, "estimator": {"kind": "none"}}))]
    have = baselines.for_level(level)
    for method in ("tuned-pd", "tuned-geometric"):
        if method in have:
            path = have[method][0][1]
            law, gains = load_tuned(path)
            sc = tuned_scenario(level, gains, law)
            sc["estimator"]["kind"] = _tuned_estimator(path)
            out.append((method, sc))
    return out


def round_up(x: float) -> float:
    """``x`` rounded up to two significant digits."""
    if x <= 0:
        return 0.0
    e = math.floor(math.log10(x)) - 1
    return math.ceil(x / 10**e) * 10**e


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", default="1000-1009", help="a range A-B (inclusive)")
    ap.add_argument("--window", choices=("all", "steady"), default="steady",
                    help="the updates measured: the whole episode, or [t_a, T] (the "
                         "benchmark's RMSE window; default)")
    args = ap.parse_args()
    lo, hi = (int(v) for v in args.seeds.split("-"))
    for level in LEVELS:
        # The law that survives most of the seeds flies the measured episodes; only its
        # surviving episodes count (a diverging state makes any two laws' commands differ
        # without bound).
        from_t = t_a(level) if args.window == "steady" else 0.0
        runs = [(label, [_core.law_gap(sc, seed, "paper", from_t) for seed in range(lo, hi + 1)])
                for label, sc in candidates(level)]
        label, gaps = max(runs, key=lambda r: sum(g["terminated"] is None for g in r[1]))
        ends = [g["terminated"] for g in gaps]
        kept = [g for g in gaps if g["terminated"] is None]
        if not kept:
            print(f"## {level}: no analytic law survives seeds {lo}-{hi}\n")
            continue
        n = sum(g["updates"] for g in kept)
        rms = np.sqrt(sum(np.square(g["rms"]) * g["updates"] for g in kept) / n)
        mx = np.max([g["max"] for g in kept], axis=0)
        q = np.max([g["p95"] for g in kept], axis=0)
        auth = [max(round_up(v), d) for v, d in zip(q, _core.DEFAULT_AUTHORITY, strict=True)]
        died = sum(e is not None for e in ends)
        print(f"## {level}: {label} against paper, seeds {lo}-{hi}, t >= {from_t:g} s "
              f"({n} updates of the {len(kept)} surviving episodes; {died} terminated)")
        print("| channel | RMS | p95 (largest over seeds) | max | authority |")
        print("|---|---|---|---|---|")
        for k, name in enumerate(STATES):
            print(f"| {name} | {rms[k]:.3g} | {q[k]:.3g} | {mx[k]:.3g} | {auth[k]:g} |")
        print(f"authority {level}: {auth}\n")


if __name__ == "__main__":
    main()
