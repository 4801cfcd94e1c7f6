"""The README's Quickstart runs as printed (its PPO line included) and logs episode stats; its
headline results are quoted from the generated table."""

from __future__ import annotations

import re
import time
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def quickstart() -> str:
    text = README.read_text()
    section = text[text.index("## Quickstart") :]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_quickstart_runs_and_ppo_logs_ep_rew_mean(capsys):
    code = quickstart()
    assert "VecMonitor(" in code and ".learn(10_000)" in code
    t0 = time.perf_counter()
    exec(compile(code, str(README), "exec"), {"__name__": "readme"})
    elapsed = time.perf_counter() - t0
    out = capsys.readouterr().out
    # PPO's table: episodes of 500 steps ended during the 10,240 steps and were logged.
    assert re.search(r"ep_rew_mean\s*\|\s*-?\d", out)
    assert re.search(r"total_timesteps\s*\|\s*10240\b", out)
    print(f"quickstart: {elapsed:.1f} s")


def _table(text: str, first_header: str) -> tuple[list[str], list[list[str]]]:
    """The markdown table whose header row starts with `first_header`: its header and rows."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"| {first_header} |"))
    cells = [[c.strip() for c in line.strip().strip("|").split("|")]
             for line in lines[start:] if line.startswith("|")]
    end = next((i for i, line in enumerate(lines[start:]) if not line.startswith("|")), None)
    cells = cells[: end] if end is not None else cells
    return cells[0], cells[2:]


def test_the_readme_results_are_rows_of_the_generated_table():
    """The README quotes docs/results/evaluate/table.md, never edits it: each headline row is that
    table's row (same level and controller) in the columns the README keeps."""
    generated = (README.parent / "docs" / "results" / "evaluate" / "table.md").read_text()
    gen_header, gen_rows = _table(generated, "level")
    text = README.read_text()
    header, rows = _table(text[text.index("## Results"):], "level")
    by_key = {(r[0], r[1]): dict(zip(gen_header, r, strict=True)) for r in gen_rows}
    assert rows, "the README's results table is empty"
    for row in rows:
        assert (row[0], row[1]) in by_key, f"{row[0]} {row[1]} is no row of table.md"
        want = [by_key[(row[0], row[1])][h] for h in header]
        assert row == want, f"README row {row} differs from table.md's {want}"
