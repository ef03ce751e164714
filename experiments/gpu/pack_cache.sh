#!/usr/bin/env bash
# Sourced by the GPU scripts. JAX's persistent compilation cache (.jax_cache_gpu) travels both ways compressed:
# `pack_cache` writes it into $OUT as xz parts of at most 15 MiB (a file that comes back from a GPU call may hold
# 16 MiB; on 2026-12-24 the cache was 40 MiB, 24-36 MiB as one .tgz, and did not come back). Back here, from the
# repository root, keep the parts as they came:
#   rm -rf .jax_cache_gpu_xz && mkdir .jax_cache_gpu_xz && cp <files_at>/jax_cache_gpu.tar.xz.part* .jax_cache_gpu_xz/
# and carry [".whl", ".jax_cache_gpu_xz"] on the next call: `unpack_cache` (run on sourcing) unpacks them there.
# The parts are ~0.6 of the cache's size (46 MB raw, 29 MB packed on 2026-12-25), which a call's 64 MiB limit
# needs. A carried .jax_cache_gpu directory (the older way) is used as it is.
# The cache key holds the program, the XLA flags, the jax/jaxlib versions and the card's device_kind
# (jax/_src/cache_key.py): an entry written on an H200 is a miss on an H100 and the other way round, so a
# resumed run on the other card recompiles its training epoch (~100-140 s of XLA, ~250 s before the first
# epoch's line on 2026-12-25). The matmul precision is part of the program too (crane_mjx sets "highest" since
# 2026-12-25; the cache of TF32 programs was dropped then). jax >= 0.11 writes programs holding a host callback
# (Brax's training-metrics callback) too; jax 0.9-0.10 skip them (jax/_src/compiler.py, _cache_write).
unpack_cache() {
  if [ ! -d .jax_cache_gpu ] && ls .jax_cache_gpu_xz/jax_cache_gpu.tar.xz.part* >/dev/null 2>&1; then
    cat .jax_cache_gpu_xz/jax_cache_gpu.tar.xz.part* | tar xJf - && echo "unpacked .jax_cache_gpu: $(du -sh .jax_cache_gpu | cut -f1)"
  fi
}
pack_cache() {
  [ -d .jax_cache_gpu ] || { echo "no .jax_cache_gpu to pack"; return 0; }
  tar cf - .jax_cache_gpu | xz -T0 -6 | split -b 15M -d - "$OUT/jax_cache_gpu.tar.xz.part"
  ls -la "$OUT"/jax_cache_gpu.tar.xz.part*
}
unpack_cache
