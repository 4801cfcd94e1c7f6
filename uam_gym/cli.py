"""The ``uam-gym`` command, the package's one command-line entry: reproduce, train, evaluate,
tune, bench, bench-render, bench-ray.

Each subcommand is a thin argument parser over a module of the package (``reproduce``,
``training.train``, ``evaluation``, ``training.tune``, ``bench``), imported only when the
subcommand runs so that ``uam-gym reproduce`` does not pay for importing torch. A mistake in
the arguments is one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import shlex
import sys
from collections.abc import Sequence

from uam_gym._config import (
    ALGOS,
    ENV_IDS,
    ESTIMATORS,
    LAWS,
    MODE_IDS,
    POST_TA,
    RAY_EXTRA,
    RL_EXTRA,
    SCENARIOS,
)


class UsageError(Exception):
    """A mistake of the user's, found before any work starts: one line on stderr, exit 2."""


def _one_line(text: str) -> str:
    return "; ".join(line.strip() for line in str(text).strip().splitlines() if line.strip())


class _Help(argparse.ArgumentDefaultsHelpFormatter):
    """Shows each option's default, except the empty ones (None, False)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default is None or action.default is False:
            return action.help
        return super()._get_help_string(action)


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (argparse prints its whole usage first) and defaults in
    ``--help``."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", _Help)
        super().__init__(*args, **kwargs)

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {_one_line(message)} (see {self.prog} --help)\n")


class _Version(argparse.Action):
    """``--version``: the installed distribution's version and the Rust core's."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="print the version and exit"):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(version())
        parser.exit()


def version() -> str:
    """``uam-gym X (core Y)``: the package metadata's version (``uam_gym.__version__`` when
    run from a source tree that is not installed) and ``uam_gym._core.__version__``."""
    from importlib import metadata

    from uam_gym import __version__, _core

    try:
        v = metadata.version("uam-gym")
    except metadata.PackageNotFoundError:
        v = __version__
    return f"uam-gym {v} (core {_core.__version__})"


def _int_at_least(low: int):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if v < low:
            raise argparse.ArgumentTypeError(f"{v} is out of range: allowed >= {low}")
        return v

    parse.__name__ = f"integer >= {low}"
    return parse


_positive = _int_at_least(1)
_non_negative = _int_at_least(0)


def _specs(text: str) -> list[str]:
    names = _names(text)
    if not names:
        raise argparse.ArgumentTypeError(f"no controller in {text!r} (e.g. paper,tuned)")
    return names


def _name_list(what: str, allowed: Sequence[str], every: str | None = None):
    """A parser of comma-separated names among ``allowed`` (``every``: all of them)."""

    def parse(text: str) -> list[str]:
        names = _names(text)
        if every is not None and names == [every]:
            return list(allowed)
        bad = [n for n in names if n not in allowed]
        if bad or not names:
            raise argparse.ArgumentTypeError(
                f"unknown {what} {', '.join(map(repr, bad)) or repr(text)}: allowed "
                f"{', '.join(allowed)}")
        return list(dict.fromkeys(names))

    parse.__name__ = f"{what} list"
    return parse


_scenarios = _name_list("scenario", SCENARIOS, every="all")
_estimators = _name_list("estimator", ESTIMATORS)


def _require(modules: Sequence[str]) -> None:
    """Imports ``modules`` or stops with the rl extra's install command."""
    for name in modules:
        try:
            importlib.import_module(name)
        except ImportError as e:
            raise UsageError(f"this command needs the rl extra ({RL_EXTRA}): {e}") from None


def _ints(text: str) -> list[int]:
    """``"0-4,10,12"`` → ``[0, 1, 2, 3, 4, 10, 12]`` (ranges inclusive)."""
    out: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        if "-" in part[1:]:
            lo, hi = part.split("-", 1) if not part.startswith("-") else (part, "")
            a, b = int(lo), int(hi)
            if b < a:
                raise argparse.ArgumentTypeError(f"empty range {part!r}")
            out.extend(range(a, b + 1))
        else:
            out.append(int(part))
    if not out:
        raise argparse.ArgumentTypeError(f"no seeds in {text!r}")
    return out


