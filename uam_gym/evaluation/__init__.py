"""Paired, seeded evaluation of controllers (``uam-gym evaluate``), in rooms:

- :mod:`~uam_gym.evaluation.controllers`: the controller specs, tuned gains, SB3 policies;
- :mod:`~uam_gym.evaluation.episodes`: running the episodes, one Rust batch per chunk;
- :mod:`~uam_gym.evaluation.distributed`: the same chunks as Ray tasks;
- :mod:`~uam_gym.evaluation.stats`: the statistics (intervals, IQM, bootstrap);
- :mod:`~uam_gym.evaluation.report`: the summary, the tables and the files written;
- :mod:`~uam_gym.evaluation.figures`: the figures.

The names below are the evaluation's API, re-exported from those modules.
"""

from uam_gym.evaluation.controllers import (
    Controller,
    load_gains,
    parse_controller,
    parse_controllers,
    plan,
    training_action_kwargs,
)
from uam_gym.evaluation.episodes import episode_row, evaluate, jobs, run_episodes
from uam_gym.evaluation.report import summarize, table, write

__all__ = [
    "Controller",
    "episode_row",
    "evaluate",
    "jobs",
    "load_gains",
    "parse_controller",
    "parse_controllers",
    "plan",
    "run_episodes",
    "summarize",
    "table",
    "training_action_kwargs",
    "write",
]
