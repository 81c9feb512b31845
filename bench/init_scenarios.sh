#!/usr/bin/env bash
# Pose initialisation as a user runs it, on sequences of people, clothes,
# motions and framings the fitter was not tuned on: pina_synth makes each
# scenario (other body proportions: random shape coefficients up to +-2.5 and
# scaled bones; a wide dress; a deep squat with raised arms; a close camera
# with the legs out of view; a long turning sequence), pina_init fits it from
# the automatic start, and pose_error_bench scores the poses against the
# truth (the subject's own scaled body model, MPJPE over the valid frames and
# over the joints in view). Times: the whole pina_init run (wall clock) over
# the frames, and the tool's own figure (the fit after the first frame's
# search and track, over the other frames).
#
#   bench/init_scenarios.sh                      # all scenarios, 640x576 and 320x288
#   SCENARIOS="dress_walk squat" WIDTHS=640 bench/init_scenarios.sh
#   SEEDS="1 2 3" WIDTHS=640 bench/init_scenarios.sh   # the spread over noise
#
# Environment (defaults): BUILD_DIR (build), WORK_DIR (out/bench/init),
# SCENARIOS (all below), WIDTHS ("640 320"), SEEDS (1: pina_synth --seed, the
# sensor noise and the subject's details; the person's shape stays
# --shape_seed=1), NOISE (kinect), INIT_FLAGS (extra pina_init flags). Prints
# a markdown table and writes WORK_DIR/table.md.
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir=${BUILD_DIR:-build}
work=${WORK_DIR:-out/bench/init}
widths=${WIDTHS:-640 320}
seeds=${SEEDS:-1}
noise=${NOISE:-kinect}
read -r -a init_flags <<<"${INIT_FLAGS:-}"
all="naked_walk dress_walk squat close_upper skirt_turn100"
scenarios=${SCENARIOS:-$all}
for tool in tools/pina_synth tools/pina_init bench/pose_error_bench; do
  if [[ ! -x "$build_dir/$tool" ]]; then
    echo "error: $build_dir/$tool: not built (scripts/build.sh, or set BUILD_DIR)" >&2
    exit 1
  fi
done

# A person the default body's ten coefficients do not describe.
person="--random_betas=2.5 --shape_seed=1 --leg_scale=1.1 --arm_scale=0.92"
scenario_flags() {
  case $1 in
    naked_walk) echo "--subject=naked --motion=walk --num_frames=30 --turn_degrees=348 $person" ;;
    dress_walk) echo "--subject=dress --motion=walk --num_frames=30 --turn_degrees=348 $person" ;;
    squat) echo "--subject=naked --motion=squat_arms_up --num_frames=12 --turn_degrees=0 $person" ;;
    close_upper) echo "--subject=naked --motion=turn_in_place --num_frames=50 --turn_degrees=360 --camera_distance=1.0 --camera_height=0.3 $person" ;;
    skirt_turn100) echo "--subject=skirt --motion=walk --num_frames=100 --turn_degrees=360" ;;
    *) echo "error: unknown scenario $1" >&2; exit 1 ;;
  esac
}

mkdir -p "$work"
table="$work/table.md"
{
  echo "| scenario | image | seed | frames valid | MPJPE (valid frames) | MPJPE, joints in view | V2V | whole run per frame | fit per frame after the first |"
  echo "|---|---|---|---|---|---|---|---|---|"
} >"$table"
for width in $widths; do
  height=$((width * 9 / 10))
  focal=$(awk "BEGIN { print 504 * $width / 640 }")
  for seed in $seeds; do
    for scenario in $scenarios; do
      # Seed 1, pina_synth's default, keeps the folder names of earlier runs.
      dir="$work/${scenario}_${width}"
      [[ "$seed" != 1 ]] && dir="${dir}_seed$seed"
      read -r -a flags <<<"$(scenario_flags "$scenario")"
      if [[ ! -f "$dir/seq.flags" ]]; then
        "$build_dir/tools/pina_synth" --output_dir="$dir" "${flags[@]}" --noise="$noise" \
          --seed="$seed" \
          --image_width="$width" --image_height="$height" --focal_length="$focal" \
          --write_gt_meshes=false --write_gt_joints >"$dir.synth.log" 2>&1
      fi
      out="$dir/init"
      start_ns=$(date +%s%N)
      "$build_dir/tools/pina_init" --flagfile="$dir/seq.flags" --use_init_poses=false \
        --output_dir="$out" "${init_flags[@]}" >"$dir.init.log" 2>&1
      end_ns=$(date +%s%N)
      truth_body=()
      [[ -f "$dir/gt/body.npz" ]] && truth_body=(--truth_body="$dir/gt/body.npz")
      # The poses belong to pina_init's personal body when it wrote one.
      fitted_body=()
      [[ -f "$out/body.npz" ]] && fitted_body=(--body_model="$out/body.npz")
      score=$("$build_dir/bench/pose_error_bench" --poses="$out/init_poses.npz" \
        --truth="$dir/gt_poses.npz" "${truth_body[@]}" "${fitted_body[@]}" \
        --joints_in_view="$dir/gt/joints_in_view.npz")
      per_frame=$(sed -n 's/.*(\([0-9.]*\) s per frame after the first).*/\1/p' "$out/pina_init.log" | tail -1)
      valid=$(echo "$score" | sed -n 's/.*: \([0-9]* of [0-9]*\) frames valid.*/\1/p')
      num_frames=${valid##* of }
      wall=$(awk "BEGIN { printf \"%.2f\", ($end_ns - $start_ns) / 1e9 / $num_frames }")
      mpjpe=$(echo "$score" | sed -n 's/.*, MPJPE \([0-9.]*\) mm, vertex.*/\1/p')
      v2v=$(echo "$score" | sed -n 's/.*vertex-to-vertex \([0-9.]*\) mm.*/\1/p')
      in_view=$(echo "$score" | sed -n 's/.*joints in view \([0-9.]*\) mm.*/\1/p')
      row="| $scenario | ${width}x${height} | $seed | $valid | $mpjpe mm | $in_view mm | $v2v mm | $wall s | $per_frame s |"
      echo "$row" | tee -a "$table"
    done
  done
done
echo "wrote $table"
