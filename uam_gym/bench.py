"""The benchmarks: throughput of the environments (``uam-gym bench``, or ``python -m
uam_gym.bench``), the renderer's time per frame (``uam-gym bench-render``) and Ray's overhead
and scaling (``uam-gym bench-ray``). The command-line parsing is :mod:`uam_gym.cli`'s.

``uam-gym bench``

Prints agent steps per second (one agent step = ``agent_period / dt`` = 10 physics steps by
default) for

- the single environment through ``gym.make`` (all wrappers) and the bare Rust ``AgentEnv``
  called from Python, whose ratio is the Python layer's overhead;
- the vector environment (``gym.make_vec(..., vectorization_mode="vector_entry_point")``)
  and the bare Rust batch (``_core.AgentBatch.step`` on preallocated buffers) at several N;
- the SB3 adapter at the same N;
- the core's own physics rate (``_core.run_scenario``, no agent), the ceiling of them all;
- Gymnasium's ``Pendulum-v1`` through ``gym.make`` in the same run, the yardstick of a cheap
  classic-control step: the ratio of its rate to ours is what a user feels per step.

Every run starts from ``reset(seed=0)`` with the zero action (the paper's controller) on the
chosen scenario (default ``randomized``), so the rule base grows as in training. That first
reset is not timed, in any row: the vector rows run about 100 steps per member against the
single rows' 4000, so timing it charged them one episode start per 100 steps (7 % at
N = 1024) and the single rows one per 4000; episode starts that episodes' ends cause are
timed, as in training.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import time
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from uam_gym import _config, _core
from uam_gym.envs.batch import Buffers, SeedStreams

#: A timed run: ``(start, steps)``, ``start`` (untimed) puts the environment at its first
#: state, ``steps`` (timed) runs the steps.
Run = tuple[Callable[[], None], Callable[[], None]]


def _rate(steps: int, run: Run, repeat: int = 1) -> float:
    """Steps per second of ``run``'s steps, the best of ``repeat`` runs (a shared machine only
    ever slows a run down), each after its untimed start."""
    start, fn = run
    best = 0.0
    for _ in range(max(1, repeat)):
        start()
        t0 = time.perf_counter()
        fn()
        best = max(best, steps / (time.perf_counter() - t0))
    return best


def _episodes(env: gym.Env, steps: int) -> Run:
    """``steps`` zero-action steps of ``env`` from ``reset(seed=0)``, resetting when done."""
    zero = np.zeros(env.action_space.shape, np.float32)

    def loop() -> None:
        for _ in range(steps):
            _, _, term, trunc, _ = env.step(zero)
            if term or trunc:
                env.reset()

    return (lambda: env.reset(seed=0)), loop


def bench_single(
    env_id: str, steps: int, kwargs: dict[str, Any], repeat: int = 1
) -> dict[str, float]:
    env = gym.make(env_id, **kwargs)
    zero = np.zeros(env.action_space.shape, np.float32)
    wrapped = _episodes(env, steps)

    settings = _config.settings(_config.ENV_MODES[env_id], kwargs)
    core = _core.AgentEnv(settings.config, settings.scenario)

    # The episodes gym.make's env runs (seeded 0), so both loops do the same physics.
    streams = SeedStreams(1)
    streams.seed(0, 0)

    def bare_start() -> None:
        streams.seed(0, 0)
        core.reset(streams.draw(0))

    def bare() -> None:
        for _ in range(steps):
            _, _, term, trunc, _ = core.step(zero)
            if term or trunc:
                core.reset(streams.draw(0))

    wrapped[0]()  # warm caches (imports, allocator)
    wrapped[1]()
    r_wrapped = _rate(steps, wrapped, repeat)
    r_bare = _rate(steps, (bare_start, bare), repeat)
    return {"gym_make": r_wrapped, "bare_core": r_bare}


def bench_single_prefix(
    env_id: str, steps: int, total: int, kwargs: dict[str, Any], repeat: int = 1
) -> float:
    """Agent steps per second of ``gym.make``'s env over its first ``steps`` steps from an
    untimed ``reset(seed=0)``, repeated until about ``total`` steps are timed: the work one
    member of a vector run of ``steps`` steps per member does."""
    start, loop = _episodes(gym.make(env_id, **kwargs), steps)
    reps = max(1, total // max(1, steps))
    best = 0.0
    for _ in range(max(1, repeat)):
        elapsed = 0.0
        for _ in range(reps):
            start()
            t0 = time.perf_counter()
            loop()
            elapsed += time.perf_counter() - t0
        best = max(best, steps * reps / elapsed)
    return best


def bench_pendulum(steps: int, repeat: int = 1) -> float:
    """Agent steps per second of Gymnasium's ``Pendulum-v1`` through ``gym.make`` (its own
    wrappers; episodes of 200 steps, reset on truncation), the zero action."""
    loop = _episodes(gym.make("Pendulum-v1"), steps)
    loop[0]()  # warm
    loop[1]()
    return _rate(steps, loop, repeat)


def bench_vector(
    env_id: str, n: int, steps: int, kwargs: dict[str, Any], repeat: int = 1
) -> dict[str, float]:
    venv = gym.make_vec(env_id, n, vectorization_mode="vector_entry_point", **kwargs)
    zeros = np.zeros(venv.action_space.shape, np.float32)

    def vector() -> None:
        for _ in range(steps):
            venv.step(zeros)

    settings = _config.settings(_config.ENV_MODES[env_id], kwargs)
    batch = _core.AgentBatch(settings.config, settings.scenario, n)
    buf = Buffers.allocate(n, batch.obs_dim)
    streams = SeedStreams(n)
    for k in range(n):  # the episodes make_vec's reset(seed=0) runs
        streams.seed(k, k)
        streams.draw(k)
    seeds = streams.seeds
    no_reset = np.zeros(n, np.bool_)

    def bare_start() -> None:
        batch.reset(seeds, None, None, buf)

    def bare() -> None:
        for _ in range(steps):
            batch.step(zeros, seeds, no_reset, buf)
            done = buf.terminated | buf.truncated
            if done.any():
                batch.reset(seeds, done, None, buf)

    out = {
        "vector": _rate(n * steps, (lambda: venv.reset(seed=0), vector), repeat),
        "bare_batch": _rate(n * steps, (bare_start, bare), repeat),
    }
    try:
        from uam_gym.envs.sb3 import UAMSB3VecEnv
    except ImportError:  # SB3 is optional
        return out
    sb3 = UAMSB3VecEnv(env_id, n, seed=0, **kwargs)

    def sb3_loop() -> None:
        for _ in range(steps):
            sb3.step(zeros)

    out["sb3"] = _rate(n * steps, (sb3.reset, sb3_loop), repeat)
    return out


def bench_physics(scenario: str, seconds: float, repeat: int = 1) -> float:
    """Physics steps per second of ``run_scenario`` (the paper's controller in the core, no
    agent), over ``seconds`` of simulated time: episodes of seeds 0, 1, ... until that much
    has run, since on the suite's hardware levels the paper's controller ends its episodes
    early (a rate over the scheduled steps would count steps never run)."""
    sc = _config.default_scenario(scenario)
    sc["sim"]["duration"] = seconds
    scenario_obj = _core.Scenario(sc)
    dt = sc["sim"]["dt"]
    n = round(seconds / dt)
    best = 0.0
    for _ in range(max(1, repeat)):
        done, seed = 0, 0
        t0 = time.perf_counter()
        while done < n:
            done += round(_core.run_scenario(scenario_obj, seed)["t_end"] / dt)
            seed += 1
        best = max(best, done / (time.perf_counter() - t0))
    return best


def run(args: Any, command: str) -> int:
    """``uam-gym bench``: every figure above, printed (and written to ``args.json``), with
    ``command``, the command line that reproduces it."""
    scale = 0.1 if args.quick else 1.0
    repeat = max(1, args.repeat)
    kwargs = {"scenario": args.scenario, "estimator": args.estimator}
    sizes = list(args.sizes)
    print(f"# {command}".rstrip())
    print(
        f"# {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"python {platform.python_version()}, {args.env}, scenario {args.scenario}, "
        f"estimator {args.estimator}; 1 agent step = 10 physics steps (1 ms RK4); "
        f"best of {repeat} runs, each from an untimed reset(seed=0) with the zero action"
    )
    results: dict[str, Any] = {"command": command, "env": args.env, "scenario": args.scenario}

    physics = bench_physics(args.scenario, max(1.0, 10.0 * scale), repeat)
    results["physics_steps_per_s"] = physics
    print(f"core physics alone: {physics:,.0f} physics steps/s ({physics / 10:,.0f} agent-step eq)")

    single_steps = max(50, int(args.single_steps * scale))
    single = bench_single(args.env, single_steps, kwargs, repeat)
    results["single"] = single
    overhead = 1.0 - single["gym_make"] / single["bare_core"]
    print(
        f"single env, {single_steps} steps: gym.make {single['gym_make']:,.0f} steps/s, "
        f"bare AgentEnv {single['bare_core']:,.0f} steps/s (Python layer {overhead:.1%})"
    )
    pendulum = bench_pendulum(single_steps, repeat)
    results["pendulum_gym_make"] = pendulum
    results["pendulum_over_gym_make"] = pendulum / single["gym_make"]
    print(f"Pendulum-v1 through gym.make: {pendulum:,.0f} steps/s: a step of ours costs "
          f"{pendulum / single['gym_make']:.2f}x one of Pendulum's")
    results["vector"] = {}
    print("vector (agent steps/s, all members summed):")
    print(f"{'N':>6} {'make_vec':>12} {'bare batch':>12} {'overhead':>9} {'SB3 adapter':>12}")
    for n in sizes:
        steps = max(50, int(args.vector_agent_steps * scale) // n)
        v = bench_vector(args.env, n, steps, kwargs, repeat)
        results["vector"][n] = {"steps_per_env": steps, **v}
        ov = 1.0 - v["vector"] / v["bare_batch"]
        sb3 = f"{v['sb3']:>12,.0f}" if "sb3" in v else f"{'-':>12}"
        print(f"{n:>6} {v['vector']:>12,.0f} {v['bare_batch']:>12,.0f} {ov:>9.1%} {sb3}")
    if sizes:
        n = max(sizes)
        # Against the single env over the same steps of the same episodes (a vector run covers
        # only its members' first steps, which cost a few % less than a whole episode's).
        steps = results["vector"][n]["steps_per_env"]
        same = bench_single_prefix(args.env, steps, single_steps, kwargs, repeat)
        results["single_same_steps"] = same
        gain = results["vector"][n]["vector"] / same
        results["make_vec_over_single"] = gain
        print(
            f"make_vec N = {n} / single gym.make over the same {steps} steps from "
            f"reset(seed=0) ({same:,.0f} steps/s): {gain:.2f}x ({os.cpu_count()} cores)"
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2)
        print(f"wrote {args.json}")
    return 0


# ---------------------------------------------------------------------------------------
# uam-gym bench-render


def bench_render(
    frames: int = 200,
    env_id: str = _config.RESIDUAL_ID,
    seed: int = 0,
    save: str | None = None,
) -> tuple[float, float]:
    """Median wall and CPU (this thread's) time of ``env.render()``, ms per frame, over
    ``frames`` steps of a real episode (zero action) after one warm-up frame; the CPU time
    is the steadier figure on a shared machine. ``save`` writes the last frame as PNG."""
    import uam_gym  # noqa: F401  (registers the ids)

    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=seed)
    action = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
    env.render()
    wall, cpu = [], []
    img = None
    for _ in range(frames):
        env.step(action)
        t0, c0 = time.perf_counter(), time.thread_time()
        img = env.render()
        cpu.append(time.thread_time() - c0)
        wall.append(time.perf_counter() - t0)
    env.close()
    if save is not None and img is not None:
        import matplotlib.image

        matplotlib.image.imsave(save, img)
    return 1e3 * statistics.median(wall), 1e3 * statistics.median(cpu)


# ---------------------------------------------------------------------------------------
# uam-gym bench-ray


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


def bench_ray(address: str | None = None, episodes: int = 16, chunk_size: int = 4,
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
    from uam_gym._core import EPISODE_STEPS
    from uam_gym.evaluation.controllers import parse_controller
    from uam_gym.evaluation.distributed import chunks, init, run_chunk
    from uam_gym.evaluation.episodes import run_episodes as run

    t0 = time.perf_counter()
    ray = init(address)
    t_init = time.perf_counter() - t0
    cpus = float(ray.cluster_resources().get("CPU", 1.0))
    c = parse_controller("paper")
    ref = ray.put(c)
    task = ray.remote(num_cpus=1)(run_chunk)
    seeds = list(range(episodes))
    parts = chunks(seeds, chunk_size)
    steps = episodes * EPISODE_STEPS
    # Warm every worker (imports, the core's first allocation) before timing.
    _windowed(ray, lambda i: task.remote(run, ref, scenario, parts[i % len(parts)]),
              max(2, int(cpus)), int(cpus))

    # Overhead: one chunk at a time, round trip minus in-task time.
    trips, inside = [], []
    for part in parts:
        t = time.perf_counter()
        _, wall = ray.get(task.remote(run, ref, scenario, part))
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
            res = _windowed(ray, lambda i: task.remote(run, ref, scenario, parts[i]), len(parts),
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
        run(c, scenario, seeds)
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


def report_ray(r: dict[str, Any]) -> None:
    """Prints the figures of :func:`bench_ray`."""



if __name__ == "__main__":
    # `python -m uam_gym.bench ARGS` is `uam-gym bench ARGS` under its own name.
    import sys

    from uam_gym.cli import main

    raise SystemExit(main(["bench", *sys.argv[1:]], prog="python -m uam_gym.bench"))
