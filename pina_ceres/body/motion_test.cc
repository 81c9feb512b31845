#include "pina_ceres/body/motion.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <utility>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/default_body.h"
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

TEST(Motion, TrainingTestAndPoseInitMotionsAreDisjointAndComplete) {
  std::vector<std::string> all;
  for (const auto* list :
       {&TrainingMotionNames(), &TestMotionNames(), &PoseInitMotionNames()}) {
    for (const std::string& name : *list) {
      EXPECT_EQ(std::count(all.begin(), all.end(), name), 0) << name;
      all.push_back(name);
    }
  }
  std::vector<std::string> known = ProceduralMotionNames();
  std::sort(all.begin(), all.end());
  std::sort(known.begin(), known.end());
  EXPECT_EQ(all, known);
  // The benchmark split is the one it has always been.
  EXPECT_EQ(TrainingMotionNames(), std::vector<std::string>({"walk", "turn"}));
  EXPECT_EQ(TestMotionNames(),
            std::vector<std::string>({"squat", "arm_raise", "reach", "twist"}));
}

const BodyModel& DefaultBody() {
  static const BodyModel body = MakeDefaultBody();
  return body;
}

// Posed joint positions (world) of the default body.
std::array<Eigen::Vector3d, kNumJoints> PosedJoints(
    const PoseVector& pose, const Eigen::Vector3d& translation) {
  const BodyPoser poser(DefaultBody(), Eigen::VectorXd());
  BoneTransforms<double> bones;
  poser.PoseVertices(pose, translation, &bones);
  std::array<Eigen::Vector3d, kNumJoints> joints;
  for (int j = 0; j < kNumJoints; ++j) {
    const Eigen::Vector3d rest = poser.rest_joints().row(j).transpose();
    joints[j] = bones[j].leftCols<3>() * rest + bones[j].col(3);
  }
  return joints;
}

double LowestY(const PoseVector& pose, const Eigen::Vector3d& translation) {
  const BodyPoser poser(DefaultBody(), Eigen::VectorXd());
  return poser.PoseVertices(pose, translation).col(1).minCoeff();
}

// Highest posed vertex of the head (skinned mostly to the head joint).
double HeadTopY(const PoseVector& pose, const Eigen::Vector3d& translation) {
  const BodyPoser poser(DefaultBody(), Eigen::VectorXd());
  const Eigen::MatrixXd vertices = poser.PoseVertices(pose, translation);
  double top = -1e9;
  for (int v = 0; v < vertices.rows(); ++v) {
    if (DefaultBody().skinning_weights(v, 15) > 0.5) {
      top = std::max(top, vertices(v, 1));
    }
  }
  return top;
}

double Degrees(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) *
         180.0 / M_PI;
}

TEST(Motion, SquatArmsUpIsADeepSquatWithFeetOnTheFloorAndArmsOverhead) {
  const PoseSequence squat = MakeProceduralMotion("squat_arms_up", 12, 0.0);
  const double floor = LowestY(PoseVector::Zero(), Eigen::Vector3d::Zero());
  const std::array<Eigen::Vector3d, kNumJoints> rest =
      PosedJoints(PoseVector::Zero(), Eigen::Vector3d::Zero());
  double deepest_drop = 0;
  for (int frame = 0; frame < 12; ++frame) {
    SCOPED_TRACE(frame);
    const PoseVector& pose = squat.poses[frame];
    const Eigen::Vector3d& translation = squat.translations[frame];
    const std::array<Eigen::Vector3d, kNumJoints> joints =
        PosedJoints(pose, translation);
    // Feet planted: the soles stay on the floor (within 1.5 cm, the heel
    // rounding as the ankle flexes) and the ankles where they stood.
    EXPECT_NEAR(LowestY(pose, translation), floor, 0.015);
    for (int ankle : {kLeftAnkle, kRightAnkle}) {
      EXPECT_LT((joints[ankle] - rest[ankle]).norm(), 0.01);
    }
    // Arms overhead: both wrists 15 cm above the top of the head, the arms
    // within 25 degrees of vertical, the elbows above the shoulders.
    const double head_top = HeadTopY(pose, translation);
    for (const auto& [shoulder, wrist] :
         {std::pair{kLeftShoulder, kLeftWrist},
          std::pair{kRightShoulder, kRightWrist}}) {
      EXPECT_GT(joints[wrist].y(), head_top + 0.15) << wrist;
      EXPECT_LT(
          Degrees(joints[wrist] - joints[shoulder], Eigen::Vector3d::UnitY()),
          25)
          << wrist;
    }
    EXPECT_GT(joints[kLeftElbow].y(), joints[kLeftShoulder].y() + 0.1);
    deepest_drop = std::max(deepest_drop, rest[0].y() - joints[0].y());
  }
  // The bottom of the squat (frame 6): knees bent 100-120 degrees, thighs
  // within 10 degrees of horizontal, the pelvis some 40 cm lower.
  const std::array<Eigen::Vector3d, kNumJoints> bottom =
      PosedJoints(squat.poses[6], squat.translations[6]);
  for (const auto& [hip, knee, ankle] :
       {std::array<int, 3>{kLeftHip, kLeftKnee, kLeftAnkle},
        std::array<int, 3>{kRightHip, kRightKnee, kRightAnkle}}) {
    const Eigen::Vector3d thigh = bottom[knee] - bottom[hip];
    const Eigen::Vector3d shin = bottom[ankle] - bottom[knee];
    const double knee_angle = Degrees(thigh, shin);
    EXPECT_GT(knee_angle, 100);
    EXPECT_LT(knee_angle, 120);
    EXPECT_LT(std::abs(Degrees(thigh, Eigen::Vector3d::UnitY()) - 90), 10);
    EXPECT_GT(thigh.z(), 0.3);  // Forward.
  }
  EXPECT_GT(deepest_drop, 0.35);
  EXPECT_NEAR(deepest_drop, rest[0].y() - bottom[0].y(), 1e-9);
}

