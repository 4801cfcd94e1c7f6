"""The ``uam-gym`` command: reproduce, train, evaluate, tune, bench.

Each subcommand is a thin argument parser over a module of the package (``reproduce``,
``train``, ``evaluation``, ``tune``, ``bench``), imported only when the subcommand runs so that
``uam-gym reproduce`` does not pay for importing torch.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Sequence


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

    controllers = [evaluation.parse_controller(c) for c in args.controllers]
    names = [c.name for c in controllers]
    if len(set(names)) != len(names):
        raise ValueError(f"controller labels repeat: {names} (label them as LABEL=SPEC)")
    reference = args.reference or names[0]
    if reference not in names:
        raise ValueError(f"--reference {reference!r} is not among the controllers {names}")
    rows = evaluation.evaluate(controllers, args.seeds, args.scenarios,
                               progress=not args.no_progress)
    summary = evaluation.summarize(rows, reference, seed=args.bootstrap_seed)
    command = "uam-gym " + shlex.join(args.argv)
    for p in evaluation.write(args.out, rows, summary, command, figure=not args.no_figure):
        print(f"wrote {p}")
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    from uam_gym import train

    train.train(args.env, args.algo, args.seed, args.timesteps, args.out, config=args.config,
                n_envs=args.n_envs, checkpoint_freq=args.checkpoint_freq,
                progress_bar=not args.no_progress, verbose=args.verbose,
                command="uam-gym " + shlex.join(args.argv))
    return 0


def _cmd_tune(args: argparse.Namespace) -> int:
    from uam_gym import tune

    res = tune.tune(args.trials, args.seeds, args.out, sampler_seed=args.sampler_seed,
                    scenario=args.scenario, estimator=args.estimator,
                    progress=not args.no_progress, command="uam-gym " + shlex.join(args.argv))
    print(f"best objective {res['best_value']:.4f} (paper = 1) with {res['best_params']}")
    print(f"wrote {args.out}/best.json, {args.out}/trials.csv")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="uam-gym",
        description="Benchmark of an aerial manipulator: the paper's reproduction, training, "
        "paired evaluation and tuning of controllers.",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser(
        "reproduce",
        help="the paper's comparison (Rust core) with Table I and Figs 2-4",
        description="Runs the core's reproduction (the library behind uam-reproduce; no Rust "
        "toolchain needed) on the paper scenario and draws the figures: DIR/summary.json, "
        "DIR/table_i.md, DIR/<estimator>.csv, DIR/<estimator>_rules.json, DIR/fig*.png.",
    )
    r.add_argument("--out", default="out/reproduce", help="output directory")
    r.add_argument("--estimators", type=_names, default=["kfri", "tsk", "none", "oracle"],
                   help="comma-separated subset of kfri,tsk,none,oracle")
    r.add_argument("--duration", type=float, default=None, help="flight time, s (paper: 40)")
    r.add_argument("--s-hold", type=float, default=None, help="post-t_a time to go, s")
    r.add_argument("--post-ta", choices=["hold", "literal"], default=None)
    r.add_argument("--scenario", default=None, help="scenario file (TOML or JSON)")
    r.set_defaults(func=_cmd_reproduce)

    t = sub.add_parser(
        "train",
        help="train an SB3 policy on the Rust-batched vector env",
        description="Stable-Baselines3 on the residual or gains environment (randomised "
        "scenario by default), with hyperparameters from an rl-zoo3 YAML file "
        "(baselines/configs/ALGO.yml by default). Writes DIR/model.zip, DIR/checkpoints/, "
        "DIR/tb/ (tensorboard), DIR/config.yml and DIR/train.json.",
    )
    t.add_argument("--env", choices=["residual", "gains"], required=True)
    t.add_argument("--algo", choices=["ppo", "sac", "td3"], default="ppo")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--timesteps", type=int, default=None,
                   help="agent steps (default: the config's n_timesteps)")
    t.add_argument("--config", default=None,
                   help="rl-zoo3 YAML (default baselines/configs/ALGO.yml)")
    t.add_argument("--n-envs", type=int, default=None, help="default: the config's n_envs")
    t.add_argument("--checkpoint-freq", type=int, default=100_000, help="agent steps")
    t.add_argument("--out", default="runs/train", help="output directory")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    t.add_argument("--verbose", type=int, default=0)
    t.set_defaults(func=_cmd_train)

    e = sub.add_parser(
        "evaluate",
        help="paired seeded evaluation of controllers and policies",
        description="Runs every controller on the same seeded episodes and writes "
        "DIR/episodes.csv, DIR/episodes.json, DIR/summary.json, DIR/summary.md, DIR/rmse.png. "
        "Controllers: paper[:EST[:POST]] (EST in kfri,tsk,none,oracle; POST in hold,literal), "
        "tuned:FILE.json[:EST[:POST]] (a uam-gym tune result), [ppo|sac|td3:]FILE.zip (an SB3 "
        "policy); label any as LABEL=SPEC.",
    )
    e.add_argument("--controllers", type=_names, required=True,
                   help="comma-separated controller specs")
    e.add_argument("--seeds", type=_ints, default=list(range(2000, 2030)),
                   help="episode seeds (default 2000-2029, the benchmark's test seeds: never "
                   "used in training, tuning or model selection)")
    e.add_argument("--scenarios", type=_names, default=["paper", "randomized"],
                   help="comma-separated: paper (one deterministic run), randomized")
    e.add_argument("--reference", default=None, help="label of the reference (default: first)")
    e.add_argument("--bootstrap-seed", type=int, default=0)
    e.add_argument("--out", default="out/evaluate", help="output directory")
    e.add_argument("--no-progress", action="store_true", help="no progress bar")
    e.add_argument("--no-figure", action="store_true", help="skip rmse.png")
    e.set_defaults(func=_cmd_evaluate)

    u = sub.add_parser(
        "tune",
        help="tune the analytic controller's gains with Optuna",
        description="Optuna (seeded TPE) over rho_1, rho_2, s_hold and the Gamma scale on "
        "training seeds; the objective is the steady-state position and joint RMSE relative "
        "to the paper's gains on the same seeds. Writes DIR/best.json (for "
        "`uam-gym evaluate --controllers tuned:DIR/best.json`) and DIR/trials.csv.",
    )
    u.add_argument("--trials", type=int, default=60)
    u.add_argument("--seeds", type=_ints, default=list(range(100, 120)),
                   help="tuning seeds (default 100-119; keep them apart from evaluation's)")
    u.add_argument("--sampler-seed", type=int, default=0)
    u.add_argument("--scenario", choices=["randomized", "paper"], default="randomized")
    u.add_argument("--estimator", choices=["kfri", "tsk", "none", "oracle"], default="kfri")
    u.add_argument("--out", default="out/tune", help="output directory")
    u.add_argument("--no-progress", action="store_true")
    u.set_defaults(func=_cmd_tune)

    # Listed for --help; main() hands `bench ...` to uam_gym.bench before parsing.
    sub.add_parser("bench", help="steps/s of the environments (python -m uam_gym.bench), "
                   "its arguments passed through", add_help=False)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["bench"]:
        # Everything after `bench` is the bench's own (argparse's REMAINDER would refuse a
        # leading option such as --help).
        from uam_gym import bench

        return int(bench.main(argv[1:]) or 0)
    args = build_parser().parse_args(argv)
    args.argv = argv
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130
    except (RuntimeError, ValueError, FileNotFoundError) as e:
        print(f"uam-gym {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
