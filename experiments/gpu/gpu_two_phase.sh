#!/usr/bin/env bash
# One call on a GPU machine (one command, its output folder in $OUT), run from the repository root, with carry
# [".whl"] (and ".jax_cache_gpu_xz" once a call brought the cache back: pack_cache.sh):
#   bash experiments/gpu/gpu_two_phase.sh <variant> <seed> [minutes=9] [switch=8192000] [total=20480000] [flags...]
# The paper preset with a two-phase learning rate (experiments/learning/e25l0*, docs/research_log.md): phase a at
# 1e-3 for <switch> env steps, phase b at the preset's 3e-4 from phase a's <switch> checkpoint (--init-from:
# normaliser and networks carried, Adam fresh, as at every resume) for <total> - <switch> steps. Both phases run
# in this one call, within <minutes> of training in all; a phase whose run directory exists is resumed, one that
# is complete is skipped, so the next call with the same arguments goes on where this one stopped; a call with a
# larger <total> extends a complete phase b (--resume --num-timesteps). Extra flags
# (e.g. --num-envs 4096 --batch-size 64 --num-minibatches 64) go to both phases of a fresh pair.
# Run directories: experiments/training_gpu/two_phase_<variant>_seed<seed>_{a,b} (tracked: they travel without
# carry). Output in $OUT: device.txt, train_a.log, train_b.log, runs.tgz, jax_cache_gpu.tar.xz.part*. Back here:
#   tar xzf <files_at>/runs.tgz  (and the cache parts into .jax_cache_gpu_xz, as pack_cache.sh says)
# then commit the run directories. Time to 95 %: phase a's wall_time_s_total + phase b's first evaluation >= 95 %.
set -uo pipefail
variant=${1:?usage: gpu_two_phase.sh <variant> <seed> [minutes] [switch] [total] [flags...]}
seed=${2:?usage: gpu_two_phase.sh <variant> <seed> [minutes] [switch] [total] [flags...]}
minutes=${3:-9}
switch=${4:-8192000}
total=${5:-20480000}
shift $(( $# < 5 ? $# : 5 ))
epoch=${EPOCH:-2048000}  # the preset's evaluation interval: both phases evaluate where one run would
source experiments/gpu/site_packages.sh
source experiments/gpu/pack_cache.sh
export CRANE_MJX_CACHE=$PWD/.jax_cache_gpu
noise="Failed to import warp\|Failed to import mujoco_warp\|cuda_timer.cc"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/device.txt"
a=experiments/training_gpu/two_phase_${variant}_seed${seed}_a
b=experiments/training_gpu/two_phase_${variant}_seed${seed}_b
start=$SECONDS
steps_of() {  # env steps a run directory has trained (0 if none)
  python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['env_steps'])" "$1/train_summary.json" 2>/dev/null || echo 0
}
phase() {  # <logdir> <log name> <steps> <learning rate> [flags for a fresh run...]
  local logdir=$1 log=$2 steps=$3 lr=$4 left
  shift 4
  left=$(( minutes - (SECONDS - start) / 60 ))
  [ "$left" -ge 1 ] || { echo "no time left for $logdir" | tee -a "$OUT/device.txt"; return 1; }
  local args=(--logdir "$logdir" --time-budget-min "$left" --no-progress)
  if [ -f "$logdir/config.json" ]; then
    args+=(--resume --num-timesteps "$steps")  # a larger <total> than the run's extends phase b
  else
    args+=(--preset paper --variant "$variant" --seed "$seed" --learning-rate "$lr" --num-timesteps "$steps"
      --num-evals $(( steps / epoch + 1 )) "$@")
  fi
  echo "python3 -m crane_mjx.train ${args[*]}" | tee -a "$OUT/device.txt"
  timeout $(( 60 * left + 150 )) python3 -m crane_mjx.train "${args[@]}" 2>&1 | grep -v "$noise" | tee -a "$OUT/$log"
}
if [ "$(steps_of "$a")" -lt "$switch" ]; then
  phase "$a" train_a.log "$switch" 0.001 "$@"
fi
if [ "$(steps_of "$a")" -ge "$switch" ] && [ "$(steps_of "$b")" -lt $(( total - switch )) ]; then
  phase "$b" train_b.log $(( total - switch )) 0.0003 --init-from "$a/checkpoints/$switch" "$@"
fi
runs=$(ls -d "$a" "$b" 2>/dev/null)
[ -n "$runs" ] && tar czf "$OUT/runs.tgz" $runs
pack_cache
ls -la "$OUT"
