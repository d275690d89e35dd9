#!/usr/bin/env bash
# Set-up on a fresh machine: a virtual environment in .venv with gimbal-gym built from this tree
# (Rust extension via maturin) and installed with the given extras.
# Usage: bash scripts/setup.sh [EXTRAS]      e.g. bash scripts/setup.sh test
set -euo pipefail
cd "$(dirname "$0")/.."
extras=${1:-}
python=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
    echo "== creating .venv with $($python --version)"
    "$python" -m venv .venv
fi
command -v cargo >/dev/null || { echo "error: cargo (the Rust toolchain) is required to build gimbal-gym" >&2; exit 1; }
spec="."
[ -n "$extras" ] && spec=".[$extras]"
echo "== building and installing gimbal-gym ($spec) into .venv"
# No pip cache: the `sb3` extra pulls torch's CUDA wheels (about 3 GB compressed, 5 GB installed),
# and a cached second copy of them would only cost disk on a fresh machine.
.venv/bin/python -m pip install --quiet --disable-pip-version-check --no-cache-dir "$spec"
