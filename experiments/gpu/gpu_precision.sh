#!/usr/bin/env bash
# One call on a GPU machine (one command, its output folder in $OUT), run from the repository root,
# carry [".whl", ".jax_cache_gpu_xz"]:
#   bash experiments/gpu/gpu_precision.sh [policy run] [checkpoint] [episodes]
#   (defaults: experiments/policies_paper/tracking_rrl, its best, 300 = the study's training group)
# Does TF32 change what MJX's physics does with a trained policy?  The same policy on the same study episodes
# under MJX on the GPU, once with float32 matrix products in float32 (JAX_DEFAULT_MATMUL_PRECISION=highest,
# what crane_mjx sets since 2026-12-25) and once with JAX's default, which multiplies float32 matrices in TF32
# on Ampere and later cards (crane_mjx._xla).  The default policy was trained under native physics and lifts
# 97.7 % of these episodes under native physics and under MJX on a CPU: a lower number with TF32 says the
# physics, not only the training, differs on the card.  Each evaluation writes its JSON as it ends, so a call
# cut short returns what it measured.  Each is a new process and compiles its MJX programs (~2-3 min cold).
set -uo pipefail
policy=${1:-experiments/policies_paper/tracking_rrl}
checkpoint=${2:-best}
episodes=${3:-300}
source experiments/gpu/site_packages.sh
source experiments/gpu/pack_cache.sh
export CRANE_MJX_CACHE=$PWD/.jax_cache_gpu
noise="Failed to import warp\|Failed to import mujoco_warp\|cuda_timer.cc"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/device.txt"
for precision in ${PRECISIONS:-highest default}; do  # PRECISIONS=default for one of them
  JAX_DEFAULT_MATMUL_PRECISION=$precision timeout 270 python3 -m crane_mjx.evaluate --policy "$policy" \
    --checkpoint "$checkpoint" --episodes "$episodes" --backend mjx --no-progress \
    --json "$OUT/study_${checkpoint}_mjx_$precision.json" 2>&1 | grep -v "$noise" | tee "$OUT/eval_$precision.log"
done
pack_cache
ls -la "$OUT"
