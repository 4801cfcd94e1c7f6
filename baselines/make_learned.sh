#!/usr/bin/env bash
# Learned control against each level's best analytic law (issue "learned control that can
# win on the hardware"), into the package data uam_gym/data/levels/<level>/<method>/:
#   residual-law-ppo/s<seed>.zip  PPO residual on the level's best analytic law:
#                                 `realistic` on its tuned PD (levels/realistic/tuned-pd/s0.json,
#                                 estimator none), `underactuated` on the geometric cascade
#                                 (default gains, estimator none); uam_gym/data/configs/ppo_law.yml
#   direct-ppo/s<seed>.zip        PPO commanding the rotors and servos (UAMDirect-v0): 1M steps
#                                 on `actuated`, then 1M on `realistic` (--curriculum), under
#                                 the smooth cost bound (baselines/configs/ppo_direct_smooth.yml)
#   residual-ppo/s0.zip           (`delayed`) PPO residual on the paper's law with K-FRI,
#                                 baselines/configs/ppo_delayed.yml (survival reward)
# Training seeds 0, 16 and 32 (environment streams 0-15, 16-31, 32-47) on `realistic` and
# `underactuated` (and the direct policy); 2M agent steps per residual seed, 2M for the direct
# policy (both stages), 1M for delayed.
# The package gets each policy without its optimizer state (uam_gym.training.train.
# strip_optimizer: same actions, a third of the size) and the trainer's record beside it.
# Two lanes (LANE=0, LANE=1, one per core; alone: everything in sequence), about 45 and 90 minutes
# each on this 2-core machine. Resumable: a run whose zip is in the package data is skipped.
set -euo pipefail
cd "$(dirname "$0")/.."
runs="${RUNS:-runs/learned}"
lane="${LANE:-all}"
data=uam_gym/data/levels

train() {  # LEVEL METHOD SEED STEPS ARGS...
  local level=$1 method=$2 seed=$3 steps=$4
  shift 4
  [ -f "$data/$level/$method/s$seed.zip" ] && return 0
  local dir="$runs/$level/$method/s$seed"
  uam-gym train --scenario "$level" --seed "$seed" --timesteps "$steps" --out "$dir" \
    --no-progress "$@"
  python -c "import sys; from uam_gym.training.train import strip_optimizer; \
strip_optimizer(sys.argv[1], sys.argv[2])" "$dir/model.zip" "$data/$level/$method/s$seed.zip"
  cp "$dir/train.json" "$data/$level/$method/s$seed.json"
}

if [ "$lane" = all ] || [ "$lane" = 0 ]; then
  for seed in 0 16 32; do
    train realistic residual-law-ppo "$seed" 2000000 --env residual --config ppo-law \
      --base "$data/realistic/tuned-pd/s0.json"
  done
  train delayed residual-ppo 0 1000000 --env residual \
    --config baselines/configs/ppo_delayed.yml --base paper:kfri
fi
if [ "$lane" = all ] || [ "$lane" = 1 ]; then
  for seed in 0 16 32; do
    train underactuated residual-law-ppo "$seed" 2000000 --env residual --config ppo-law \
      --base geometric
  done
  for seed in 0 16 32; do
    train realistic direct-ppo "$seed" 1000000 --env direct \
      --config baselines/configs/ppo_direct_smooth.yml --curriculum actuated:1000000
  done
fi
