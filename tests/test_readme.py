"""The README's Quickstart runs as printed (its PPO line included) and logs episode stats."""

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
