#!/usr/bin/env bash
# Publishes a main-job run: copies the tables and figures the README shows from the output
# folder of `bash scripts/main.sh` (default out/) into docs/results/. Run it on purpose, after
# main.sh, and commit docs/results/ with what changed.
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-out}"

reproduce=(summary.json table_i.md fig2_estimation_errors.png fig3_position_attitude.png
  fig4_joints.png fig5_rule_count.png)
evaluate=(summary.md summary.json episodes.csv rmse.png table.md table.csv table.json profiles.png
  survival.png ladder.png)
missing=()
for f in "${reproduce[@]}"; do [ -f "$out/reproduce/$f" ] || missing+=("$out/reproduce/$f"); done
for f in "${evaluate[@]}"; do [ -f "$out/evaluate/$f" ] || missing+=("$out/evaluate/$f"); done
if [ "${#missing[@]}" -gt 0 ]; then
  echo "publish_results.sh: missing ${missing[*]} (run bash scripts/main.sh $out first)" >&2
  exit 2
fi

mkdir -p docs/results/reproduce docs/results/evaluate
for f in "${reproduce[@]}"; do cp "$out/reproduce/$f" docs/results/reproduce/; done
for f in "${evaluate[@]}"; do cp "$out/evaluate/$f" docs/results/evaluate/; done
echo "copied $out/reproduce and $out/evaluate tables and figures to docs/results/"
