#!/usr/bin/env bash
# Sourced by the GPU scripts: puts the Python 3.12 packages the GPU image lacks (mujoco, mujoco-mjx, brax,
# ml_collections, tensorboardX, trimesh, jaxopt; jax/flax/optax/orbax are on the image) on PYTHONPATH.
# They travel in the ignored folder .whl (carry [".whl"]) as either
#   - the wheels themselves (docs/training.md, "On a GPU", has the download line; 34 MiB), or
#   - .whl/site-py312.tar.xz, the same wheels unpacked without what no GPU script imports (MuJoCo's
#     experimental studio, its MJX test models, the Filament renderer, the viewer; 6 MiB), made here by
#     `bash experiments/gpu/pack_site.sh`: the working tree (37 MiB tracked on 2026-12-24) plus the wheels
#     is over the 64 MiB that the copy to the GPU machine may hold, the tree plus the archive is not.
site=/tmp/site
mkdir -p "$site"
if compgen -G ".whl/*.whl" >/dev/null; then
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target "$site" .whl/*.whl \
    || { echo "error: the carried wheels did not install" >&2; exit 1; }
elif [ -f .whl/site-py312.tar.xz ]; then
  tar -xJf .whl/site-py312.tar.xz -C "$site" || { echo "error: .whl/site-py312.tar.xz did not unpack" >&2; exit 1; }
else
  echo "error: neither .whl/*.whl nor .whl/site-py312.tar.xz is here (carry [\".whl\"])" >&2; exit 1
fi
export PYTHONPATH=$site:$PWD PYTHONUNBUFFERED=1
