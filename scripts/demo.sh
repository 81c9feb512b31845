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
# PINA: stage 1 (canonical pretraining) and stage 2 (shape, skinning and every pose jointly).
"$build_dir"/tools/pina_fit --flagfile=data_samples/walk/seq.flags --output_dir="$out/fit" \
  --init_poses="$out/init/init_poses.npz" --pretrain_time=60 --time_limit=180
# The learned avatar in a motion it has not seen.
"$build_dir"/tools/pina_animate --avatar="$out/fit/fitted.avatar" --motion=squat \
  --num_frames=10 --output_dir="$out/animate"
echo "demo: outputs in $out"
