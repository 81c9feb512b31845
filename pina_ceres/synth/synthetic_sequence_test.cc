#include "pina_ceres/synth/synthetic_sequence.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/geometry/mesh_distance.h"
#include "pina_ceres/io/image_io.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

namespace pina {
namespace {

TEST(SyntheticSequence, WritesAllFilesAndDepthLiesOnTheBody) {
  const BodyModel body = MakeDefaultBody();
  SyntheticSequenceOptions options;
  options.num_frames = 3;
  options.depth_sigma_at_1m = 0.0;  // Only quantisation.
  const std::string dir = MakeTestDir();
  WriteSyntheticSequence(body, options, dir);
  for (const char* name : {"seq.flags",
                           "intrinsics.json",
                           "init_poses.npz",
                           "gt_poses.npz",
                           "depth/000002.png",
                           "mask/000002.png"}) {
    EXPECT_TRUE(std::filesystem::exists(JoinPath(dir, name))) << name;
  }

  // Back-project frame 1 and measure the distance to the true posed body.
  const PoseSequence truth = ReadPoseSequence(JoinPath(dir, "gt_poses.npz"));
  ASSERT_EQ(truth.num_frames(), 3);
  const BodyPoser poser(body, Eigen::VectorXd());
  const MeshDistanceField body_distance(
      poser.PosedMesh(truth.poses[1], truth.translations[1]));
  const Image<uint16_t> depth = ReadDepthPng(JoinPath(dir, "depth/000001.png"));
  const Image<uint8_t> mask = ReadMaskPng(JoinPath(dir, "mask/000001.png"));
  const Eigen::Isometry3d world_from_cam =
      SyntheticCamFromWorld(options).inverse();
  int num_points = 0;
  double max_distance = 0;
  for (int y = 0; y < depth.height; ++y) {
    for (int x = 0; x < depth.width; ++x) {
      if (depth.at(x, y) == 0) {
        EXPECT_EQ(mask.at(x, y), 0);
        continue;
      }
      EXPECT_EQ(mask.at(x, y), 255);
      const Eigen::Vector3d point =
          world_from_cam *
          options.camera.BackProject(x, y, depth.at(x, y) * 0.001);
      max_distance =
          std::max(max_distance, body_distance.ClosestPoint(point).distance);
      ++num_points;
    }
  }
  EXPECT_GT(num_points, 3000);  // The whole body is in view.
  // Half a depth unit along a ray at a grazing angle can move a point a little
  // more than 0.5 mm from the surface; 2 mm bounds it with margin.
  EXPECT_LT(max_distance, 2e-3);
}

TEST(SyntheticSequence, PerturbedPosesHaveTheRequestedNoise) {
  const PoseSequence truth = MakeProceduralMotion("walk", 200);
  const PoseSequence noisy = PerturbPoses(truth, 3.0, 0.01, 7);
  double angle_sum_sq = 0, trans_sum_sq = 0;
  int count = 0;
  for (int frame = 0; frame < truth.num_frames(); ++frame) {
    for (int joint = 0; joint < kNumJoints; ++joint) {
      const auto rotation = [](const Eigen::Vector3d& v) {
        return v.norm() > 0 ? Eigen::AngleAxisd(v.norm(), v.normalized())
                                  .toRotationMatrix()
                            : Eigen::Matrix3d::Identity();
      };
      const Eigen::AngleAxisd difference(
          rotation(noisy.poses[frame].segment<3>(3 * joint)) *
          rotation(truth.poses[frame].segment<3>(3 * joint)).transpose());
      angle_sum_sq += difference.angle() * difference.angle();
      ++count;
    }
    trans_sum_sq +=
        (noisy.translations[frame] - truth.translations[frame]).squaredNorm();
  }
  // The angle of a rotation with N(0, s) axis-angle components has RMS sqrt(3)
  // s.
  const double rms_degrees = std::sqrt(angle_sum_sq / count) * 180.0 / M_PI;
  EXPECT_NEAR(rms_degrees, std::sqrt(3.0) * 3.0, 0.3);
  EXPECT_NEAR(std::sqrt(trans_sum_sq / truth.num_frames()),
              std::sqrt(3.0) * 0.01,
              0.002);
}

TEST(SyntheticSequence, UnknownMotionWritesNothing) {
  const BodyModel body = MakeDefaultBody();
  SyntheticSequenceOptions options;
  options.motion = "moonwalk";
  const std::string dir = JoinPath(MakeTestDir(), "out");
  EXPECT_THROW(WriteSyntheticSequence(body, options, dir), InputError);
  EXPECT_FALSE(std::filesystem::exists(JoinPath(dir, "seq.flags")));
}

}  // namespace
}  // namespace pina
