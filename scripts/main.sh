#!/usr/bin/env bash
# The main job on the built-in default configuration (see README "Quick start"): the paper's
# benchmark suite on the default plant; tables on stdout, results.json and plots in results/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/gimbal-gym bench --suite paper --controllers pid,adrc,inverse --out results "$@"
