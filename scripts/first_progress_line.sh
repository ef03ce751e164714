#!/usr/bin/env bash
# Seconds from the start of `python -m crane_mjx.train` (the preset its flags name, cold compilation cache, fresh
# logdir) to its first evaluation line, and the XLA compile time of each program it compiled on the way
# (JAX_LOG_COMPILES=1); the run is stopped there.
#   bash scripts/first_progress_line.sh [output.log] [extra train flags...]
# Prints one JSON line: {"first_line_s": ..., "programs": [[name, compile_s], ...]} (programs over 1 s).
set -euo pipefail
log=${1:-/tmp/first_progress_line.log}; shift || true
cache=$(mktemp -d); logdir=$(mktemp -d)/run
start=$(date +%s.%N)
JAX_LOG_COMPILES=1 CRANE_MJX_CACHE="$cache" python -m crane_mjx.train --logdir "$logdir" "$@" > "$log" 2>&1 &
pid=$!
until grep -q "^step " "$log" 2>/dev/null; do
  if ! kill -0 "$pid" 2>/dev/null; then echo "train exited before its first evaluation line; see $log" >&2; exit 1; fi
  sleep 1
done
end=$(date +%s.%N)
kill "$pid" 2>/dev/null || true; wait "$pid" 2>/dev/null || true
rm -rf "$cache" "$(dirname "$logdir")"
python - "$log" "$start" "$end" <<'PY'
import json, re, sys
log, start, end = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
progs = [(m.group(1), round(float(m.group(2)), 1)) for m in
         re.finditer(r"Finished XLA compilation of (\S+) in ([0-9.]+) sec", open(log).read()) if float(m.group(2)) > 1]
print(json.dumps({"first_line_s": round(end - start, 1), "programs": progs}))
PY
