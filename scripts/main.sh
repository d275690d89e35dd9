#!/usr/bin/env bash
# The main job on the built-in default configuration (see README "Quick start"): train the MLP
# compensator on the default plant in both controller regimes, then run the paper's benchmark
# suite with pid, adrc, inverse and pid+mlp in each; tables (with the paper's Tables II-III beside
# ours) on stdout, results.json and plots in results/ (tuned regime) and results/paper/ (paper
# regime). Extra arguments go to both bench runs (e.g. --seeds 3, --no-plots).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/python -m gimbal_agents.train_compensator --out results/compensator.json
.venv/bin/python -m gimbal_agents.train_compensator --regime paper --out results/paper/compensator.json
echo
echo "################ regime 'tuned' (the tuned defaults) ################"
.venv/bin/gimbal-gym bench paper --controllers pid,adrc,inverse,pid+mlp:results/compensator.json --out results "$@"
echo
echo "################ regime 'paper' (the PID fitted to the paper's responses) ################"
exec .venv/bin/gimbal-gym bench paper --regime paper --controllers pid,adrc,inverse,pid+mlp:results/paper/compensator.json --out results/paper "$@"
