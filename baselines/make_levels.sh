#!/usr/bin/env bash
# The hardware levels' baselines (issue "baselines on the suite"), into the package data
# uam_gym/data/levels/<level>/<method>/ (uam_gym.baselines.for_level; the table of
# `bash scripts/main.sh` evaluates every one of them):
#   tuned/s0.json            `uam-gym tune --objective absolute`, 60 trials on seeds 100-119
#                            (the budget of randomized's `tuned`), TPE sampler seed 0
#   residual-ppo/s<seed>.zip  PPO on UAMResidual-v0, uam_gym/data/configs/ppo_suite.yml
#   gains-ppo/s<seed>.zip     PPO on UAMGains-v0, ppo_suite.yml
#   sac-residual/s<seed>.zip  SAC on UAMResidual-v0, sac_suite.yml
# (ppo.yml and sac.yml with a termination penalty that makes lasting longer pay, and a
# gain schedule that reaches the level's tuned gains: the measurements are in ppo_suite.yml)
# (+ s<seed>.json beside each zip: the trainer's record, with its budget and wall time).
# Training seeds 0, 16 and 32 on `realistic` (environment streams 0-15, 16-31, 32-47: disjoint),
# seed 0 on the other levels with half the budget. Budgets (TIMESTEPS_PPO, TIMESTEPS_SAC) are
# sized so that all of it fits in about 100 minutes on this 2-core machine with two lanes
# (LANE=0 and LANE=1, one per core, after LANE=tune; `bash baselines/make_levels.sh` alone runs
# everything in sequence). Needs the rl extra.
set -euo pipefail
cd "$(dirname "$0")/.."
runs="${RUNS:-runs/levels}"
# `realistic` (3 training seeds) gets the full budget, the other levels (1 seed) half of it.
ppo_steps="${TIMESTEPS_PPO:-1000000}"
sac_steps="${TIMESTEPS_SAC:-150000}"
lane="${LANE:-all}"
data=uam_gym/data/levels
levels=(actuated realistic underactuated hard)

if [ "$lane" = all ] || [ "$lane" = tune ]; then
  for level in "${levels[@]}"; do
    uam-gym tune --scenario "$level" --objective absolute --trials 60 --seeds 100-119 \
      --sampler-seed 0 --out "$runs/$level/tuned" --no-progress
    mkdir -p "$data/$level/tuned"
    cp "$runs/$level/tuned/best.json" "$data/$level/tuned/s0.json"
    cp "$runs/$level/tuned/trials.csv" "$data/$level/tuned/s0.trials.csv"
  done
fi

# One training run: LEVEL METHOD SEED. A run whose zip is already in the package data is
# skipped (delete the zip to retrain it): an interrupted script resumes where it stopped.
train() {
  local level=$1 method=$2 seed=$3 env algo steps
  [ -f "$data/$level/$method/s$seed.zip" ] && return 0
  case $method in
    residual-ppo) env=residual algo=ppo steps=$ppo_steps ;;
    gains-ppo) env=gains algo=ppo steps=$ppo_steps ;;
    sac-residual) env=residual algo=sac steps=$sac_steps ;;
  esac
  [ "$level" = realistic ] || steps=$((steps / 2))
  local dir="$runs/$level/$method/s$seed"
  uam-gym train --env "$env" --algo "$algo" --scenario "$level" --seed "$seed" \
    --config "uam_gym/data/configs/${algo}_suite.yml" --timesteps "$steps" --out "$dir" \
    --no-progress
  mkdir -p "$data/$level/$method"
  cp "$dir/model.zip" "$data/$level/$method/s$seed.zip"
  cp "$dir/train.json" "$data/$level/$method/s$seed.json"
}

# Two lanes of about equal cost, `realistic` first in each (wall times: the s<seed>.json).
if [ "$lane" = all ] || [ "$lane" = 0 ]; then
  for seed in 0 16 32; do train realistic residual-ppo "$seed"; done
  for seed in 0 16 32; do train realistic sac-residual "$seed"; done
  train actuated residual-ppo 0
  train underactuated residual-ppo 0
  train actuated sac-residual 0
fi
if [ "$lane" = all ] || [ "$lane" = 1 ]; then
  for seed in 0 16 32; do train realistic gains-ppo "$seed"; done
  for level in actuated underactuated hard; do train "$level" gains-ppo 0; done
  train hard residual-ppo 0
  train underactuated sac-residual 0
  train hard sac-residual 0
fi
