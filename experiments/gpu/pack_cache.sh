#!/usr/bin/env bash
# Sourced by the GPU scripts: `pack_cache` writes JAX's persistent compilation cache (.jax_cache_gpu) into $OUT
# as xz parts of at most 15 MiB (a file that comes back from a GPU call may hold 16 MiB; on 2026-12-24 the
# cache was 40 MiB, 24-36 MiB as one .tgz, and did not come back). Back here, from the repository root:
#   cat <files_at>/jax_cache_gpu.tar.xz.part* | tar xJf -
# and carry [".whl", ".jax_cache_gpu"] on the next call. The cache is keyed on the program, the XLA flags and
# the jax/jaxlib versions; a program holding a host callback (Brax's training-metrics callback in the
# training epoch) is never written to it.
pack_cache() {
  [ -d .jax_cache_gpu ] || { echo "no .jax_cache_gpu to pack"; return 0; }
  tar cf - .jax_cache_gpu | xz -T0 -6 | split -b 15M -d - "$OUT/jax_cache_gpu.tar.xz.part"
  ls -la "$OUT"/jax_cache_gpu.tar.xz.part*
}
