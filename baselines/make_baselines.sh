#!/usr/bin/env bash
# Regenerates every shipped baseline, one after the other (the machine has 2 cores), into the
# package data (uam_gym/data/, shipped in the wheel, names in uam_gym/baselines.py):
#   uam_gym/data/tuned/best.json            `tuned`: the tuned analytic controller (Optuna)
#   uam_gym/data/policies/residual_ppo.zip  `residual-ppo` (+ .json: command, seed, wall time)
#   uam_gym/data/policies/gains_ppo.zip     `gains-ppo` (+ .json)
# Training reads the shipped configs uam_gym/data/configs/ppo.yml. Needs the package installed
# with its rl extra (scripts/main.sh sets that up). Then `bash scripts/main.sh` evaluates them
# and `bash scripts/publish_results.sh` regenerates docs/results/.
set -euo pipefail
cd "$(dirname "$0")/.."
runs="${RUNS:-runs}"

uam-gym tune --trials 60 --seeds 100-119 --sampler-seed 0 --out uam_gym/data/tuned --no-progress

for env in residual gains; do
  uam-gym train --env "$env" --algo ppo --seed 0 --timesteps "${TIMESTEPS:-3000000}" \
    --out "$runs/${env}_ppo" --no-progress
  cp "$runs/${env}_ppo/model.zip" "uam_gym/data/policies/${env}_ppo.zip"
  cp "$runs/${env}_ppo/train.json" "uam_gym/data/policies/${env}_ppo.json"
done
