#!/usr/bin/env bash
# The installed package, as a user gets it: builds the release wheel (abi3), installs it into a
# fresh venv in a temporary folder with no Rust toolchain on PATH, and runs it from another
# directory: import + gym.make, the shipped baselines by name (uam-gym evaluate), training from
# the default config shipped in the wheel, and uam-gym reproduce when the core has it.
#
#   bash scripts/check_wheel.sh            # from the checkout, with maturin on PATH or in the
#                                          # active venv (the test extra has it)
#
# The fresh venv installs the wheel and its declared dependencies from the package index (pip's
# cache is used). The rl extra's torch stack is several GB, so by default it is borrowed, read
# only, from the venv of the python that runs this script (a .pth line appended after the fresh
# venv's own site-packages: the wheel's uam_gym and its dependencies come first, the borrowed
# folder's .pth files are not run, so the checkout is not importable); CHECK_WHEEL_RL=install
# installs uam-gym[rl] into the fresh venv instead, CHECK_WHEEL_RL=none skips the policy steps.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
py=$(command -v python || command -v python3)
rl_mode=${CHECK_WHEEL_RL:-borrow}
tmp=$(mktemp -d "${TMPDIR:-/tmp}/uam-wheel.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
now() { date +%s.%N; }
secs() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.1f", b - a }'; }

# --- build ---------------------------------------------------------------------------------
if command -v maturin >/dev/null; then maturin=(maturin); else maturin=("$py" -m maturin); fi
t0=$(now)
# The Rust core is rebuilt for this build (pyo3's build config differs from pip's editable
# build, ~40 s of CPU here); target/ is shared, so the other crates are reused.
"${maturin[@]}" build --release --quiet -i "$py" --out "$tmp/dist" >"$tmp/build.log" 2>&1 \
  || { cat "$tmp/build.log" >&2; exit 1; }
t_build=$(secs "$t0" "$(now)")
wheels=("$tmp"/dist/*.whl)
[ "${#wheels[@]}" -eq 1 ] || { echo "expected one wheel, got ${wheels[*]}" >&2; exit 1; }
wheel=${wheels[0]}
name=$(basename "$wheel")
case "$name" in
  uam_gym-*-cp310-abi3-*.whl) ;;
  *) echo "not an abi3 (cp310) wheel: $name" >&2; exit 1 ;;
esac
size_kb=$(( $(stat -c %s "$wheel") / 1024 ))

# The wheel's contents: one core, the package data, the README as long description.
"$py" - "$wheel" "$root/README.md" <<'PY'
import sys
import zipfile

wheel, readme = sys.argv[1], sys.argv[2]
with zipfile.ZipFile(wheel) as z:
    names = z.namelist()
    meta = z.read(next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
cores = [n for n in names if n.startswith("uam_gym/_core.") and not n.endswith(".pyi")]
assert len(cores) == 1, f"expected one uam_gym/_core extension, got {cores}"
data = {"uam_gym/data/policies/residual_ppo.zip", "uam_gym/data/policies/gains_ppo.zip",
        "uam_gym/data/tuned/best.json", "uam_gym/data/configs/ppo.yml",
        "uam_gym/data/configs/sac.yml", "uam_gym/data/configs/td3.yml", "uam_gym/py.typed",
        "uam_gym/data/configs/ppo_suite.yml", "uam_gym/data/configs/sac_suite.yml",
        "uam_gym/data/levels/realistic/tuned/s0.json",
        "uam_gym/data/levels/realistic/gains-ppo/s32.zip",
        "uam_gym/data/levels/realistic/gains-ppo/s32.json",
        "uam_gym/data/levels/hard/sac-residual/s0.zip"}
assert data <= set(names), f"package data missing from the wheel: {sorted(data - set(names))}"
head, _, body = meta.partition("\n\n")
assert "Description-Content-Type: text/markdown" in head, "README is not the long description"
text = open(readme, encoding="utf-8").read()
assert body.strip() == text.strip(), "METADATA's description is not README.md"
print(f"wheel contents ok: {len(names)} files, {cores[0]}, package data, README as description")
PY

# --- a fresh venv, no Rust, another directory ----------------------------------------------
clean_path=""
IFS=: read -ra dirs <<<"$PATH"
for d in "${dirs[@]}"; do
  [ -n "$d" ] || continue
  if [ -e "$d/cargo" ] || [ -e "$d/rustc" ] || [ -e "$d/rustup" ]; then continue; fi
  [ -n "${VIRTUAL_ENV:-}" ] && [ "$d" = "$VIRTUAL_ENV/bin" ] && continue
  clean_path="${clean_path:+$clean_path:}$d"
done
base_python=$("$py" -c 'import sys, os; print(os.path.join(sys.base_prefix, "bin", "python3"))')
"$base_python" -m venv "$tmp/venv"
run() {  # a command in the fresh venv: its bin first, no cargo/rustc, no PYTHONPATH
  (cd "$tmp/run" && env -u PYTHONPATH -u VIRTUAL_ENV -u CARGO_HOME -u RUSTUP_HOME \
    -u UAM_REPRODUCE_BIN PATH="$tmp/venv/bin:$clean_path" "$@")
}
mkdir -p "$tmp/run"
if run sh -c 'command -v cargo || command -v rustc'; then
  echo "cargo/rustc still on the stripped PATH" >&2; exit 1
fi
run python -m pip install -q --upgrade pip
t0=$(now)
run python -m pip install -q "$wheel"
t_install=$(secs "$t0" "$(now)")

rl=no
case "$rl_mode" in
  install)
    run python -m pip install -q "$wheel[rl]"
    rl=installed ;;
  borrow)
    site=$("$py" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
    if "$py" -c 'import stable_baselines3, torch, tensorboard' 2>/dev/null; then
      own=$(run python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
      echo "$site" >"$own/zz_borrowed_rl_stack.pth"
      rl="borrowed from $site"
    else
      echo "SKIP policy steps: $py has no stable_baselines3/torch to borrow" >&2
    fi ;;
  none) ;;
  *) echo "CHECK_WHEEL_RL=$rl_mode: allowed borrow, install, none" >&2; exit 2 ;;
esac

# --- run it ----------------------------------------------------------------------------------
run python - "$tmp/venv" <<'PY'
import sys

import gymnasium as gym
import numpy as np

import uam_gym
from uam_gym import baselines

assert uam_gym.__file__.startswith(sys.argv[1]), f"uam_gym imported from {uam_gym.__file__}"
for env_id in uam_gym.ENV_IDS:
    env = gym.make(env_id, scenario="randomized")
    obs, info = env.reset(seed=0)
    for _ in range(50):  # the zero action: the paper's controller, which does not diverge
        obs, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
    assert obs.shape == (36,) and np.isfinite(reward) and not terminated
for name, path in baselines.shipped().items():
    assert path.is_file() and path.is_relative_to(sys.argv[1]), (name, path)
print(f"import, gym.make and the shipped files ok ({uam_gym.__file__})")
PY
run uam-gym --version

controllers=paper,tuned
[ "$rl" = no ] || controllers=paper,tuned,residual-ppo,gains-ppo
run uam-gym evaluate --controllers "$controllers" --seeds 2000-2001 --scenarios randomized \
  --out "$tmp/run/evaluate" --no-progress --no-figure >/dev/null
grep -q '| tuned |' "$tmp/run/evaluate/summary.md"
echo "uam-gym evaluate --controllers $controllers: ok"
if [ "$rl" != no ]; then
  # A hardware level's own baselines (every training seed), from the wheel's package data.
  run uam-gym evaluate --controllers paper,shipped --seeds 2000-2001 --scenarios realistic \
    --max-episode-steps 400 --out "$tmp/run/levels" --no-progress --no-figure >/dev/null
  grep -q '| `realistic` | gains-ppo | s0, s16, s32 |' "$tmp/run/levels/table.md"
  echo "uam-gym evaluate --controllers paper,shipped --scenarios realistic: ok"
fi

if [ "$rl" != no ]; then
  # The default config (ALGO.yml) comes from the wheel's package data.
  run uam-gym train --env gains --timesteps 512 --n-envs 2 --checkpoint-freq 100000 \
    --no-progress --out "$tmp/run/train" 2>/dev/null
  grep -q "uam_gym/data/configs/ppo.yml" "$tmp/run/train/train.json"
  echo "uam-gym train from the shipped default config: ok"
fi

if run python -c 'import sys, uam_gym._core as c; sys.exit(0 if hasattr(c, "reproduce") else 1)'
then
  run uam-gym reproduce --out "$tmp/run/reproduce" --duration 2 >/dev/null
  [ -s "$tmp/run/reproduce/summary.json" ]
  echo "uam-gym reproduce --duration 2: ok"
else
  echo "SKIP uam-gym reproduce: this core has no _core.reproduce yet (it still needs cargo" \
    "and a checkout)"
fi

echo "wheel $name: ${size_kb} KiB, built in ${t_build} s, installed (with its" \
  "dependencies) in ${t_install} s; rl stack: $rl"
