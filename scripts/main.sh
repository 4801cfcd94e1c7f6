#!/usr/bin/env bash
# The main job from a fresh clone, set-up included: a venv with the package and its RL extra
# (maturin builds the Rust core), the paper reproduction (uam-gym reproduce: Table I beside the
# paper's, Figs 2-4, rule count) and a seeded, paired evaluation of the shipped policies against
# the analytic controllers on held-out seeds. Everything is written to the output folder
# (default out/, gitignored) and nowhere else in the tree: `bash scripts/publish_results.sh`
# copies the tables and figures the README shows into docs/results/.
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-out}"

# The same environment as scripts/test.sh.
python3 -m venv .venv
# shellcheck disable=SC1091
source .venv/bin/activate
python -m pip install -q --upgrade pip
python -m pip install -q -e ".[rl]"

uam-gym reproduce --out "$out/reproduce"

# Test seeds 2000-2029, never used before: training used streams 0-15, tuning 100-119, the
# choice of the PPO configuration 1000-1019 (baselines/README.md). tuned, residual-ppo and
# gains-ppo are the baselines shipped with the package (uam_gym/data/, `uam_gym.baselines`).
uam-gym evaluate --no-progress --seeds 2000-2029 --scenarios paper,randomized \
  --controllers "paper,paper:tsk,paper:oracle,paper:none,paper:literal,tuned,residual-ppo,gains-ppo" \
  --out "$out/evaluate"

echo "results: $out/ (bash scripts/publish_results.sh $out copies them to docs/results/)"
