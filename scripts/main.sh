#!/usr/bin/env bash
# The main job from a fresh clone, set-up included: a venv with the package and its RL extra
# (maturin builds the Rust core), the paper reproduction (uam-gym reproduce: Table I beside the
# paper's, Figs 2-4, rule count) and a seeded, paired evaluation of the shipped policies against
# the analytic controllers on held-out seeds. Full outputs in out/; the tables and figures the
# README shows are copied to docs/results/.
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
# choice of the PPO configuration 1000-1019 (baselines/README.md).
uam-gym evaluate --no-progress --seeds 2000-2029 --scenarios paper,randomized \
  --controllers "paper,paper:tsk,paper:oracle,paper:none,paper:literal,\
tuned=tuned:baselines/tuned/best.json,\
residual-ppo=baselines/policies/residual_ppo.zip,gains-ppo=baselines/policies/gains_ppo.zip" \
  --out "$out/evaluate"

mkdir -p docs/results/reproduce docs/results/evaluate
cp "$out"/reproduce/{summary.json,table_i.md,fig2_estimation_errors.png,fig3_position_attitude.png,fig4_joints.png,fig5_rule_count.png} docs/results/reproduce/
cp "$out"/evaluate/{summary.md,summary.json,episodes.csv,rmse.png} docs/results/evaluate/
echo "tables and figures: docs/results/ (full outputs: $out/)"
