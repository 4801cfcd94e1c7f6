#!/usr/bin/env bash
# The tuned gains of the other laws per hardware level (shipped as
# uam_gym/data/levels/<level>/tuned-<law>/s0.json): Optuna's seeded TPE, the absolute
# objective, tuning seeds 100-119 (disjoint from the test seeds 2000-2099), no estimate.
# Usage: bash baselines/tune_laws.sh [OUT] [TRIALS]   (OUT default out/tune-laws; MPC_TRIALS=6)
set -euo pipefail
out="${1:-out/tune-laws}"
trials="${2:-40}"
for pair in pd:realistic pd:actuated pd:hard geometric:underactuated geometric:hard \
    geometric:realistic geometric:actuated; do
  law="${pair%%:*}"
  level="${pair#*:}"
  uam-gym tune --law "$law" --scenario "$level" --objective absolute --estimator none \
    --trials "$trials" --seeds 100-119 --sampler-seed 0 --no-progress --out "$out/$level-$law"
done
# The constrained MPC (docs/model.md §5.2) on the quadrotor level, where it is the best law:
# 6 trials (a 40-s MPC episode costs 5-9 s of one core, about 17 minutes for the study).
uam-gym tune --law mpc --scenario underactuated --objective absolute --estimator none \
  --trials "${MPC_TRIALS:-6}" --seeds 100-119 --sampler-seed 0 --no-progress \
  --out "$out/underactuated-mpc"
# `hard`, where the MPC is the witness: 24 trials on 12 seeds (about an hour of one core),
# shipped as uam_gym/data/levels/hard/tuned-mpc/s0.json.
uam-gym tune --law mpc --scenario hard --objective absolute --estimator none \
  --trials "${HARD_MPC_TRIALS:-24}" --seeds 100-111 --sampler-seed 0 --no-progress \
  --out "$out/hard-mpc"
