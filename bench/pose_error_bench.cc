// Pose accuracy of a poses file against the truth: the mean per-joint
// position error (MPJPE) and vertex-to-vertex error of the body posed by each
// file (each with its own betas), and the mean angle of the joints' global
// rotations. Used to measure how much pina_fit's pose refinement improves on
// its initial poses (BENCHMARKS.md, "Stage 2").
//
//   pose_error_bench --poses=OUT/poses.npz --truth=SCENARIO/gt_poses.npz
//                    [--body_model=smpl.npz]
#include <gflags/gflags.h>

#include <cstdio>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/data/sequence_flags.h"  // --body_model.
#include "pina_ceres/init/init_test_util.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/tool_main.h"

DEFINE_string(poses, "", "Poses to score (.npz, ReadPoseSequence layout).");
DEFINE_string(truth, "", "The true poses (.npz), one row per frame as well.");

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
  const init_testing::FitErrors errors =
      init_testing::CompareFit(body, poses, truth, truth.betas);
  double mean_angle = 0;
  for (double angle : errors.mean_rotation_error) mean_angle += angle;
  mean_angle /= errors.mean_rotation_error.size();
  std::printf(
      "%s: %d frames, MPJPE %.1f mm, vertex-to-vertex %.1f mm, root "
      "translation %.1f mm, mean global joint rotation error %.2f deg\n",
      FLAGS_poses.c_str(),
      poses.num_frames(),
      1e3 * errors.mpjpe,
      1e3 * errors.vertex_error,
      1e3 * errors.translation_error,
      mean_angle * 180.0 / M_PI);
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
