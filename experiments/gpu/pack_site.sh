#!/usr/bin/env bash
# Here (any machine with pip), from the repository root: downloads the Python 3.12 wheels the GPU image lacks
# and packs them, unpacked and without what no GPU script imports, into .whl/site-py312.tar.xz (ignored;
# carry [".whl"]; experiments/gpu/site_packages.sh unpacks it there).
set -euo pipefail
work=$(mktemp -d)
python3 -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
  --platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 --platform manylinux_2_17_x86_64 \
  --platform manylinux2014_x86_64 -d "$work/wheels" mujoco==3.17.0 mujoco-mjx==3.17.0 brax==0.14.2 \
  ml_collections==1.1.0 tensorboardX==2.6.5 trimesh==5.2.4 jaxopt==0.8.5
mkdir "$work/site"
for w in "$work"/wheels/*.whl; do unzip -q -o "$w" -d "$work/site"; done
# Unused by every GPU script: MuJoCo's studio/ImGui/web client, MJX's test models, Filament, the viewer.
rm -rf "$work"/site/mujoco/{experimental,include,_render_filament*,_simulate*,viewer.py} "$work/site/mujoco/mjx/test_data"
mkdir -p .whl
tar -cJf .whl/site-py312.tar.xz -C "$work/site" .
rm -rf "$work"
ls -la .whl/site-py312.tar.xz
