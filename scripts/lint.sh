#!/usr/bin/env bash
# The house's formatting and lint rules (ARCHITECTURE.md §1): rustfmt (rustfmt.toml), clippy with
# warnings as errors with and without the `python` feature, and ruff (pyproject.toml [tool.ruff]).
# Needs the .venv of `bash scripts/setup.sh test`, which installs ruff. The test command runs it.
# Fix what it reports with:  cargo fmt && .venv/bin/ruff format && .venv/bin/ruff check --fix
set -euo pipefail
cd "$(dirname "$0")/.."
echo "== cargo fmt --check"
cargo fmt --check
echo "== ruff format --check, ruff check"
.venv/bin/ruff format --check --quiet
.venv/bin/ruff check --quiet
echo "== cargo clippy -D warnings (without and with the python feature, and with the server)"
cargo clippy --quiet --all-targets -- -D warnings
cargo clippy --quiet --all-targets --features python -- -D warnings
cargo clippy --quiet --all-targets --features python,server -- -D warnings
