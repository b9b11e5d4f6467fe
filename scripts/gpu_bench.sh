#!/usr/bin/env bash
# The GPU benchmark of issue 41, in one call of a few minutes on a machine with CUDA:
# wall ms of one update (CUDA-synchronised, interleaved, batch 256, after warm-up) of DDPG,
# BCDA-DDPG (default and paper-literal), TD3 and SAC with either critic on every task's
# sizes. Writes data/bench/gpu_steps.csv with the GPU's name. Usage: scripts/gpu_bench.sh [REPS]
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
PY=${PYTHON:-.venv/bin/python}
[ -x "$PY" ] || PY=python3
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader || true
exec "$PY" -m bcda bench --device cuda --reps "${1:-50}" --device-steps data/bench/gpu_steps.csv
