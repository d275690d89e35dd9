#!/usr/bin/env bash
# The main job on the built-in default configuration (see README "Quick start").
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/python -m gimbal_gym.demo "$@"
