#!/usr/bin/env bash
# The main job on the built-in default configuration (see README "Quick start"): train the MLP
# compensator on the default plant, then run the paper's benchmark suite with pid, adrc, inverse
# and pid+mlp; tables (with the paper's figures beside ours) on stdout, results.json and plots in
# results/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/python -m gimbal_agents.train_compensator --out results/compensator.json
exec .venv/bin/gimbal-gym bench --suite paper --controllers pid,adrc,inverse,pid+mlp:results/compensator.json --out results "$@"
