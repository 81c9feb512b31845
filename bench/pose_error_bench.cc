// Pose accuracy of a poses file against the truth: the mean per-joint
// position error (MPJPE) and vertex-to-vertex error of the body posed by each
// file (each with its own betas), and the mean angle of the joints' global
// rotations. Used to measure how much pina_fit's pose refinement improves on
// its initial poses (BENCHMARKS.md, "Stage 2").
//
//   pose_error_bench --poses=OUT/poses.npz --truth=SCENARIO/gt_poses.npz
//                    [--body_model=smpl.npz]
//                    [--truth_body=SCENARIO/gt/body.npz]
//                    [--joints_in_view=SCENARIO/gt/joints_in_view.npz]
//
// --truth_body: the subject's true body when it is not the fitted model (a
// person of other proportions); --joints_in_view (uint8 (N, 24) 'in_view'):
// the visible-joint MPJPE over the joints in view is printed too. Frames the
// poses file marks invalid are counted and left out of the errors.
#include <gflags/gflags.h>

#include <array>
#include <cstdio>
#include <optional>
#include <vector>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/data/sequence_flags.h"  // --body_model.
#include "pina_ceres/init/init_test_util.h"
#include "pina_ceres/io/npz.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/tool_main.h"

DEFINE_string(poses, "", "Poses to score (.npz, ReadPoseSequence layout).");
DEFINE_string(truth, "", "The true poses (.npz), one row per frame as well.");
DEFINE_string(truth_body,
              "",
              "The subject's true body model (.npz) when it differs from "
              "--body_model.");
DEFINE_bool(per_frame,
            false,
            "Also print every frame's MPJPE and root rotation error.");
DEFINE_bool(per_joint,
            false,
            "Also print every joint's mean position and global rotation "
            "error (over its frames in view with --joints_in_view).");
DEFINE_string(joints_in_view,
              "",
              "Per frame and joint, 1 where the joint is in view (.npz with "
              "a uint8 (N, 24) array 'in_view').");

