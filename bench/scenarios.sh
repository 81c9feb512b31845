#!/usr/bin/env bash
# The named benchmark scenarios (issue 4): three clothed subjects x clean / noisy
# (Kinect-like) depth x exact / noisy initial poses, generated with pina_synth,
# then scored with pina_bench (reconstruction on the training frames, animation on
# an unseen motion) into one Markdown table and a CSV.
#
#   bench/scenarios.sh                      # build/ tools, outputs in out/bench/
#   BUILD_DIR=/tmp/b OUT=/tmp/bench bench/scenarios.sh
#
# Environment (defaults): BUILD_DIR (build), OUT (out/bench), NUM_FRAMES (40),
# NUM_TEST_FRAMES (20), MOTION (walk), TEST_MOTION (squat), POSE_NOISE_DEGREES (3),
# TRANS_NOISE (0.01), MAX_FRAMES (4, frames scored per scenario and split),
# NUM_SAMPLES (100000), SEED (1), REGENERATE (0: keep scenarios that already have
# a seq.flags), AVATAR_DIR (empty; meshes of a fitted avatar per scenario in
# AVATAR_DIR/<scenario>/meshes/{train,test}/NNNNNN.ply are scored as "avatar"),
# SYNTH_FLAGS (extra pina_synth flags, e.g. "--image_width=320 --image_height=288").
#
# Scenario names: <subject>_<depth>_<poses>, e.g. skirt_noisy_exact.
#   subject: tight, skirt, jacket_hood (pina_synth --subject)
#   depth:   clean (--noise=clean) or noisy (--noise=kinect)
#   poses:   exact (--pose_noise_degrees=0 --trans_noise=0) or noisy
#            (--pose_noise_degrees=$POSE_NOISE_DEGREES --trans_noise=$TRANS_NOISE)
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir=${BUILD_DIR:-build}
out=${OUT:-out/bench}
num_frames=${NUM_FRAMES:-40}
num_test_frames=${NUM_TEST_FRAMES:-20}
motion=${MOTION:-walk}
test_motion=${TEST_MOTION:-squat}
pose_noise_degrees=${POSE_NOISE_DEGREES:-3}
trans_noise=${TRANS_NOISE:-0.01}
max_frames=${MAX_FRAMES:-4}
num_samples=${NUM_SAMPLES:-100000}
seed=${SEED:-1}
regenerate=${REGENERATE:-0}
avatar_dir=${AVATAR_DIR:-}
read -r -a synth_flags <<<"${SYNTH_FLAGS:-}"

for tool in pina_synth pina_bench; do
  if [[ ! -x "$build_dir/tools/$tool" ]]; then
    echo "error: $build_dir/tools/$tool: not built (scripts/build.sh, or set BUILD_DIR)" >&2
    exit 1
  fi
done

# Runs "$@", reporting its wall time and peak memory when GNU time is installed.
timed() {
  local label=$1
  shift
  if [[ -x /usr/bin/time ]]; then
    /usr/bin/time -f "scenarios: $label: %e s, peak %M KB" "$@"
  else
    "$@"
  fi
}

scenarios="$out/scenarios"
mkdir -p "$scenarios"
for subject in tight skirt jacket_hood; do
  for depth in clean noisy; do
    for poses in exact noisy; do
      name="${subject}_${depth}_${poses}"
      dir="$scenarios/$name"
      if [[ "$regenerate" != 1 && -f "$dir/seq.flags" ]]; then
        echo "scenarios: keeping $dir"
        continue
      fi
      noise=clean
      [[ "$depth" == noisy ]] && noise=kinect
      pose_flags=(--pose_noise_degrees=0 --trans_noise=0)
      [[ "$poses" == noisy ]] &&
        pose_flags=(--pose_noise_degrees="$pose_noise_degrees" --trans_noise="$trans_noise")
      echo "scenarios: generating $name"
      rm -rf "$dir"
      timed "generating $name" "$build_dir"/tools/pina_synth \
        --output_dir="$dir" --subject="$subject" \
        --noise="$noise" "${pose_flags[@]}" --motion="$motion" \
        --num_frames="$num_frames" --test_motion="$test_motion" \
        --num_test_frames="$num_test_frames" --seed="$seed" \
        ${synth_flags[@]+"${synth_flags[@]}"}
    done
  done
done

# Avatars: bench/fit_scenarios.sh runs pina_fit and pina_animate on these scenarios and
# scores them; AVATAR_DIR here scores meshes already written there.
if [[ -z "$avatar_dir" ]]; then
  echo "scenarios: no AVATAR_DIR: scoring the baselines only (bench/fit_scenarios.sh fits avatars)"
fi
bench_flags=(--scenarios_dir="$scenarios" --output="$out/bench_table.md"
  --max_frames="$max_frames" --num_samples="$num_samples" --seed="$seed")
[[ -n "$avatar_dir" ]] && bench_flags+=(--avatar_dir="$avatar_dir")
timed pina_bench "$build_dir"/tools/pina_bench "${bench_flags[@]}"
echo "scenarios: table in $out/bench_table.md (CSV: $out/bench_table.csv)"
