#!/usr/bin/env bash
# Every test, Rust and Python, after the set-up (see README "Quick start"). CI runs this.
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
echo "== Rust tests (every feature: the server's tests in src/server/ and the bindings' code too)"
# A one-off test build gains nothing from incremental compilation, which costs gigabytes of disk.
export CARGO_INCREMENTAL=${CARGO_INCREMENTAL:-0}
# `python` builds into the test binaries as well: pyo3 is used without `extension-module`, and no
# Rust test calls into Python, so they link and run without starting an interpreter (the bindings
# themselves are tested through the extension by pytest below). One build serves every target.
features=(--features python,server)
if cargo nextest --version >/dev/null 2>&1; then
    cargo nextest run --no-fail-fast "${features[@]}"
else
    cargo test --no-fail-fast --lib --tests "${features[@]}"
fi
cargo test --doc --quiet "${features[@]}"
echo "== Python package"
bash scripts/setup.sh test,sb3,ray,clients
echo "== formatting and lints"
bash scripts/lint.sh
echo "== Python tests"
.venv/bin/python -m pytest -q
echo "== RLlib tests (.venv-rllib: ray[rllib] pins an older gymnasium)"
# reuses the wheel just built for .venv and torch from .venv's uv cache (scripts/setup.sh)
bash scripts/setup.sh rllib
.venv-rllib/bin/python -m pytest -q tests/python/test_rllib.py
echo "== all tests passed in $(( $(date +%s) - start )) s"
