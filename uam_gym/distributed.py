"""Seeded episodes on Ray: ``uam-gym evaluate --ray [ADDRESS]`` and ``uam-gym tune --ray``.

An evaluation is a list of jobs (a controller on a scenario over seeds). Each job's seeds are
cut into chunks and every chunk is one Ray task that runs
:func:`uam_gym.evaluation.run_episodes` on it: one Rust batch per task, the interpreter
released while the core steps. The chunks' episodes are put back in seed order, so the rows,
and every file written from them, are bit-identical to the local run whatever the chunk size
and the number of workers: an episode is fully determined by its seed and the Rust batch steps
its members independently (batch == single), and a policy acts in fixed blocks of rows
(:data:`uam_gym.evaluation.POLICY_BLOCK`) so its actions do not depend on which other
episodes share the batch.

Ray is imported only here, and only when a function of this module runs; without the extra
they raise :class:`MissingExtra`, one line naming it.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from uam_gym.evaluation import Controller

RAY_EXTRA = "pip install 'uam-gym[ray]'"

Job = tuple["Controller", str, list[int]]
"""A controller, a scenario and the seeds of its episodes (what ``evaluate`` runs)."""


class MissingExtra(RuntimeError):
    """Ray (or RLlib) is not installed: the message names the extra to install."""


def import_ray() -> Any:
    """The ``ray`` module, or :class:`MissingExtra` naming the extra."""
    try:
        import ray
    except ImportError as e:
        raise MissingExtra(f"--ray needs the ray extra ({RAY_EXTRA}): {e}") from None
    return ray


def init(address: str | None = None, num_cpus: int | None = None) -> Any:
    """Connects to the Ray cluster at ``address`` (``"auto"``, ``"HOST:6379"``,
    ``"ray://HOST:10001"``; ``None`` or ``""``: ``RAY_ADDRESS`` if set, else a new local Ray
    with ``num_cpus``), or keeps the connection this process already has. Returns ``ray``.

    Each task steps its Rust batch on as many threads as it has CPUs (``RAYON_NUM_THREADS``
    in the job's runtime environment): rayon would otherwise start one thread per core of the
    node in every task and oversubscribe it.
    """
    ray = import_ray()
    if not ray.is_initialized():
        ray.init(address=address or None, num_cpus=num_cpus, log_to_driver=False,
                 include_dashboard=False,
                 runtime_env={"env_vars": {"RAYON_NUM_THREADS": "1"}})
    return ray


def chunks(seeds: Sequence[int], size: int) -> list[list[int]]:
    """``seeds`` cut into consecutive chunks of ``size`` (the last may be shorter)."""
    if isinstance(size, bool) or not isinstance(size, int) or size < 1:
        raise ValueError(f"chunk size {size!r} is out of range: allowed integer >= 1")
    s = [int(x) for x in seeds]
    return [s[i:i + size] for i in range(0, len(s), size)]


def default_chunk_size(jobs: Sequence[Job], cpus: float) -> int:
    """About two chunks per CPU over all jobs (enough to balance a job that ends early
    against the others), at least 1 episode, at most 64."""
    total = sum(len(js) for _, _, js in jobs)
    return max(1, min(64, math.ceil(total / max(1.0, 2.0 * cpus))))


def run_chunk(controller: Controller, scenario: str, seeds: Sequence[int],
              max_episode_steps: int | None = None) -> tuple[list[dict[str, Any]], float]:
    """One Ray task: the episodes of ``seeds`` in one Rust batch, and its wall time (s)."""
    from uam_gym import evaluation

    t0 = time.perf_counter()
    eps = evaluation.run_episodes(controller, scenario, seeds, None, max_episode_steps)
    return eps, time.perf_counter() - t0


def run_jobs(
    jobs: Sequence[Job],
    address: str | None = None,
    chunk_size: int | None = None,
    progress: Callable[[int], None] | None = None,
    max_episode_steps: int | None = None,
) -> list[tuple[list[dict[str, Any]], float]]:
    """Every job's episodes as Ray tasks of ``chunk_size`` seeds (default:
    :func:`default_chunk_size`). Returns per job its episodes in seed order and the summed
    wall time of its tasks; ``progress`` is called with the agent steps of each finished
    chunk."""
    ray = init(address)
    from uam_gym._core import EPISODE_STEPS

    size = chunk_size or default_chunk_size(jobs, ray.cluster_resources().get("CPU", 1.0))
    task = ray.remote(num_cpus=1)(run_chunk)
    # One copy of each controller in the object store (an SB3 policy is ~1 MB), shared by
    # its tasks.
    refs: dict[int, Any] = {}
    pending: dict[Any, tuple[int, int, int]] = {}
    for j, (c, sc, js) in enumerate(jobs):
        if id(c) not in refs:
            refs[id(c)] = ray.put(c)
        for k, part in enumerate(chunks(js, size)):
            pending[task.remote(refs[id(c)], sc, part, max_episode_steps)] = (j, k, len(part))
    parts: dict[tuple[int, int], tuple[list[dict[str, Any]], float]] = {}
    waiting = list(pending)
    while waiting:
        done, waiting = ray.wait(waiting, num_returns=1)
        for ref in done:
            j, k, n = pending[ref]
            parts[j, k] = ray.get(ref)
            if progress is not None:
                progress(n * (max_episode_steps or EPISODE_STEPS))
    out = []
    for j in range(len(jobs)):
        keys = sorted(k for jj, k in parts if jj == j)
        eps = [e for k in keys for e in parts[j, k][0]]
        out.append((eps, sum(parts[j, k][1] for k in keys)))
    return out


# ---------------------------------------------------------------------------------------
# Scaling: python -m uam_gym.distributed [--address ADDRESS] [--episodes N] [--chunk-size K]


def _noop() -> None:
    return None


def _rayon_threads() -> str | None:
    return os.environ.get("RAYON_NUM_THREADS")


def _windowed(ray: Any, submit: Callable[[int], Any], n: int, window: int) -> list[Any]:
    """Runs ``submit(i)`` for ``i < n`` with at most ``window`` tasks in flight (``window``
    workers busy); returns the results in order."""
    refs: dict[Any, int] = {}
    out: list[Any] = [None] * n
    nxt = 0
    while nxt < n or refs:
        while nxt < n and len(refs) < window:
            refs[submit(nxt)] = nxt
            nxt += 1
        done, _ = ray.wait(list(refs), num_returns=1)
        for ref in done:
            out[refs.pop(ref)] = ray.get(ref)
    return out


def bench(address: str | None = None, episodes: int = 16, chunk_size: int = 4,
          workers: Sequence[int] = (1, 2), scenario: str = "randomized",
          cores: Sequence[int] = (16, 64, 256, 1024), repeat: int = 3) -> dict[str, Any]:
    """Measures the Ray task overhead per chunk and the throughput with each number of
    ``workers`` (at most that many chunks in flight; the best of ``repeat`` runs), then
    projects ``cores`` cores.

    - ``per_core_rate``: agent steps/s inside a task (one rayon thread: one core), the median
      over the chunks of the best run with the fewest workers;
    - ``overhead_per_chunk_s``: a chunk's round trip seen by the driver (submit to result,
      one at a time) minus its time inside the task: scheduling, arguments and the result's
      transfer;
    - ``dispatch_tasks_per_s``: empty tasks per second with every CPU busy (the one driver's
      ceiling);
    - ``local_one_batch``: the same episodes without Ray, one Rust batch on every core;
    - projection: ``cores * per_core_rate * t_chunk / (t_chunk + overhead)``, capped at
      ``dispatch_tasks_per_s * chunk steps``.
    """
    from uam_gym import evaluation
    from uam_gym._core import EPISODE_STEPS

    t0 = time.perf_counter()
    ray = init(address)
    t_init = time.perf_counter() - t0
    cpus = float(ray.cluster_resources().get("CPU", 1.0))
    c = evaluation.parse_controller("paper")
    ref = ray.put(c)
    task = ray.remote(num_cpus=1)(run_chunk)
    seeds = list(range(episodes))
    parts = chunks(seeds, chunk_size)
    steps = episodes * EPISODE_STEPS
    # Warm every worker (imports, the core's first allocation) before timing.
    _windowed(ray, lambda i: task.remote(ref, scenario, parts[i % len(parts)]),
              max(2, int(cpus)), int(cpus))

    # Overhead: one chunk at a time, round trip minus in-task time.
    trips, inside = [], []
    for part in parts:
        t = time.perf_counter()
        _, wall = ray.get(task.remote(ref, scenario, part))
        trips.append(time.perf_counter() - t)
        inside.append(wall)
    overhead = float(np.median(np.array(trips) - np.array(inside)))
    noop = ray.remote(num_cpus=1)(_noop)
    n_noop = 200
    t = time.perf_counter()
    for _ in range(20):
        ray.get(noop.remote())
    noop_trip = (time.perf_counter() - t) / 20
    t = time.perf_counter()
    ray.get([noop.remote() for _ in range(n_noop)])
    dispatch = n_noop / (time.perf_counter() - t)

    through: dict[str, float] = {}
    per_core = 0.0
    for w in workers:
        if w > cpus:
            continue
        for _ in range(repeat):  # the best run: a shared machine only ever slows one down
            t = time.perf_counter()
            res = _windowed(ray, lambda i: task.remote(ref, scenario, parts[i]), len(parts),
                            w)
            rate = steps / (time.perf_counter() - t)
            if rate > through.get(str(w), 0.0):
                through[str(w)] = rate
                if w == min(workers):  # the fewest workers: the least contended cores
                    per_core = float(np.median([len(p) * EPISODE_STEPS / wall for p, (_, wall)
                                                in zip(parts, res, strict=True)]))
    r1 = per_core
    # The same episodes without Ray: one Rust batch in this process, rayon on every core.
    local = 0.0
    for _ in range(repeat):
        t = time.perf_counter()
        evaluation.run_episodes(c, scenario, seeds)
        local = max(local, steps / (time.perf_counter() - t))
    t_chunk = chunk_size * EPISODE_STEPS / r1
    proj = {str(n): min(n * r1 * t_chunk / (t_chunk + max(overhead, 0.0)),
                        dispatch * chunk_size * EPISODE_STEPS) for n in cores}
    return {
        "ray": ray.__version__, "cpus": cpus, "init_s": t_init, "scenario": scenario,
        "episodes": episodes, "chunk_size": chunk_size, "episode_steps": EPISODE_STEPS,
        "per_core_rate": r1, "chunk_s": t_chunk, "overhead_per_chunk_s": overhead,
        "noop_round_trip_s": noop_trip, "dispatch_tasks_per_s": dispatch,
        "throughput": through, "local_one_batch": local, "projection": proj,
        "load": os.getloadavg(), "repeat": repeat,
        "rayon_threads_in_task": ray.get(ray.remote(num_cpus=1)(_rayon_threads).remote()),
    }


def main(argv: Sequence[str] | None = None) -> int:
    import argparse
    import json

    p = argparse.ArgumentParser(prog="python -m uam_gym.distributed",
                                description="Ray task overhead per chunk, throughput with 1 "
                                "and 2 workers, and a cluster projection (agent steps/s).")
    p.add_argument("--address", default=None, help="Ray cluster (default: a local Ray)")
    p.add_argument("--episodes", type=int, default=16, help="40-s episodes per measurement")
    p.add_argument("--chunk-size", type=int, default=4, help="episodes per task")
    p.add_argument("--repeat", type=int, default=3, help="runs per worker count (the best)")
    p.add_argument("--json", action="store_true", help="print the raw figures as JSON")
    a = p.parse_args(argv)
    r = bench(a.address, a.episodes, a.chunk_size, repeat=a.repeat)
    if a.json:
        print(json.dumps(r, indent=1))
        return 0
    print(f"Ray {r['ray']}, {r['cpus']:g} CPUs (init {r['init_s']:.1f} s), load "
          f"{r['load'][0]:.1f}; {r['episodes']} x {r['episode_steps']}-step "
          f"{r['scenario']} episodes, {r['chunk_size']} per task, best of {r['repeat']}")
    print(f"per-core rate        {r['per_core_rate']:12,.0f} agent steps/s "
          f"(chunk {r['chunk_s'] * 1e3:.0f} ms)")
    print(f"overhead per chunk   {r['overhead_per_chunk_s'] * 1e3:12.2f} ms "
          f"(empty task round trip {r['noop_round_trip_s'] * 1e3:.2f} ms; "
          f"dispatch {r['dispatch_tasks_per_s']:,.0f} tasks/s)")
    for w, v in r["throughput"].items():
        print(f"{w} worker(s)          {v:12,.0f} agent steps/s")
    print(f"without Ray          {r['local_one_batch']:12,.0f} agent steps/s (one Rust batch, "
          "every core)")
    for n, v in r["projection"].items():
        print(f"projected {n:>5} cores {v:12,.0f} agent steps/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
