#!/usr/bin/env bash
# One command for the demo on a fresh Debian 12 machine: installs missing packages, builds,
# and runs the main job on the shipped sample sequence. Outputs go to ${OUT:-out/demo}.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install_deps.sh
scripts/build.sh
build_dir=${BUILD_DIR:-build}
out=${OUT:-out/demo}
"$build_dir"/tools/pina_prepare --flagfile=data_samples/walk/seq.flags --output_dir="$out/prepared"
# Pose initialisation: the body fitted to every frame (the sample's initial poses are noisy).
"$build_dir"/tools/pina_init --flagfile=data_samples/walk/seq.flags --output_dir="$out/init" \
  --use_init_poses=false
# Stage 1 of PINA on the sample's body (the shipped default body); pina_fit comes next.
"$build_dir"/tools/pina_pretrain --flagfile=data_samples/walk/seq.flags --output_dir="$out/pretrained"
echo "demo: outputs in $out"
