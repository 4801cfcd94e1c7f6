#!/usr/bin/env bash
# The tuned gains of the other laws per hardware level (shipped as
# uam_gym/data/levels/<level>/tuned-<law>/s0.json): Optuna's seeded TPE, the absolute
# objective, tuning seeds 100-119 (disjoint from the test seeds 2000-2099), no estimate.
# Usage: bash baselines/tune_laws.sh [OUT] [TRIALS]   (OUT default out/tune-laws)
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
