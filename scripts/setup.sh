#!/usr/bin/env bash
# Set-up on a fresh machine: a virtual environment in .venv with gimbal-gym built from this tree
# (Rust extension via maturin) and installed with the given extras.
# Usage: bash scripts/setup.sh [EXTRAS]      e.g. bash scripts/setup.sh test
#
# The installer is uv (from PyPI, into the venv): the `sb3` extra pulls torch's CUDA wheels (about
# 3 GB compressed, 5 GB installed; PyPI has no CPU-only torch). pip keeps every downloaded archive
# until the whole install ends, so its peak disk use is about 9 GB; uv unpacks while downloading
# and hard-links from its cache, which lives inside .venv (same file system, removed with it), so
# its peak is the installed size. It is also several times faster.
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
if [ ! -x .venv/bin/uv ]; then
    .venv/bin/python -m pip install --quiet --disable-pip-version-check --no-cache-dir "uv>=0.5"
fi
echo "== building and installing gimbal-gym ($spec) into .venv"
# --reinstall-package: always rebuild this tree (uv would otherwise keep an installed build whose
# pyproject.toml has not changed, however the Rust sources have).
UV_CACHE_DIR=${UV_CACHE_DIR:-.venv/.uv-cache} .venv/bin/uv pip install --quiet \
    --python .venv/bin/python --reinstall-package gimbal-gym "$spec"