namespace pina {
namespace {

int Run() {
  PINA_INPUT_CHECK(!FLAGS_poses.empty() && !FLAGS_truth.empty(),
                   "--poses and --truth are required");
  const BodyModel body = LoadBodyModelOrDefault(ResolveFlagPath("body_model"));
  const PoseSequence poses = ReadPoseSequence(FLAGS_poses);
  const PoseSequence truth = ReadPoseSequence(FLAGS_truth);
  PINA_INPUT_CHECK(poses.num_frames() == truth.num_frames(),
                   FLAGS_poses,
                   ": ",
                   poses.num_frames(),
                   " frames, but ",
                   FLAGS_truth,
                   " has ",
                   truth.num_frames());
  std::optional<BodyModel> truth_body;
  if (!FLAGS_truth_body.empty()) truth_body = ReadBodyModel(FLAGS_truth_body);
  // Frames the poses file marks invalid are left out.
  std::vector<bool> frames(poses.num_frames(), true);
  int num_valid = poses.num_frames();
  const NpzArchive poses_arrays = ReadNpz(FLAGS_poses);
  if (const auto valid = poses_arrays.find("valid");
      valid != poses_arrays.end()) {
    PINA_INPUT_CHECK(
        static_cast<int>(valid->second.values.size()) == poses.num_frames(),
        FLAGS_poses,
        ": 'valid' has the wrong length");
    num_valid = 0;
    for (int f = 0; f < poses.num_frames(); ++f) {
      frames[f] = valid->second.values[f] != 0;
      num_valid += frames[f];
    }
  }
  init_testing::CompareScope scope;
  scope.truth_body = truth_body ? &*truth_body : nullptr;
  scope.frames = &frames;
  const init_testing::FitErrors errors =
      init_testing::CompareFit(body, poses, truth, truth.betas, scope);
  double mean_angle = 0;
  for (double angle : errors.mean_rotation_error) mean_angle += angle;
  mean_angle /= errors.mean_rotation_error.size();
  std::printf(
      "%s: %d of %d frames valid, MPJPE %.1f mm, vertex-to-vertex %.1f mm, "
      "root translation %.1f mm, mean global joint rotation error %.2f deg",
      FLAGS_poses.c_str(),
      num_valid,
      poses.num_frames(),
      1e3 * errors.mpjpe,
      1e3 * errors.vertex_error,
      1e3 * errors.translation_error,
      mean_angle * 180.0 / M_PI);
  init_testing::FitErrors per_joint = errors;
  // Per frame, the joints in view (scope.joints points here).
  std::vector<std::array<bool, kNumJoints>> joints;
  if (!FLAGS_joints_in_view.empty()) {
    const NpzArchive arrays = ReadNpz(FLAGS_joints_in_view);
    const auto in_view = arrays.find("in_view");
    PINA_INPUT_CHECK(in_view != arrays.end() &&
                         static_cast<int>(in_view->second.values.size()) ==
                             poses.num_frames() * kNumJoints,
                     FLAGS_joints_in_view,
                     ": expected an array 'in_view' of shape (",
                     poses.num_frames(),
                     ", ",
                     kNumJoints,
                     ")");
    joints.resize(poses.num_frames());
    int count = 0;
    for (int f = 0; f < poses.num_frames(); ++f) {
      for (int j = 0; j < kNumJoints; ++j) {
        joints[f][j] = in_view->second.values[f * kNumJoints + j] != 0;
        count += joints[f][j] && frames[f];
      }
    }
    scope.joints = &joints;
    const init_testing::FitErrors visible =
        init_testing::CompareFit(body, poses, truth, truth.betas, scope);
    std::printf(
        ", MPJPE of the %d joints in view %.1f mm", count, 1e3 * visible.mpjpe);
    if (FLAGS_per_joint) per_joint = visible;
  }
  std::printf(", root rotation %.1f deg\n",
              errors.mean_rotation_error[0] * 180.0 / M_PI);
  if (FLAGS_per_joint) {
    for (int j = 0; j < kNumJoints; ++j) {
      std::printf("  joint %s: %.1f mm, %.1f deg\n",
                  kJointNames[j],
                  1e3 * per_joint.mean_position_error[j],
                  per_joint.mean_rotation_error[j] * 180.0 / M_PI);
    }
  }
  if (FLAGS_per_frame) {
    for (int f = 0; f < poses.num_frames(); ++f) {
      std::vector<bool> only(poses.num_frames(), false);
      only[f] = true;
      init_testing::CompareScope one = scope;
      one.frames = &only;
      one.joints = nullptr;
      const init_testing::FitErrors frame =
          init_testing::CompareFit(body, poses, truth, truth.betas, one);
      double visible_mpjpe = -1;
      if (scope.joints != nullptr) {
        init_testing::CompareScope in_view = one;
        in_view.joints = scope.joints;
        visible_mpjpe =
            init_testing::CompareFit(body, poses, truth, truth.betas, in_view)
                .mpjpe;
      }
      int worst = 0;
      for (int j = 1; j < kNumJoints; ++j) {
        if (frame.mean_position_error[j] > frame.mean_position_error[worst]) {
          worst = j;
        }
      }
      std::printf(
          "  frame %d%s: MPJPE %.1f mm (in view %.1f mm), root rotation "
          "%.1f deg, worst joint %s %.1f mm, %.1f deg\n",
          f,
          frames[f] ? "" : " (invalid)",
          1e3 * frame.mpjpe,
          1e3 * visible_mpjpe,
          frame.mean_rotation_error[0] * 180.0 / M_PI,
          kJointNames[worst],
          1e3 * frame.mean_position_error[worst],
          frame.mean_rotation_error[worst] * 180.0 / M_PI);
    }
  }
  return 0;
}

}  // namespace
}  // namespace pina

int main(int argc, char** argv) {
  return pina::RunTool(
      argc,
      argv,
      "pose_error_bench --poses=A.npz --truth=B.npz: MPJPE and vertex error.",
      pina::Run);
}