TEST(Motion, SquatArmsUpRepeatsEveryTwelveFrames) {
  const PoseSequence squat = MakeProceduralMotion("squat_arms_up", 30, 0.0);
  for (int frame = 0; frame + 12 < 30; ++frame) {
    EXPECT_EQ(squat.poses[frame], squat.poses[frame + 12]) << frame;
    EXPECT_LT(
        (squat.translations[frame] - squat.translations[frame + 12]).norm(),
        1e-12);
  }
  EXPECT_GT((squat.poses[6] - squat.poses[0]).norm(), 1.0);
}

TEST(Motion, TurnInPlaceTurnsAFullCircleOnPlantedFeet) {
  const PoseSequence turn = MakeProceduralMotion("turn_in_place", 30, 360.0);
  const double floor = LowestY(PoseVector::Zero(), Eigen::Vector3d::Zero());
  double max_arm_change = 0;
  for (int frame = 0; frame < 30; ++frame) {
    // 360 / 29 degrees per frame about the vertical axis.
    const Eigen::Vector3d root = turn.poses[frame].head<3>();
    EXPECT_NEAR(root.y(), 2 * M_PI * frame / 29, 1e-12);
    EXPECT_EQ(root.x(), 0);
    EXPECT_EQ(root.z(), 0);
    EXPECT_NEAR(
        LowestY(turn.poses[frame], turn.translations[frame]), floor, 0.005);
    max_arm_change = std::max(max_arm_change,
                              (turn.poses[frame].segment<3>(3 * kLeftShoulder) -
                               turn.poses[0].segment<3>(3 * kLeftShoulder))
                                  .norm());
  }
  // Small arm motion: more than 5 and less than 40 degrees.
  EXPECT_GT(max_arm_change, 5 * M_PI / 180);
  EXPECT_LT(max_arm_change, 40 * M_PI / 180);
}

TEST(Motion, A360DegreeTurnEndsFacingLikeItStarted) {
  // --turn_degrees=360 --num_frames=30 makes a full circle for every motion:
  // the last frame's root rotation is the first one's.
  for (const char* name : {"walk", "turn_in_place"}) {
    const PoseSequence motion = MakeProceduralMotion(name, 30, 360.0);
    const Eigen::Matrix3d first =
        AxisAngleToRotation(motion.poses.front().data());
    const Eigen::Matrix3d last =
        AxisAngleToRotation(motion.poses.back().data());
    EXPECT_LT((first - last).norm(), 1e-9) << name;
    const Eigen::Matrix3d half = AxisAngleToRotation(motion.poses[15].data());
    EXPECT_GT((first - half).norm(), 2.0) << name;  // Faces away half-way.
  }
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

// LoadMotion, what the tools' --motion reads: a name or a pose-sequence file.
TEST(Motion, LoadMotionTakesANameOrAPoseSequenceFile) {
  EXPECT_TRUE(IsPoseSequenceFile("dir/poses.npz"));
  EXPECT_FALSE(IsPoseSequenceFile("squat"));
  EXPECT_EQ(LoadMotion("squat", 0, 9).num_frames(), 9);
  const PoseSequence squat = LoadMotion("squat", 4, 9, 30.0);
  ASSERT_EQ(squat.num_frames(), 4);
  EXPECT_EQ(squat.poses[3], MakeProceduralMotion("squat", 4, 30.0).poses[3]);
  const std::string path = JoinPath(MakeTestDir(), "poses.npz");
  WritePoseSequence(path, MakeProceduralMotion("reach", 5));
  EXPECT_EQ(LoadMotion(path, 0, 9).num_frames(), 5);
  EXPECT_EQ(LoadMotion(path, 2, 9).translations.size(), 2u);
  EXPECT_NE(InputErrorMessage([&] {
              LoadMotion(path, 6, 9);
            }).find("--num_frames=6 but the sequence has 5 frames"),
            std::string::npos);
  EXPECT_NE(InputErrorMessage([] {
              LoadMotion("moonwalk", 0, 9);
            }).find("unknown motion 'moonwalk'"),
            std::string::npos);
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
