// Tests of the SMPL skeleton tables: the kinematic tree, joint names and the
// Da-pose.
#include "pina_ceres/body/skeleton.h"

#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <string>

namespace pina {
namespace {

int JointIndex(const std::string& name) {
  for (int i = 0; i < kNumJoints; ++i) {
    if (name == kJointNames[i]) return i;
  }
  ADD_FAILURE() << "no joint " << name;
  return -1;
}

std::string Mirrored(const std::string& name) {
  if (name.rfind("left_", 0) == 0) return "right_" + name.substr(5);
  if (name.rfind("right_", 0) == 0) return "left_" + name.substr(6);
  return name;
}

TEST(Skeleton, ParentsFormATreeRootedAtThePelvis) {
  EXPECT_EQ(kSmplParents[0], -1);
  std::vector<int> num_children(kNumJoints, 0);
  for (int i = 1; i < kNumJoints; ++i) {
    EXPECT_GE(kSmplParents[i], 0) << i;
    EXPECT_LT(kSmplParents[i], i)
        << i;  // Parents first: one pass of forward kinematics.
    ++num_children[kSmplParents[i]];
  }
  // Every joint reaches the root in fewer than 24 steps.
  for (int i = 0; i < kNumJoints; ++i) {
    int joint = i, steps = 0;
    while (joint != 0 && steps < kNumJoints)
      joint = kSmplParents[joint], ++steps;
    EXPECT_EQ(joint, 0) << i;
  }
  EXPECT_EQ(num_children[0], 3);   // Both hips and spine1.
  EXPECT_EQ(num_children[9], 3);   // spine3: neck and both collars.
  EXPECT_EQ(num_children[15], 0);  // Head, hands and feet are leaves.
  EXPECT_EQ(num_children[22], 0);
  EXPECT_EQ(num_children[10], 0);
}

TEST(Skeleton, ParentsMatchSmplJointNames) {
  const std::vector<std::pair<std::string, std::string>> child_parent = {
      {"left_hip", "pelvis"},
      {"spine1", "pelvis"},
      {"left_knee", "left_hip"},
      {"left_ankle", "left_knee"},
      {"left_foot", "left_ankle"},
      {"spine2", "spine1"},
      {"spine3", "spine2"},
      {"neck", "spine3"},
      {"head", "neck"},
      {"left_collar", "spine3"},
      {"left_shoulder", "left_collar"},
      {"left_elbow", "left_shoulder"},
      {"left_wrist", "left_elbow"},
      {"left_hand", "left_wrist"}};
  for (const auto& [child, parent] : child_parent) {
    EXPECT_EQ(kSmplParents[JointIndex(child)], JointIndex(parent)) << child;
    // The skeleton is left-right symmetric.
    EXPECT_EQ(kSmplParents[JointIndex(Mirrored(child))],
              JointIndex(Mirrored(parent)))
        << Mirrored(child);
  }
  std::set<std::string> names(kJointNames.begin(), kJointNames.end());
  EXPECT_EQ(names.size(), static_cast<size_t>(kNumJoints));
}

TEST(Skeleton, JointConstantsNameTheirJoints) {
  EXPECT_STREQ(kJointNames[kPelvis], "pelvis");
  EXPECT_STREQ(kJointNames[kSpine1], "spine1");
  EXPECT_STREQ(kJointNames[kSpine3], "spine3");
  EXPECT_STREQ(kJointNames[kRightFoot], "right_foot");
  EXPECT_STREQ(kJointNames[kLeftCollar], "left_collar");
  EXPECT_STREQ(kJointNames[kHead], "head");
  EXPECT_STREQ(kJointNames[kRightElbow], "right_elbow");
  EXPECT_STREQ(kJointNames[kLeftWrist], "left_wrist");
  EXPECT_STREQ(kJointNames[kRightHand], "right_hand");
  // Every left joint's mirror is the right joint of the same name.
  EXPECT_EQ(kMirroredJoints[kLeftHip], kRightHip);
  EXPECT_EQ(kMirroredJoints[kLeftKnee], kRightKnee);
  EXPECT_EQ(kMirroredJoints[kLeftAnkle], kRightAnkle);
  EXPECT_EQ(kMirroredJoints[kLeftShoulder], kRightShoulder);
  EXPECT_EQ(kMirroredJoints[kLeftHand], kRightHand);
}

TEST(Skeleton, TrainingStartBones) {
  std::set<std::string> names;
  for (const int bone : kTrainingStartBones) names.insert(kJointNames[bone]);
  EXPECT_EQ(names,
            (std::set<std::string>{"pelvis",
                                   "left_hip",
                                   "right_hip",
                                   "left_knee",
                                   "right_knee",
                                   "left_shoulder",
                                   "right_shoulder",
                                   "left_elbow",
                                   "right_elbow"}));
}

TEST(Skeleton, DaPoseSpreadsTheLegsOnly) {
  const PoseVector pose = DaPose();
  for (int i = 0; i < kNumPoseParameters; ++i) {
    if (i == 3 * JointIndex("left_hip") + 2) {
      EXPECT_NEAR(pose[i], M_PI / 6, 1e-15);
    } else if (i == 3 * JointIndex("right_hip") + 2) {
      EXPECT_NEAR(pose[i], -M_PI / 6, 1e-15);
    } else {
      EXPECT_EQ(pose[i], 0.0) << i;
    }
  }
  const PoseVector custom = DaPose(0.25);
  EXPECT_EQ(custom[5], 0.25);
  EXPECT_EQ(custom[8], -0.25);
  EXPECT_EQ(custom.norm(), std::sqrt(2 * 0.25 * 0.25));
}

TEST(Skeleton, MirroredJointsSwapLeftAndRight) {
  for (int j = 0; j < kNumJoints; ++j) {
    EXPECT_EQ(kMirroredJoints[j], JointIndex(Mirrored(kJointNames[j])))
        << kJointNames[j];
    EXPECT_EQ(kMirroredJoints[kMirroredJoints[j]], j);
  }
}

TEST(Skeleton, MirroringTwiceGivesThePoseBackAndTheDaPoseIsSymmetric) {
  PoseVector pose;
  for (int i = 0; i < kNumPoseParameters; ++i)
    pose[i] = std::sin(1.7 * i + 0.3);
  EXPECT_EQ(MirrorBodyPose(MirrorBodyPose(pose)), pose);
  EXPECT_NE(MirrorBodyPose(pose), pose);
  EXPECT_EQ(MirrorBodyPose(DaPose()), DaPose());
}

}  // namespace
}  // namespace pina
