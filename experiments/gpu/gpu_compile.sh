#!/usr/bin/env bash
# One call on a GPU machine (one command, its output folder in $OUT), run from the repository root, carry [".whl"]:
#   bash experiments/gpu/gpu_compile.sh
# How much of a fresh GPU training run's compilation XLA's GEMM autotuning is: the paper preset (full system,
# MJX, 1,024 envs) from a cold compilation cache, one epoch (2,048,000 steps, evaluations at 0 and 2,048,000),
# once with the default XLA flags and once with XLA_FLAGS=--xla_gpu_autotune_level=0, one process after the
# other. Every line of each run's log is prefixed with the seconds since that process started
# ($OUT/compile_<name>.log); the last lines printed are the seconds to the first and second evaluation lines
# of each. On 2026-12-24 (H100, default flags, experiments/gpu/logs_2026-12-24/4_train_paper_full_h100) they
# came at 123 s and 251 s, of which about 100 s and 99 s were compilation.
set -uo pipefail
source experiments/gpu/site_packages.sh
noise="Failed to import warp\|Failed to import mujoco_warp\|cuda_timer.cc"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/device.txt"
run() {  # name, XLA_FLAGS
  local name=$1 flags=$2 t0=$SECONDS
  rm -rf "/tmp/cache_$name" "/tmp/run_$name"
  CRANE_MJX_CACHE=/tmp/cache_$name XLA_FLAGS=$flags timeout "${RUN_S:-265}" python3 -m crane_mjx.train --preset paper \
    --variant tracking_antiswing_rrl --logdir "/tmp/run_$name" --num-timesteps 2048000 --num-evals 2 --no-progress 2>&1 \
    | grep --line-buffered -v "$noise" \
    | while IFS= read -r line; do echo "$(( SECONDS - t0 )) s  $line"; done | tee "$OUT/compile_$name.log"
}
run default ""
run autotune0 "--xla_gpu_autotune_level=0"
for name in default autotune0; do
  echo "$name (XLA_FLAGS=$([ $name = default ] && echo '' || echo --xla_gpu_autotune_level=0)): evaluation lines at" \
    $(grep " s  step " "$OUT/compile_$name.log" | awk '{print $1 " s"}' | paste -sd' ')
done | tee "$OUT/summary.txt"
