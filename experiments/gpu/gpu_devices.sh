#!/usr/bin/env bash
# One call on a machine with several GPUs (one command, its output folder in $OUT), from the repository root,
# carry [".whl"]:
#   bash experiments/gpu/gpu_devices.sh [counts...]        (default: 1 2 4 8, those above the GPU count dropped)
# Training throughput of the full-system recipe (paper preset, tracking_antiswing_rrl, MJX) on 1, 2, 4, 8 of the
# host's GPUs, one run after the other in the same call (scripts/host_devices_throughput.py with
# --device-flag max-devices-per-host): 8,192 envs in all (batch 512: Brax needs batch x 16 minibatches to be a
# multiple of the env count), 3 evaluations over NUM_TIMESTEPS env steps (default 24,576,000) each.
# -> $OUT/gpus/throughput.{json,md} and the runs' metrics; no checkpoints come back.
set -uo pipefail
source experiments/gpu/site_packages.sh
export CRANE_MJX_CACHE=/tmp/jax_cache_gpu
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/device.txt"
gpus=$(nvidia-smi --list-gpus | wc -l)
counts=("$@"); [ ${#counts[@]} -ge 1 ] || counts=(1 2 4 8)
use=(); for n in "${counts[@]}"; do [ "$n" -le "$gpus" ] && use+=("$n"); done
echo "GPUs: $gpus; counts: ${use[*]}" | tee -a "$OUT/device.txt"
timeout 570 python3 scripts/host_devices_throughput.py --device-flag max-devices-per-host --devices "${use[@]}" \
  --out "$OUT/gpus" -- --preset paper_plain --variant tracking_antiswing_rrl --backend mjx --num-envs 8192 \
  --batch-size 512 --num-timesteps "${NUM_TIMESTEPS:-24576000}" --num-evals 3 2>&1 | tee "$OUT/gpus.log"
