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
  python -m pip install -q -e ".[test,ray]"
  # The newest gymnasium for the main run, also in a .venv that an earlier run left with
  # RLlib's (pip then warns that ray[rllib] wants its pin; the RLlib step below restores it).
  python -m pip install -q --upgrade gymnasium
  ruff check .
  # The installed package: the release wheel in a fresh venv without Rust, run from another
  # folder (scripts/check_wheel.sh; about 4 minutes here, 100 s of it the release build).
  bash scripts/check_wheel.sh
  python -m pytest -q tests
  # RLlib pins gymnasium (Ray 2.61: ==1.2.2), so its extra comes after the run on the newest
  # gymnasium: the RLlib tests, and the Gymnasium API tests again on RLlib's gymnasium.
  # Only the extra's own requirements, read from the installed metadata: reinstalling the
  # package can rebuild the core (once 3.7 minutes here).
  python - <<'PY' | xargs python -m pip install -q
import re
from importlib.metadata import requires

for r in requires("uam-gym") or []:
    req, _, marker = r.partition(";")
    if re.search(r"extra\s*==\s*['\"]rllib['\"]", marker) and not req.startswith("uam-gym"):
        print(req.strip())
PY
  python -m pytest -q tests/test_ray.py -k "rllib or steady_state"
  python -m pytest -q tests/test_env_api.py tests/test_vector_api.py
fi
