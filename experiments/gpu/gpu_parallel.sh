#!/usr/bin/env bash
# One call on a GPU machine (one command, its output folder in $OUT), run from the repository root, with carry [".whl", ".jax_cache_gpu"]:
#   bash experiments/gpu/gpu_parallel.sh <train-minutes> "<logdir> <variant> [train flags...]" ["<logdir> ..." ...]
# Trains the paper preset of several runs *concurrently* on the one GPU (the env batch of one run does not
# fill an H100: bench 2048 -> 8192 envs still gains 1.5x), each for at most <train-minutes> of wall-clock
# (a run stops at the first evaluation after that).  A <logdir> that already holds config.json is resumed
# (--resume; the run keeps its own config, and of its flags only a --num-timesteps, which extends it, is
# kept).  Use logdirs under the tracked experiments/ tree so that they travel to the GPU machine without carry.
# The steps/s each run reports is its share of a GPU that the other runs used at the same time; for clean
# throughput numbers use gpu_train.sh (one run) or crane_mjx.study.bench.
# Output in $OUT: device.txt, train_<i>.log per run, runs.tgz (all logdirs), jax_cache_gpu.tgz.  Back here:
#   tar xzf <files_at>/runs.tgz && tar xzf <files_at>/jax_cache_gpu.tgz
# (run from the repository root), then commit the run directories.
set -uo pipefail
minutes=${1:?usage: gpu_parallel.sh <minutes> \"<logdir> <variant> [flags...]\" ...}
shift 1
[ $# -ge 1 ] || { echo "error: give at least one \"<logdir> <variant> [flags...]\"" >&2; exit 2; }
source experiments/gpu/site_packages.sh
fraction=$(python3 -c "print(round(0.9 / $#, 2))")
export CRANE_MJX_CACHE=$PWD/.jax_cache_gpu XLA_PYTHON_CLIENT_MEM_FRACTION=$fraction
noise="Failed to import warp\|Failed to import mujoco_warp\|cuda_timer.cc"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/device.txt"
python3 -c "import jax, flax, optax, orbax.checkpoint, brax, mujoco; print('jax', jax.__version__, 'flax', flax.__version__, 'optax', optax.__version__, 'brax', brax.__version__, 'mujoco', mujoco.__version__, jax.devices())" 2>&1 | grep -v "$noise" | tee -a "$OUT/device.txt"
logdirs=()
i=0
for spec in "$@"; do
  read -r -a words <<< "$spec"
  logdir=${words[0]} variant=${words[1]} flags=("${words[@]:2}")
  if [ -f "$logdir/config.json" ]; then  # resumed: only a --num-timesteps among its flags is kept (extends it)
    resumed=(--resume)
    for ((k = 0; k < ${#flags[@]}; k++)); do
      [ "${flags[k]}" = --num-timesteps ] && resumed+=(--num-timesteps "${flags[k + 1]}")
    done
    flags=("${resumed[@]}")
  fi
  logdirs+=("$logdir")
  echo "run $i: $logdir $variant ${flags[*]}" | tee -a "$OUT/device.txt"
  timeout $(( 60 * ${minutes%.*} + 150 )) python3 -m crane_mjx.train --preset paper --variant "$variant" \
    --logdir "$logdir" --time-budget-min "$minutes" --no-progress "${flags[@]}" 2>&1 | grep -v "$noise" > "$OUT/train_$i.log" &
  i=$(( i + 1 ))
done
wait
nvidia-smi --query-gpu=memory.used --format=csv,noheader >> "$OUT/device.txt"
for ((j = 0; j < i; j++)); do echo "== run $j"; tail -n 15 "$OUT/train_$j.log"; done
tar czf "$OUT/runs.tgz" "${logdirs[@]}"
tar czf "$OUT/jax_cache_gpu.tgz" .jax_cache_gpu
ls -la "$OUT"
