"""Learning curves of training runs as one figure: the mean length (s) and return of the
last 100 rollout episodes against agent steps (``fig_training_curves``). Each argument is
``LABEL=PATH``, PATH a ``train.json`` record (a run directory's, or a shipped policy's
``sN.json``); a record without its ``curve`` takes it from the tensorboard log beside it
(``read_curve`` of the record's folder), so runs trained before records kept curves draw too.

    PYTHONPATH=. python scripts/training_curves.py --out docs/results/learned/curves.png \\
        direct-ppo/s0=uam_gym/data/levels/realistic/direct-ppo/s0.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from uam_gym.evaluation.figures import fig_training_curves
from uam_gym.training.train import read_curve


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", metavar="LABEL=PATH")
    ap.add_argument("--out", required=True, help="PNG to write")
    args = ap.parse_args()
    records = {}
    for item in args.runs:
        label, sep, path = item.partition("=")
        if not sep:
            ap.error(f"{item!r}: expected LABEL=PATH")
        p = Path(path)
        rec = json.loads(p.read_text())
        if not (rec.get("curve") or {}).get("steps"):
            rec["curve"] = read_curve(p.parent)
        if not rec["curve"]["steps"]:
            ap.error(f"{path}: no curve in the record and no tensorboard log beside it")
        records[label] = rec
    print(f"wrote {fig_training_curves(records, args.out)}")


if __name__ == "__main__":
    main()
