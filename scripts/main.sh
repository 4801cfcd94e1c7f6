#!/usr/bin/env bash
# The main job from a fresh clone, set-up included: a venv with the package and its RL extra
# (maturin builds the Rust core), the paper reproduction (uam-gym reproduce: Table I beside the
# paper's, Figs 2-4, rule count) and a seeded, paired evaluation of every level's shipped
# baselines against the paper's controller on held-out seeds (the table across levels).
# Everything is written to the output folder (default out/, gitignored) and nowhere else in the
# tree: `bash scripts/publish_results.sh` copies the tables and figures the README shows into
# docs/results/.
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-out}"

# The same environment as scripts/test.sh.
python3 -m venv .venv
# shellcheck disable=SC1091
source .venv/bin/activate
python -m pip install -q --upgrade pip
python -m pip install -q -e ".[rl]"

start=$SECONDS
uam-gym reproduce --out "$out/reproduce"
echo "reproduce: $((SECONDS - start)) s"

# The table across levels x controllers: every level the core knows (uam_gym._core.PRESETS) on
# test seeds 2000-2099, never used before (training used streams 0-15, tuning 100-119, the
# choice of the PPO configuration 1000-1019: baselines/README.md); `shipped` is the paper's
# controller with each estimator and every baseline shipped for the level (uam_gym/data/,
# `uam_gym.baselines.for_level`), paired by seed against the paper's controller. Writes
# table.md/.csv/.json (termination rate, RMSE IQM, probability of improvement, actuation) and
# summary.md (means, t-intervals, paired differences), profiles.png, rmse.png.
start=$SECONDS
uam-gym evaluate --no-progress --seeds 2000-2099 --scenarios all --controllers paper,shipped \
  --out "$out/evaluate"
echo "evaluate: $((SECONDS - start)) s"

echo "results: $out/ (bash scripts/publish_results.sh $out copies them to docs/results/)"
