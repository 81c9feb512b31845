// The SMPL-compatible 24-joint skeleton: joint names, order, kinematic tree,
// the bones used as root-finding starts, and the canonical "Da-pose".
#ifndef PINA_CERES_BODY_SKELETON_H_
#define PINA_CERES_BODY_SKELETON_H_

#include <Eigen/Core>
#include <array>

namespace pina {

inline constexpr int kNumJoints = 24;
inline constexpr int kNumPoseParameters =
    3 * kNumJoints;  // Axis-angle per joint.
inline constexpr int kNumBodyPoseParameters =
    kNumPoseParameters - 3;  // No global orient.

// SMPL order: 0 pelvis, 1 left_hip, 2 right_hip, 3 spine1, 4 left_knee,
// 5 right_knee, 6 spine2, 7 left_ankle, 8 right_ankle, 9 spine3, 10 left_foot,
// 11 right_foot, 12 neck, 13 left_collar, 14 right_collar, 15 head,
// 16 left_shoulder, 17 right_shoulder, 18 left_elbow, 19 right_elbow,
// 20 left_wrist, 21 right_wrist, 22 left_hand, 23 right_hand.
extern const std::array<const char*, kNumJoints> kJointNames;
// The same order by name, for code that poses or reads particular joints.
enum SmplJoint : int {
  kPelvis = 0,
  kLeftHip = 1,
  kRightHip = 2,
  kSpine1 = 3,
  kLeftKnee = 4,
  kRightKnee = 5,
  kSpine2 = 6,
  kLeftAnkle = 7,
  kRightAnkle = 8,
  kSpine3 = 9,
  kLeftFoot = 10,
  kRightFoot = 11,
  kNeck = 12,
  kLeftCollar = 13,
  kRightCollar = 14,
  kHead = 15,
  kLeftShoulder = 16,
  kRightShoulder = 17,
  kLeftElbow = 18,
  kRightElbow = 19,
  kLeftWrist = 20,
  kRightWrist = 21,
  kLeftHand = 22,
  kRightHand = 23,
};

// Parent of each joint; -1 for the root (stored as uint32 -1 in SMPL's
// kintree_table).
extern const std::array<int, kNumJoints> kSmplParents;
// Root-finding starts used in training (SNARF): pelvis, hips, knees, shoulders,
// elbows.
inline constexpr std::array<int, 9> kTrainingStartBones = {
    0, 1, 2, 4, 5, 16, 17, 18, 19};

using PoseVector = Eigen::Matrix<double, kNumPoseParameters, 1>;

// For each joint, its mirror image across the body's sagittal plane (x = 0 in
// the canonical frame, +x the body's left): left_* <-> right_*, the spine and
// head map to themselves.
extern const std::array<int, kNumJoints> kMirroredJoints;

// The body pose reflected across the sagittal plane: joint j gets the rotation
// of kMirroredJoints[j] with axis-angle (x, y, z) -> (x, -y, -z), so that a
// left-right symmetric body posed with it is the mirror image of the body
// posed with `pose`. The root's rotation (the first 3 values) is reflected
// too; a caller keeping the body's orientation sets it back.
PoseVector MirrorBodyPose(const PoseVector& pose);

// SNARF's canonical pose: zero pose with the hips rotated about z by
// +-leg_angle so the legs are spread and do not touch (pose[5] = +angle,
// pose[8] = -angle).
PoseVector DaPose(double leg_angle = 0.5235987755982988 /* pi / 6 */);

}  // namespace pina

#endif  // PINA_CERES_BODY_SKELETON_H_
