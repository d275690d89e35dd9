#!/usr/bin/env bash
# Set-up on a fresh machine: a virtual environment in .venv with gimbal-gym built from this tree
# (Rust extension via maturin) and installed with the given extras.
# Usage: bash scripts/setup.sh [EXTRAS]      e.g. bash scripts/setup.sh test
#        bash scripts/setup.sh rllib         a separate .venv-rllib with the test and rllib extras
#
# RLlib (ray[rllib]) pins an older gymnasium (==1.2.2 in ray 2.61) than the newest the core is
# tested on, so its extra goes into its own venv, .venv-rllib; it shares the uv cache of .venv
# when that exists, so that torch's wheels hard-link from there instead of downloading again.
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
venv=.venv
cache=.venv/.uv-cache
rllib=
if [ "$extras" = rllib ]; then
    venv=.venv-rllib
    extras=test,rllib
    rllib=1
    [ -d .venv ] || cache=.venv-rllib/.uv-cache
fi
if [ ! -x $venv/bin/python ]; then
    echo "== creating $venv with $($python --version)"
    "$python" -m venv $venv
fi
command -v cargo >/dev/null || { echo "error: cargo (the Rust toolchain) is required to build gimbal-gym" >&2; exit 1; }
# The wheel: the project's build backend (scripts/build_backend: maturin, which packs the Rust
# extension and envs/gimbal_gym, plus agents/gimbal_agents) builds one abi3 wheel into target/dist,
# which is then installed with the extras. The RLlib venv reuses the wheel that the last build
# (e.g. .venv's set-up just before) left there when no source file is newer than it: a second
# Rust build costs minutes, and the abi3 wheel fits any CPython >= 3.10.
dist=target/dist
wheel=
if [ -n "$rllib" ]; then
    candidate=$(ls -t $dist/gimbal_gym-*-cp310-abi3-*.whl 2>/dev/null | head -n 1 || true)
    if [ -n "$candidate" ] && [ -z "$(find pyproject.toml Cargo.toml Cargo.lock build.rs src proto envs/gimbal_gym \
        agents/gimbal_agents scripts/build_backend -type f \( -name '*.rs' -o -name '*.py' -o -name '*.pyi' \
        -o -name '*.json' -o -name '*.toml' -o -name '*.lock' -o -name '*.proto' -o -name py.typed \) \
        -newer "$candidate" -print -quit)" ]; then
        echo "== reusing $candidate (no source file is newer)"
        wheel=$candidate
    fi
fi
if [ ! -x $venv/bin/uv ]; then
    $venv/bin/python -m pip install --quiet --disable-pip-version-check --no-cache-dir "uv>=0.5"
fi
export UV_CACHE_DIR=${UV_CACHE_DIR:-$cache}
if [ -z "$wheel" ]; then
    echo "== building the gimbal-gym wheel into $dist"
    mkdir -p $dist
    rm -f $dist/gimbal_gym-*.whl
    $venv/bin/uv build --quiet --wheel --out-dir $dist --python $venv/bin/python .
    wheel=$(ls -t $dist/gimbal_gym-*.whl | head -n 1)
fi
spec="gimbal-gym @ file://$PWD/$wheel"
[ -n "$extras" ] && spec="gimbal-gym[$extras] @ file://$PWD/$wheel"
echo "== installing $spec into $venv"
# --reinstall-package: a wheel of the same version as the installed one replaces it all the same
$venv/bin/uv pip install --quiet --python $venv/bin/python --reinstall-package gimbal-gym "$spec"
