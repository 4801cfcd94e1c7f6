"""``uam-gym reproduce``: the paper's comparison by the Rust reproduction, then its figures.

The numbers come from the core's own ``uam-reproduce`` binary (the same code path as the
README's ``cargo run --release --bin uam-reproduce``), so ``summary.json``, the per-estimator
CSV traces and ``table_i.md`` (ours beside the paper's Table I) are exactly the Rust
reproduction's; this module only adds the PNG figures drawn from those traces.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

from uam_gym import figures

REPO = Path(__file__).resolve().parent.parent
"""The source checkout this package was installed from (editable installs)."""


class ReproduceError(RuntimeError):
    """The Rust reproduction could not be run."""


def _command(extra: Sequence[str]) -> list[str]:
    """The ``uam-reproduce`` command: a built binary if ``UAM_REPRODUCE_BIN`` names one, else
    ``cargo run --release`` in the source checkout."""
    exe = os.environ.get("UAM_REPRODUCE_BIN")
    if exe:
        return [exe, *extra]
    manifest = REPO / "rust_env" / "Cargo.toml"
    cargo = shutil.which("cargo")
    if not manifest.is_file() or cargo is None:
        raise ReproduceError(
            "uam-gym reproduce runs the core's uam-reproduce binary: it needs a source checkout "
            f"(looked for {manifest}) and cargo on PATH, or UAM_REPRODUCE_BIN set to a built "
            "uam-reproduce"
        )
    return [cargo, "run", "--quiet", "--release", "--manifest-path", str(manifest),
            "--bin", "uam-reproduce", "--", *extra]


def run(
    out: str | Path,
    estimators: Sequence[str] = ("kfri", "tsk", "none", "oracle"),
    duration: float | None = None,
    s_hold: float | None = None,
    post_ta: str | None = None,
    scenario: str | Path | None = None,
    figure_estimators: Sequence[str] = ("kfri", "tsk"),
    quiet: bool = False,
) -> dict:
    """Runs the reproduction into ``out`` and draws its figures; returns ``summary.json``.

    Figures are drawn for those of ``figure_estimators`` that ran (the paper's pair by default:
    the diverging ``none`` run would swamp every axis), or for all that ran if none of them did.
    """
    out = Path(out)
    extra = ["--out", str(out), "--estimators", ",".join(estimators)]
    if duration is not None:
        extra += ["--duration", repr(float(duration))]
    if s_hold is not None:
        extra += ["--s-hold", repr(float(s_hold))]
    if post_ta is not None:
        extra += ["--post-ta", post_ta]
    if scenario is not None:
        extra += ["--scenario", str(scenario)]
    proc = subprocess.run(_command(extra), capture_output=True, text=True, check=False)
    if not quiet and proc.stdout:
        sys.stdout.write(proc.stdout)
    if proc.returncode != 0:
        raise ReproduceError(f"uam-reproduce failed ({proc.returncode}): {proc.stderr.strip()}")
    summary = json.loads((out / "summary.json").read_text())
    t_a = summary.get("meta", {}).get("scenario", {}).get("controller", {}).get("t_a")
    names = [e for e in figure_estimators if e in estimators] or list(estimators)
    traces = {e: figures.read_trace(out / f"{e}.csv") for e in names}
    paths = figures.reproduction_figures(traces, out, t_a)
    if not quiet:
        for p in paths:
            print(f"wrote {p}")
        if (out / "table_i.md").is_file():
            print(f"wrote {out / 'table_i.md'}")
    return summary
