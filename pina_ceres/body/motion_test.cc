#include "pina_ceres/body/motion.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "pina_ceres/io/npz.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

namespace pina {
namespace {

TEST(Motion, EveryProceduralMotionIsFiniteAndMoves) {
  for (const std::string& name : ProceduralMotionNames()) {
    const PoseSequence motion = MakeProceduralMotion(name, 12, 90.0);
    ASSERT_EQ(motion.num_frames(), 12) << name;
    double max_change = 0;
    for (int frame = 0; frame < 12; ++frame) {
      EXPECT_TRUE(motion.poses[frame].allFinite()) << name;
      max_change = std::max(
          max_change,
          (motion.poses[frame].tail<69>() - motion.poses[0].tail<69>()).norm());
    }
    EXPECT_GT(max_change, 0.1) << name << " does not move";
    // The global yaw goes from 0 to 90 degrees.
    EXPECT_NEAR(motion.poses.front()[1], 0.0, 1e-12) << name;
    EXPECT_NEAR(motion.poses.back()[1], M_PI / 2, 1e-12) << name;
  }
}

TEST(Motion, TrainingAndTestMotionsAreDisjointAndComplete) {
  std::vector<std::string> all = TrainingMotionNames();
  for (const std::string& name : TestMotionNames()) {
    EXPECT_EQ(
        std::count(
            TrainingMotionNames().begin(), TrainingMotionNames().end(), name),
        0)
        << name;
    all.push_back(name);
  }
  std::vector<std::string> known = ProceduralMotionNames();
  std::sort(all.begin(), all.end());
  std::sort(known.begin(), known.end());
  EXPECT_EQ(all, known);
}

TEST(Motion, UnknownMotionIsAnInputError) {
  EXPECT_THROW(MakeProceduralMotion("moonwalk", 5), InputError);
  EXPECT_THROW(MakeProceduralMotion("walk", 0), InputError);
}

TEST(Motion, EulerToAxisAngleMatchesRotationProduct) {
  const Eigen::Vector3d axis_angle = EulerXYZToAxisAngle(0.3, -0.5, 1.1);
  const Eigen::Matrix3d expected =
      (Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()) *
       Eigen::AngleAxisd(-0.5, Eigen::Vector3d::UnitY()) *
       Eigen::AngleAxisd(1.1, Eigen::Vector3d::UnitZ()))
          .toRotationMatrix();
  const Eigen::Matrix3d actual =
      Eigen::AngleAxisd(axis_angle.norm(), axis_angle.normalized())
          .toRotationMatrix();
  EXPECT_LT((actual - expected).norm(), 1e-12);
}

TEST(Motion, PoseSequenceRoundTrip) {
  PoseSequence motion = MakeProceduralMotion("squat", 7, 30.0);
  motion.betas = Eigen::VectorXd::LinSpaced(10, -1.0, 1.0);
  const std::string path = JoinPath(MakeTestDir(), "poses.npz");
  WritePoseSequence(path, motion);
  const PoseSequence read = ReadPoseSequence(path);
  ASSERT_EQ(read.num_frames(), 7);
  for (int frame = 0; frame < 7; ++frame) {
    EXPECT_EQ(read.poses[frame], motion.poses[frame]);
    EXPECT_EQ(read.translations[frame], motion.translations[frame]);
  }
  EXPECT_EQ(read.betas, motion.betas);
}

TEST(Motion, ReadsAmassLayoutAndRejectsBadShapes) {
  const std::string dir = MakeTestDir();
  NpzArchive amass;
  amass["poses"].shape = {3, 156};
  amass["poses"].values.assign(3 * 156, 0.0);
  amass["poses"].values[156 + 5] = 0.25;          // Frame 1, left hip z.
  amass["poses"].values[156 + 100] = 9.0;         // A finger joint: ignored.
  amass["poses"].values[156 + 3 * 21 + 2] = 0.5;  // Right wrist z: kept.
  amass["poses"].values[156 + 3 * 22] = 7.0;      // First left-hand finger.
  amass["poses"].values[156 + 3 * 23 + 1] = 8.0;  // Another finger joint.
  amass["trans"].shape = {3, 3};
  amass["trans"].values.assign(9, 0.5);
  const std::string amass_path = JoinPath(dir, "amass.npz");
  WriteNpz(amass_path, amass);
  const PoseSequence read = ReadPoseSequence(amass_path);
  ASSERT_EQ(read.num_frames(), 3);
  EXPECT_EQ(read.poses[1][5], 0.25);
  EXPECT_EQ(read.poses[1][3 * 21 + 2], 0.5);
  // SMPL's hand joints 22 and 23 are zero, not SMPL-H's finger values.
  EXPECT_EQ(read.poses[1].tail<6>().norm(), 0.0);
  EXPECT_EQ(read.betas.size(), 0);

  NpzArchive wrong = amass;
  wrong["trans"].shape = {2, 3};
  wrong["trans"].values.assign(6, 0.0);
  const std::string wrong_path = JoinPath(dir, "wrong.npz");
  WriteNpz(wrong_path, wrong);
  try {
    ReadPoseSequence(wrong_path);
    FAIL() << "no error";
  } catch (const InputError& error) {
    const std::string message = error.what();
    EXPECT_NE(message.find("wrong.npz"), std::string::npos) << message;
    EXPECT_NE(message.find("trans"), std::string::npos) << message;
  }

  NpzArchive nan = amass;
  nan["poses"].values[7] = std::nan("");
  const std::string nan_path = JoinPath(dir, "nan.npz");
  WriteNpz(nan_path, nan);
  EXPECT_THROW(ReadPoseSequence(nan_path), InputError);
}

}  // namespace
}  // namespace pina
