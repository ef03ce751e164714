#!/usr/bin/env bash
# One call on a GPU machine (one command, its output folder in $OUT), run from the repository root, carry [".whl"]:
#   bash experiments/gpu/gpu_parts.sh [num-envs ...]        (default: 4096 16384 1024)
# carry [".whl", ".jax_cache_gpu_xz"] once a call brought the cache back (pack_cache.sh says how)
# Where a training run's time goes on one GPU (docs/performance.md), one process per row:
# 1) with BENCH=1 only: crane_mjx.bench (MJX) at the same batch sizes, the bare env's control steps/s, MJX
#    physics alone and the host's native MuJoCo on 1,024 rollouts  -> $OUT/bench_gpu.json (on 2026-12-24 it
#    printed nothing in 150 s; scripts/rollout_along_episode.py, gpu_step_profile.sh, gives the bare env)
# 2) scripts/train_loop_parts.py with the paper preset (full system, MJX) at each env count: a real training
#    run of 2 epochs (at least 2 PPO updates each) with its evaluations (256 envs x 1,300 steps), its callbacks
#    timed, and the epoch's rollout alone (with the policy and bare) in the same process
#    -> $OUT/train_loop_parts_<n>.json / .log
# The paper preset's 1,024 sequences of 80 steps per update scale with the envs (batch 64 x 16 minibatches at
# 1,024 envs, 256 x 16 at 4,096, 1,024 x 16 at 16,384): one update is num_envs x 80 env steps.
# Every step gets what is left of a 560 s budget, so the call ends inside its 600 s and returns what it has;
# JAX's compilation cache comes back in parts (pack_cache.sh: keep them in .jax_cache_gpu_xz and carry that next time).
set -uo pipefail
sizes=("$@"); [ ${#sizes[@]} -ge 1 ] || sizes=(4096 16384 1024)
start=$SECONDS; budget=${BUDGET_S:-560}
left() { echo $(( budget - (SECONDS - start) )); }
source experiments/gpu/site_packages.sh
source experiments/gpu/pack_cache.sh
export CRANE_MJX_CACHE=$PWD/.jax_cache_gpu  # carried in and packed back
noise="Failed to import warp\|Failed to import mujoco_warp\|cuda_timer.cc"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/device.txt"
python3 -c "import jax, brax, mujoco; print('jax', jax.__version__, 'brax', brax.__version__, 'mujoco', mujoco.__version__, jax.devices())" 2>&1 | grep -v "$noise" | tee -a "$OUT/device.txt"
if [ "${BENCH:-0}" = 1 ]; then
  timeout 150 python3 -m crane_mjx.bench --batch-sizes "${sizes[@]}" --steps 50 --backends mjx --native-batch 1024 \
    --json "$OUT/bench_gpu.json" 2>&1 | grep -v "$noise" | tee "$OUT/bench.log"
fi
for n in "${sizes[@]}"; do
  t=$(( $(left) - 25 )); [ "$t" -gt 60 ] || { echo "skipped $n envs: ${t} s left"; continue; }
  batch=$(( n / 16 ))
  epoch=$(( n * 80 * 2 )); [ "$epoch" -ge 819200 ] || epoch=819200
  timeout "$t" python3 scripts/train_loop_parts.py --preset paper --backend mjx --num-envs "$n" --epochs 2 \
    --epoch-steps "$epoch" --repeats 2 --json "$OUT/train_loop_parts_$n.json" -- --batch-size "$batch" 2>&1 \
    | grep -v "$noise" | tee "$OUT/train_loop_parts_$n.log"
done
pack_cache
ls -la "$OUT"