def _int_list(low: int, what: str, example: str, label: str):
    """A parser of :func:`_ints` of integers ``>= low``; ``label`` names one in a message."""

    def parse(text: str) -> list[int]:
        try:
            out = _ints(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not {what} (e.g. {example})") from None
        bad = [v for v in out if v < low]
        if bad:
            raise argparse.ArgumentTypeError(
                f"{label}{bad[0]} is out of range: allowed >= {low}")
        return out

    parse.__name__ = what
    return parse


_seeds = _int_list(0, "a seed list", "2000-2029 or 0,3,7", "seed ")
_sizes = _int_list(1, "a list of integers", "1,64,1024", "N = ")


def _names(text: str) -> list[str]:
    return [p.strip() for p in text.split(",") if p.strip()]


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from uam_gym import reproduce

    try:
        reproduce.run(
            args.out,
            estimators=args.estimators,
            duration=args.duration,
            s_hold=args.s_hold,
            post_ta=args.post_ta,
            scenario=args.scenario,
        )
    except OSError as e:  # an unreadable scenario file or an unwritable --out
        print(f"uam-gym reproduce: error: {e}", file=sys.stderr)
        return 2
    return 0


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from uam_gym import evaluation

    # Check phase: every spec is resolved on every level (files read, policies loaded) before
    # any episode; `shipped` becomes each level's own baselines.
    try:
        controllers = evaluation.plan(args.controllers, args.scenarios)
    except ImportError as e:
        raise UsageError(f"an SB3 policy among {','.join(args.controllers)} needs the rl "
                         f"extra ({RL_EXTRA}): {e}") from None
    first = next(iter(controllers.values()))
    reference = args.reference or first[0].name
    for level, cs in controllers.items():
        names = list(dict.fromkeys(c.name for c in cs))
        if reference not in names:
            raise UsageError(f"--reference {reference!r} is not among the controllers of "
                             f"{level!r}: {names}")
    if args.ray is not None:
        from uam_gym.evaluation import distributed

        distributed.import_ray()  # the missing extra, before any work
    rows = evaluation.evaluate(controllers, args.seeds, args.scenarios,
                               progress=not args.no_progress,
                               max_episode_steps=args.max_episode_steps, ray=args.ray,
                               chunk_size=args.chunk_size)
    summary = evaluation.summarize(rows, reference, seed=args.bootstrap_seed)
    command = "uam-gym " + shlex.join(args.argv)
    for p in evaluation.write(args.out, rows, summary, command, figure=not args.no_figure):
        print(f"wrote {p}")
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    _require(["stable_baselines3", "torch", "tensorboard",
              *([] if args.no_progress else ["tqdm", "rich"])])
    from uam_gym.training import train

    plan = train.plan(args.env, args.algo, args.timesteps, config=args.config,
                      n_envs=args.n_envs, scenario=args.scenario, base=args.base,
                      curriculum=args.curriculum)
    for note in plan.warnings:
        print(f"uam-gym train: warning: {note}", file=sys.stderr)
    train.run(plan, args.seed, args.out, checkpoint_freq=args.checkpoint_freq,
              progress_bar=not args.no_progress, verbose=args.verbose,
              command="uam-gym " + shlex.join(args.argv))
    return 0


def _cmd_tune(args: argparse.Namespace) -> int:
    _require(["optuna"])
    from uam_gym.training import tune

    if args.ray is not None:
        from uam_gym.evaluation import distributed

        distributed.import_ray()  # the missing extra, before any work
    res = tune.tune(args.trials, args.seeds, args.out, sampler_seed=args.sampler_seed,
                    scenario=args.scenario, estimator=args.estimator,
                    progress=not args.no_progress, command="uam-gym " + shlex.join(args.argv),
                    ray=args.ray, parallel=args.parallel, chunk_size=args.chunk_size,
                    objective=args.objective, law=args.law)
    who = "paper" if args.law == "paper" else "default"
    ref = res[f"{who}_reference"].get("objective", 1.0)
    print(f"best objective {res['best_value']:.4f} ({args.law} {who} gains = {ref:.4g}) with "
          f"{res['best_params']}")
    print(f"wrote {args.out}/best.json, {args.out}/trials.csv")
    return 0


def _ray_options(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                   help=f"run the {what} as Ray tasks, on the cluster at ADDRESS (auto, "
                   "HOST:PORT, ray://HOST:PORT; none: RAY_ADDRESS or a local Ray); same "
                   f"results as without. Needs the ray extra ({RAY_EXTRA})")


BENCH_DESCRIPTION = (
    "Agent steps per second of the uam_gym environments: the core's physics alone, the "
    "single environment through gym.make against the bare Rust AgentEnv, Gymnasium's "
    "Pendulum-v1 as a yardstick, and the vector environment, the bare Rust batch and the SB3 "
    "adapter at each N of --sizes (uam_gym.bench; also python -m uam_gym.bench).")


def _bench_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--env", default=ENV_IDS[0], choices=ENV_IDS, help="environment id")
    p.add_argument("--scenario", default="randomized", choices=SCENARIOS, help="level")
    p.add_argument("--estimator", default="kfri", choices=ESTIMATORS, help="estimator")
    p.add_argument("--single-steps", type=_positive, default=4000,
                   help="agent steps of the single-environment runs (one episode)")
    p.add_argument("--sizes", type=_sizes, default="1,64,1024",
                   help="comma-separated N of the vector runs")
    p.add_argument("--vector-agent-steps", type=_positive, default=100_000,
                   help="agent steps per vector run (N x steps per env; at least 50 per env)")
    p.add_argument("--repeat", type=_positive, default=3,
                   help="runs per figure; the best is shown")
    p.add_argument("--quick", action="store_true", help="a tenth of every count (smoke run)")
    p.add_argument("--json", default=None, help="also write the figures to this JSON file")


def _cmd_bench(args: argparse.Namespace) -> int:
    from uam_gym import bench

    return bench.run(args, f"{args.prog} " + shlex.join(args.argv_rest))


def _cmd_bench_render(args: argparse.Namespace) -> int:
    from uam_gym import bench

    wall, cpu = bench.bench_render(args.frames, args.env, save=args.save)
    print(f"render: median {wall:.2f} ms/frame wall, {cpu:.2f} ms/frame CPU, over "
          f"{args.frames} frames of {args.env}")
    return 0


def _cmd_bench_ray(args: argparse.Namespace) -> int:
    import json

    from uam_gym import bench
    from uam_gym.evaluation import distributed

    distributed.import_ray()  # the missing extra, before any work
    r = bench.bench_ray(args.address, args.episodes, args.chunk_size, repeat=args.repeat)
    if args.json:
        print(json.dumps(r, indent=1))
    else:
        bench.report_ray(r)
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="uam-gym",
        description="Benchmark of an aerial manipulator: the paper's reproduction, training, "
        "paired evaluation and tuning of controllers.",
    )
    p.add_argument("--version", action=_Version)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser(
        "reproduce",
        help="the paper's comparison (Rust core) with Table I and Figs 2-4",
        description="Runs the core's reproduction (the library behind uam-reproduce; no Rust "
        "toolchain needed) on the paper scenario and draws the figures: DIR/summary.json, "
        "DIR/table_i.md, DIR/<estimator>.csv, DIR/<estimator>_rules.json, DIR/fig*.png.",
    )
    r.add_argument("--out", default="out/reproduce", help="output directory")
    r.add_argument("--estimators", type=_estimators, default=",".join(ESTIMATORS),
                   help=f"comma-separated subset of {','.join(ESTIMATORS)}")
    r.add_argument("--duration", type=float, default=None, help="flight time, s (paper: 40)")
    r.add_argument("--s-hold", type=float, default=None, help="post-t_a time to go, s")
    r.add_argument("--post-ta", choices=POST_TA, default=None, help="post-t_a mode")
    r.add_argument("--scenario", default=None, help="scenario file (TOML or JSON)")
    r.set_defaults(func=_cmd_reproduce)

    t = sub.add_parser(
        "train",
        help="train an SB3 policy on the Rust-batched vector env",
        description="Stable-Baselines3 on the residual or gains environment (randomised "
        "scenario by default), with hyperparameters from an rl-zoo3 YAML file (by default "
        "the one shipped for ALGO; --config takes a file or a shipped name). Writes "
        "DIR/model.zip, DIR/checkpoints/, DIR/tb/ (tensorboard), DIR/config.yml and "
        "DIR/train.json. Needs "
        f"the rl extra ({RL_EXTRA}).",
    )
    t.add_argument("--env", choices=list(MODE_IDS), required=True,
                   help="the residual (UAMResidual-v0) or gain-schedule (UAMGains-v0) env")
    t.add_argument("--algo", choices=ALGOS, default="ppo", help="algorithm")
    t.add_argument("--seed", type=_non_negative, default=0,
                   help="seed of the model and of env k (seed + k)")
    t.add_argument("--timesteps", type=_positive, default=None,
                   help="agent steps (default: the config's n_timesteps)")
    t.add_argument("--config", default=None,
                   help="rl-zoo3 YAML file, or a shipped config by name (ppo, sac, td3, "
                   "ppo-suite, sac-suite; default: ALGO's)")
    t.add_argument("--scenario", choices=SCENARIOS, default=None,
                   help="level to train on (default: the config's env_kwargs.scenario, "
                   "randomized in the shipped ones)")
    t.add_argument("--base", default=None,
                   help="the analytic law under a residual or gain-schedule agent: a law "
                   f"({', '.join(LAWS)}; its default gains; LAW:EST with an estimator) or "
                   "a tuned gains file (its law, gains and estimator, e.g. a level's "
                   "tuned-pd/s0.json; default: the config's env_kwargs.controller, else the "
                   "paper's law)")
    t.add_argument("--curriculum", default=None, metavar="LEVEL:STEPS[,...]",
                   help="levels trained on first, in order, each for STEPS agent steps, "
                   "with the same model and the last level's interface (authority, "
                   "observation, reward); --timesteps is then the last level's budget "
                   "(e.g. --scenario realistic --curriculum actuated:1000000)")
    t.add_argument("--n-envs", type=_positive, default=None,
                   help="environments (default: the config's n_envs)")
    t.add_argument("--checkpoint-freq", type=_positive, default=100_000,
                   help="agent steps between checkpoints")
    t.add_argument("--out", default="runs/train", help="output directory")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    t.add_argument("--verbose", type=int, choices=[0, 1, 2], default=0, help="SB3 verbosity")
    t.set_defaults(func=_cmd_train)

    e = sub.add_parser(
        "evaluate",
        help="paired seeded evaluation of controllers and policies",
        description="Runs every controller on the same seeded episodes of each level and "
        "writes DIR/episodes.csv, DIR/episodes.json, DIR/summary.json, DIR/summary.md, the "
        "table across levels x controllers (DIR/table.md, DIR/table.csv, DIR/table.json: "
        "termination rate with Wilson interval, RMSE IQM with stratified bootstrap interval, "
        "probability of improvement over the reference) and DIR/rmse.png, DIR/profiles.png "
        f"(performance profiles). Controllers: paper[:EST[:POST]] (EST in {','.join(ESTIMATORS)}; "
        "POST in hold,literal), tuned[:EST[:POST]] (the level's shipped tuned gains), "
        "tuned:FILE.json[:EST[:POST]] (a uam-gym tune result), residual-ppo, gains-ppo or any "
        "method shipped for the level (every training seed of it), METHOD@LEVEL (another "
        "level's), shipped (paper with each estimator and every baseline shipped for the "
        "level), [ppo|sac|td3:]FILE.zip (an SB3 policy); label any as LABEL=SPEC.",
    )
    e.add_argument("--controllers", type=_specs, required=True,
                   help="comma-separated controller specs, e.g. paper,shipped or "
                   "paper,tuned,residual-ppo")
    e.add_argument("--seeds", type=_seeds, default="2000-2099",
                   help="episode seeds (2000-2099 are the benchmark's test seeds: never "
                   "used in training, tuning or model selection)")
    e.add_argument("--scenarios", type=_scenarios, default="paper,randomized",
                   help="comma-separated levels (scenario presets): paper (one deterministic "
                   "run), randomized, ... (uam_gym._core.PRESETS), or all of them: all")
    e.add_argument("--reference", default=None, help="label of the reference (default: first)")
    e.add_argument("--max-episode-steps", type=_positive, default=None,
                   help="agent steps per episode (default: the scenario's 40 s = 4000; "
                   "shorter for a smoke run: the steady state is then [t_a, that])")
    e.add_argument("--bootstrap-seed", type=_non_negative, default=0,
                   help="seed of the paired bootstrap")
    e.add_argument("--out", default="out/evaluate", help="output directory")
    e.add_argument("--no-progress", action="store_true", help="no progress bar")
    e.add_argument("--no-figure", action="store_true", help="skip rmse.png, profiles.png")
    _ray_options(e, "episodes")
    e.add_argument("--chunk-size", type=_positive, default=None,
                   help="episodes per Ray task (default: about two tasks per CPU)")
    e.set_defaults(func=_cmd_evaluate)

    u = sub.add_parser(
        "tune",
        help="tune the analytic controller's gains with Optuna",
        description="Optuna (seeded TPE) over rho_1, rho_2, s_hold and the Gamma scale on "
        "training seeds; the objective is the steady-state position and joint RMSE relative "
        "to the paper's gains on the same seeds, or (--objective absolute, for the levels "
        "where the paper's gains terminate) in fixed units with a terminated episode costing "
        "more the earlier it ends (uam_gym.training.tune). Writes DIR/best.json (for "
        "`uam-gym evaluate --controllers tuned:DIR/best.json`) and DIR/trials.csv. Needs "
        f"the rl extra ({RL_EXTRA}).",
    )
    u.add_argument("--trials", type=_positive, default=60, help="Optuna trials")
    u.add_argument("--seeds", type=_seeds, default="100-119",
                   help="tuning seeds (keep them apart from evaluation's)")
    u.add_argument("--sampler-seed", type=_non_negative, default=0, help="TPE sampler seed")
    u.add_argument("--scenario", choices=SCENARIOS, default="randomized",
                   help="level (scenario preset) of the episodes")
    u.add_argument("--objective", choices=["relative", "absolute"], default="relative",
                   help="relative to the paper's gains (which must finish every tuning "
                   "episode) or absolute (fixed units; Gamma scale searched down to 0.001)")
    u.add_argument("--estimator", choices=ESTIMATORS, default="kfri",
                   help="disturbance estimator")
    u.add_argument("--law", choices=LAWS, default="paper",
                   help="whose gains: the paper's law (rho_1, rho_2, s_hold, Gamma scale) or "
                   "the computed-torque PD / geometric cascade (a natural frequency per "
                   "channel group, a damping ratio, the Gamma scale with an adaptive "
                   "estimator) or the MPC (error weights per group, rate and input weight "
                   "scales, the horizon)")
    u.add_argument("--out", default="out/tune", help="output directory")
    u.add_argument("--no-progress", action="store_true", help="no progress bar")
    _ray_options(u, "trials")
    u.add_argument("--parallel", type=_positive, default=8,
                   help="with --ray: trials sampled at a time (the study depends on it, not "
                   "on the cluster; 1 gives the local run's trials)")
    u.add_argument("--chunk-size", type=_positive, default=None,
                   help="with --ray: seeds per task (default: a trial's seeds in one task)")
    u.set_defaults(func=_cmd_tune)

    b = sub.add_parser(
        "bench",
        help="agent steps/s of the environments (also python -m uam_gym.bench)",
        description=BENCH_DESCRIPTION,
    )
    _bench_options(b)
    b.set_defaults(func=_cmd_bench)

    br = sub.add_parser(
        "bench-render",
        help="time per frame of render_mode='rgb_array'",
        description="Median wall and CPU time of env.render() over the frames of a real "
        "episode (zero action) after one warm-up frame.",
    )
    br.add_argument("--frames", type=_positive, default=200, help="frames timed")
    br.add_argument("--env", choices=ENV_IDS, default=ENV_IDS[0], help="environment id")
    br.add_argument("--save", default=None, help="write the last frame to this PNG")
    br.set_defaults(func=_cmd_bench_render)

    bray = sub.add_parser(
        "bench-ray",
        help="Ray's overhead per chunk, throughput and a cluster projection",
        description="Ray task overhead per chunk, throughput with 1 and 2 workers, and a "
        f"cluster projection (agent steps/s). Needs the ray extra ({RAY_EXTRA}).",
    )
    bray.add_argument("--address", default=None, help="Ray cluster (default: a local Ray)")
    bray.add_argument("--episodes", type=_positive, default=16,
                      help="40-s episodes per measurement")
    bray.add_argument("--chunk-size", type=_positive, default=4, help="episodes per task")
    bray.add_argument("--repeat", type=_positive, default=3,
                      help="runs per worker count (the best)")
    bray.add_argument("--json", action="store_true", help="print the raw figures as JSON")
    bray.set_defaults(func=_cmd_bench_ray)
    return p


def main(argv: Sequence[str] | None = None, prog: str = "uam-gym") -> int:
    """Runs ``uam-gym ARGV``; ``prog`` names the command in messages (``python -m
    uam_gym.bench`` runs ``bench`` under its own name)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if prog != "uam-gym" and argv[:1] == ["bench"]:
        p = _Parser(prog=prog, description=BENCH_DESCRIPTION)
        _bench_options(p)
        p.set_defaults(func=_cmd_bench, command="bench")
        args = p.parse_args(argv[1:])
        args.prog, args.argv_rest = prog, argv[1:]
    else:
        args = build_parser().parse_args(argv)
        args.prog, args.argv_rest = f"uam-gym {args.command}", argv[1:]
    args.argv = argv
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130
    except (UsageError, RuntimeError, ValueError, OSError) as e:
        print(f"uam-gym {args.command}: error: {_one_line(str(e))}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
