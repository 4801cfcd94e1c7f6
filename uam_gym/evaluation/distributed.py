"""Seeded episodes on Ray: ``uam-gym evaluate --ray [ADDRESS]`` and ``uam-gym tune --ray``.

An evaluation is a list of jobs (a controller on a scenario over seeds). Each job's seeds are
cut into chunks and every chunk is one Ray task that runs the evaluation's episode runner
(:func:`uam_gym.evaluation.episodes.run_episodes`, handed in by its caller, so that this
module imports nothing of the evaluation's) on it: one Rust batch per task, the interpreter
released while the core steps. The chunks' episodes are put back in seed order, so the rows,
and every file written from them, are bit-identical to the local run whatever the chunk size
and the number of workers: an episode is fully determined by its seed and the Rust batch steps
its members independently (batch == single), and a policy acts in fixed blocks of rows
(:data:`uam_gym.evaluation.controllers.POLICY_BLOCK`) so its actions do not depend on which other
episodes share the batch.

Ray is imported only here, and only when a function of this module runs; without the extra
they raise :class:`~uam_gym._config.MissingExtra`, one line naming it. The scaling benchmark
is ``uam-gym bench-ray`` (:func:`uam_gym.bench.bench_ray`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from uam_gym import _core
from uam_gym._config import RAY_EXTRA, MissingExtra

if TYPE_CHECKING:
    from uam_gym.evaluation.controllers import Controller

Job = tuple["Controller", str, list[int]]
"""A controller, a scenario and the seeds of its episodes (what ``evaluate`` runs)."""
Runner = Callable[..., list[dict[str, Any]]]
"""``run(controller, scenario, seeds, progress, max_episode_steps)``: one chunk's episodes
(:func:`uam_gym.evaluation.episodes.run_episodes`)."""

__all__ = ["MissingExtra", "chunks", "default_chunk_size", "import_ray", "init", "run_chunk",
           "run_jobs"]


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


def run_chunk(run: Runner, controller: Controller, scenario: str, seeds: Sequence[int],
              max_episode_steps: int | None = None) -> tuple[list[dict[str, Any]], float]:
    """One Ray task: the episodes of ``seeds`` in one Rust batch (``run``), and its wall
    time (s)."""
    t0 = time.perf_counter()
    eps = run(controller, scenario, seeds, None, max_episode_steps)
    return eps, time.perf_counter() - t0


def run_jobs(
    jobs: Sequence[Job],
    run: Runner,
    address: str | None = None,
    chunk_size: int | None = None,
    progress: Callable[[int], None] | None = None,
    max_episode_steps: int | None = None,
) -> list[tuple[list[dict[str, Any]], float]]:
    """Every job's episodes as Ray tasks of ``chunk_size`` seeds (default:
    :func:`default_chunk_size`), each running ``run``. Returns per job its episodes in seed
    order and the summed wall time of its tasks; ``progress`` is called with the agent steps
    of each finished chunk."""
    ray = init(address)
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
            pending[task.remote(run, refs[id(c)], sc, part, max_episode_steps)] = (
                j, k, len(part))
    parts: dict[tuple[int, int], tuple[list[dict[str, Any]], float]] = {}
    waiting = list(pending)
    while waiting:
        done, waiting = ray.wait(waiting, num_returns=1)
        for ref in done:
            j, k, n = pending[ref]
            parts[j, k] = ray.get(ref)
            if progress is not None:
                progress(n * (max_episode_steps or _core.EPISODE_STEPS))
    out = []
    for j in range(len(jobs)):
        keys = sorted(k for jj, k in parts if jj == j)
        eps = [e for k in keys for e in parts[j, k][0]]
        out.append((eps, sum(parts[j, k][1] for k in keys)))
    return out
