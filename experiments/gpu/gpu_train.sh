#!/usr/bin/env bash
# One call on a GPU machine (one command, its output folder in $OUT), run from the repository root:
#   bash experiments/gpu/gpu_train.sh <variant> <train-minutes> [extra crane_mjx.train flags, fresh runs only]
# carry: [".whl", ".jax_cache_gpu_xz"]  (the second once a call brought the cache back: pack_cache.sh)
#
# 1) installs the carried Python 3.12 wheels (mujoco, mujoco-mjx, brax, ...; jax/flax/optax/orbax are on
#    the image);
# 2) if BENCH=1: crane_mjx.bench on the GPU into $OUT/bench_gpu.json (BENCH_SIZES, default 1 256 1024
#    2048 4096);
# 3) trains the paper preset (PRESET=... for another, e.g. paper_two_phase) of ONE variant into
#    experiments/training_gpu/<variant> (tracked, so it travels without carry) for at most <train-minutes> (it
#    stops at the first evaluation after that); if that run directory exists, it continues it (--resume);
# 4) packs the run directory into $OUT/run_<variant>.tgz and JAX's compilation cache into
#    $OUT/jax_cache_gpu.tar.xz.part* (pack_cache.sh).  Back here:
#      tar xzf <files_at>/run_<variant>.tgz -C experiments/training_gpu
#      (the cache parts into .jax_cache_gpu_xz, as pack_cache.sh says)
#    then commit the run directory; the next call resumes it and skips most of the compilation.
set -uo pipefail
variant=${1:-tracking_antiswing_rrl}
minutes=${2:-6}
shift 2 || true
source experiments/gpu/site_packages.sh
source experiments/gpu/pack_cache.sh
export CRANE_MJX_CACHE=$PWD/.jax_cache_gpu
noise="Failed to import warp\|Failed to import mujoco_warp\|cuda_timer.cc"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/device.txt"
python3 -c "import crane_mjx, jax, flax, optax, orbax.checkpoint, brax, mujoco; print('jax', jax.__version__, 'flax', flax.__version__, 'optax', optax.__version__, 'brax', brax.__version__, 'mujoco', mujoco.__version__, jax.devices(), 'matmul precision', jax.config.jax_default_matmul_precision)" 2>&1 | grep -v "$noise" | tee -a "$OUT/device.txt"
if [ "${BENCH:-0}" = 1 ]; then
  timeout 240 python3 -m crane_mjx.bench --batch-sizes ${BENCH_SIZES:-1 256 1024 2048 4096} --steps 50 --backends mjx \
    --native-batch 1024 --json "$OUT/bench_gpu.json" 2>&1 | grep -v "$noise" | tee "$OUT/bench.log"
fi
logdir=${LOGDIR:-experiments/training_gpu/$variant}  # LOGDIR=... for a fresh run beside an existing one
run=(--preset "${PRESET:-paper}" --variant "$variant")
[ -f "$logdir/config.json" ] && run=(--resume)  # a resumed run has its own config.json
timeout $(( 60 * minutes + 120 )) python3 -m crane_mjx.train "${run[@]}" \
  --logdir "$logdir" --time-budget-min "$minutes" --no-progress "$@" 2>&1 \
  | grep -v "$noise" | tee "$OUT/train_$variant.log"
tar czf "$OUT/run_$variant.tgz" -C "$(dirname "$logdir")" "$(basename "$logdir")"
pack_cache
ls -la "$OUT"
