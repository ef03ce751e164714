#!/usr/bin/env bash
# One call on a GPU machine (one command, its output folder in $OUT), run from the repository root, carry [".whl"]:
#   bash experiments/gpu/gpu_multiprocess.sh
# The multi-host path under that machine's newer jax (0.11 there, 0.9.2 on the CPU machines): two processes of
# crane_mjx.train joined by jax.distributed on localhost, one CPU device each (JAX_PLATFORMS=cpu: one GPU
# cannot be split between two processes), one shared --logdir, then a resume in one process; and the 10-line
# pmap + jnp.mean check of scripts/diagnostics/multiprocess_pmap_mean.py.  -> $OUT/multiprocess.log, run/
set -uo pipefail
source experiments/gpu/site_packages.sh
export JAX_PLATFORMS=cpu CRANE_MJX_CACHE=/tmp/jax_cache_cpu
log="$OUT/multiprocess.log"
python3 -c "import jax, brax, mujoco; print('jax', jax.__version__, 'brax', brax.__version__, 'mujoco', mujoco.__version__)" 2>&1 | tee "$log"
timeout 150 python3 scripts/diagnostics/multiprocess_pmap_mean.py 2>&1 | tee -a "$log"
run="$OUT/run"
tiny=(--preset smoke --num-envs 8 --num-eval-envs 8 --batch-size 8 --num-minibatches 2 --unroll-length 5
      --num-updates-per-batch 1 --set termination.episode_steps=40 --training-metrics-steps 80 --no-progress
      --backend native --num-timesteps 400 --num-evals 2 --logdir "$run" --coordinator localhost:12371 --num-processes 2)
timeout 300 python3 -m crane_mjx.train "${tiny[@]}" --process-id 1 > "$OUT/process_1.log" 2>&1 &
pid1=$!
timeout 300 python3 -m crane_mjx.train "${tiny[@]}" --process-id 0 2>&1 | tee -a "$log"
echo "process 0 exit ${PIPESTATUS[0]}" | tee -a "$log"
wait $pid1; echo "process 1 exit $?" | tee -a "$log"
tail -3 "$OUT/process_1.log" | tee -a "$log"
timeout 200 python3 -m crane_mjx.train --logdir "$run" --resume --num-timesteps 800 --no-progress 2>&1 | tee -a "$log"
echo "resume exit ${PIPESTATUS[0]}" | tee -a "$log"
python3 -c "import json,sys; s=json.load(open(sys.argv[1])); print('summary: processes', s['processes'], 'devices', s['devices'], 'steps', [h['step'] for h in s['history']], 'jax', s['jax'])" "$run/train_summary.json" 2>&1 | tee -a "$log"
rm -rf "$run/checkpoints"
