#!/usr/bin/env bash
# The main job from a fresh clone: the paper reproduction (Rust binary).
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-out/reproduce}"
cargo run --release --bin uam-reproduce -- --out "$out" --estimators kfri,tsk,none,oracle
