#!/usr/bin/env bash
# One call on a GPU machine (one command, its output folder in $OUT), run from the repository root, carry [".whl"]:
#   bash experiments/gpu/gpu_eval_engines.sh [seconds]        (default 170: what the call may spend measuring)
# One training evaluation of the paper preset (256 fixed episodes x 1,300 steps, the initial policy) under
# MuJoCo C on the host's cores and under MJX on the GPU, in one process (scripts/eval_engine_cost.py): what
# `crane_mjx.train --eval-backend native` would save an MJX run per evaluation.  Native first: its result
# is the new one (MJX's steady evaluation, 10.33 s on an H100, is in docs/performance.md); the JSON is
# written after each engine, so a call cut short returns what it measured.
set -uo pipefail
seconds=${1:-170}
source experiments/gpu/site_packages.sh
noise="Failed to import warp\|Failed to import mujoco_warp\|cuda_timer.cc"
{ nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader; nproc; } | tee "$OUT/device.txt"
timeout "$seconds" python3 scripts/eval_engine_cost.py --backends native mjx --repeats 1 \
  --json "$OUT/eval_engine_cost.json" 2>&1 | grep -v "$noise" | tee "$OUT/eval_engine_cost.log"
ls -la "$OUT"
