#!/usr/bin/env bash
# Regenerates every shipped baseline, one after the other (the machine has 2 cores):
#   baselines/tuned/best.json            the tuned analytic controller (Optuna, training seeds)
#   baselines/policies/residual_ppo.zip  the residual policy (+ .json: command, seed, wall time)
#   baselines/policies/gains_ppo.zip     the gain-schedule policy (+ .json)
# Needs the package installed with its rl extra (scripts/main.sh sets that up). Then
# `bash scripts/main.sh` evaluates them and regenerates docs/results/.
set -euo pipefail
cd "$(dirname "$0")/.."
runs="${RUNS:-runs}"

uam-gym tune --trials 60 --seeds 100-119 --sampler-seed 0 --out baselines/tuned --no-progress

for env in residual gains; do
  uam-gym train --env "$env" --algo ppo --seed 0 --timesteps "${TIMESTEPS:-3000000}" \
    --out "$runs/${env}_ppo" --no-progress
  cp "$runs/${env}_ppo/model.zip" "baselines/policies/${env}_ppo.zip"
  cp "$runs/${env}_ppo/train.json" "baselines/policies/${env}_ppo.json"
done
