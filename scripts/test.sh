#!/usr/bin/env bash
# Every test, from a fresh clone: Rust lint + tests, then (once the Python package exists)
# a venv with the package and its test extras, ruff, the wheel check and pytest.
set -euo pipefail
cd "$(dirname "$0")/.."

cargo fmt --all -- --check
cargo clippy --all-targets -- -D warnings
# The PyO3 bindings (feature `python`) are linted too; plain builds never need Python.
cargo clippy --all-targets --features python -- -D warnings
cargo test --release

if [ -f pyproject.toml ]; then
  python3 -m venv .venv
  # shellcheck disable=SC1091
  source .venv/bin/activate
  python -m pip install -q --upgrade pip
  # Builds the Rust extension uam_gym._core (maturin, release profile) into the package.
  python -m pip install -q -e ".[test]"
  ruff check .
  # The installed package: the release wheel in a fresh venv without Rust, run from another
  # folder (scripts/check_wheel.sh; about 4 minutes here, 100 s of it the release build).
  bash scripts/check_wheel.sh
  python -m pytest -q tests
fi
