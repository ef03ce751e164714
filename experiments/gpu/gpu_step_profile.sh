#!/usr/bin/env bash
# One call on a GPU machine (one command, its output folder in $OUT), run from the repository root,
# carry [".whl", ".jax_cache_gpu"] (the second: experiments/gpu/gpu_parts.sh's jax_cache_gpu.tgz, untarred):
#   bash experiments/gpu/gpu_step_profile.sh
# Why the paper preset trained at 7.4k env steps/s at 4,096 envs on an H100 (gpu_parts.sh, 2026-12-24):
# 1) scripts/rollout_along_episode.py: the training env's control step along an episode (zero residual) at
#    4,096, 256 (the evaluation's batch) and 16,384 envs, chunk by chunk, with the segments and MJX's solver
#    iterations  -> $OUT/along_<n>.json / .log
# 2) scripts/train_loop_parts.py at 4,096 envs (rollout, PPO update, evaluation) with what time is left.
set -uo pipefail
start=$SECONDS; budget=${BUDGET_S:-540}
left() { echo $(( budget - (SECONDS - start) )); }
source experiments/gpu/site_packages.sh
export CRANE_MJX_CACHE=$PWD/.jax_cache_gpu
noise="Failed to import warp\|Failed to import mujoco_warp\|cuda_timer.cc"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/device.txt"
for n in 4096 256 16384; do
  t=$(( $(left) - 200 )); [ "$t" -gt 60 ] || { echo "skipped batch $n: ${t} s left"; continue; }
  [ "$t" -lt 150 ] || t=150
  timeout "$t" python3 scripts/rollout_along_episode.py --batch "$n" --chunk 50 --steps 1300 --max-seconds 60 \
    --json "$OUT/along_$n.json" 2>&1 | grep -v "$noise" | tee "$OUT/along_$n.log"
done
t=$(( $(left) - 15 ))
if [ "$t" -gt 90 ]; then
  timeout "$t" python3 scripts/train_loop_parts.py --preset paper --backend mjx --num-envs 4096 --epochs 2 \
    --epoch-steps 655360 --repeats 1 --json "$OUT/train_loop_parts_4096.json" -- --batch-size 256 2>&1 \
    | grep -v "$noise" | tee "$OUT/train_loop_parts_4096.log"
fi
ls -la "$OUT"
