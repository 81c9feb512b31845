#!/usr/bin/env bash
# PINA on benchmark scenarios (pina_synth output with ground truth, e.g. from
# bench/scenarios.sh): for every scenario folder, pina_fit learns the avatar
# from the training frames (starting from the scenario's initial poses), and
# pina_animate poses it with the unseen test motion's true poses; then
# pina_bench scores the avatar's meshes next to the proxy-body baselines.
#
#   bench/fit_scenarios.sh                        # out/bench/scenarios -> out/bench/avatars
#   SCENARIOS_DIR=/tmp/s AVATAR_DIR=/tmp/a FIT_FLAGS="--time_limit=240" bench/fit_scenarios.sh
#
# Environment (defaults): BUILD_DIR (build), SCENARIOS_DIR (out/bench/scenarios),
# AVATAR_DIR (out/bench/avatars), FIT_FLAGS (extra pina_fit flags), MAX_FRAMES (4,
# frames scored per scenario and split), NUM_SAMPLES (100000), REFIT (0: keep
# scenarios whose avatar is already fitted).
# Writes AVATAR_DIR/<scenario>/{fit,animate}/ (the tools' outputs),
# AVATAR_DIR/<scenario>/meshes/{train,test} (links to their meshes) and
# AVATAR_DIR/bench_table.{md,csv}.
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir=${BUILD_DIR:-build}
scenarios=${SCENARIOS_DIR:-out/bench/scenarios}
avatars=${AVATAR_DIR:-out/bench/avatars}
read -r -a fit_flags <<<"${FIT_FLAGS:-}"
max_frames=${MAX_FRAMES:-4}
num_samples=${NUM_SAMPLES:-100000}
refit=${REFIT:-0}

for tool in pina_fit pina_animate pina_bench; do
  if [[ ! -x "$build_dir/tools/$tool" ]]; then
    echo "error: $build_dir/tools/$tool: not built (scripts/build.sh, or set BUILD_DIR)" >&2
    exit 1
  fi
done
if [[ ! -d "$scenarios" ]]; then
  echo "error: $scenarios: no scenarios folder (bench/scenarios.sh, or set SCENARIOS_DIR)" >&2
  exit 1
fi

timed() {
  local label=$1
  shift
  if [[ -x /usr/bin/time ]]; then
    /usr/bin/time -f "fit_scenarios: $label: %e s, peak %M KB" "$@"
  else
    "$@"
  fi
}

mkdir -p "$avatars"
for dir in "$scenarios"/*/; do
  dir=${dir%/}
  name=$(basename "$dir")
  [[ -f "$dir/seq.flags" ]] || continue
  out="$avatars/$name"
  if [[ "$refit" != 1 && -f "$out/fit/fitted.avatar" && -d "$out/animate/meshes" ]]; then
    echo "fit_scenarios: keeping $out"
    continue
  fi
  rm -rf "$out"
  mkdir -p "$out/meshes"
  timed "pina_fit $name" "$build_dir"/tools/pina_fit --flagfile="$dir/seq.flags" \
    --output_dir="$out/fit" ${fit_flags[@]+"${fit_flags[@]}"}
  timed "pina_animate $name" "$build_dir"/tools/pina_animate \
    --avatar="$out/fit/fitted.avatar" --motion="$dir/gt/test_poses.npz" \
    --output_dir="$out/animate"
  ln -s ../fit/meshes "$out/meshes/train"
  ln -s ../animate/meshes "$out/meshes/test"
done

timed pina_bench "$build_dir"/tools/pina_bench --scenarios_dir="$scenarios" \
  --avatar_dir="$avatars" --output="$avatars/bench_table.md" \
  --max_frames="$max_frames" --num_samples="$num_samples"
echo "fit_scenarios: table in $avatars/bench_table.md"
