#include "pina_ceres/body/skeleton.h"

namespace pina {

const std::array<const char*, kNumJoints> kJointNames = {
    "pelvis",        "left_hip",       "right_hip",    "spine1",
    "left_knee",     "right_knee",     "spine2",       "left_ankle",
    "right_ankle",   "spine3",         "left_foot",    "right_foot",
    "neck",          "left_collar",    "right_collar", "head",
    "left_shoulder", "right_shoulder", "left_elbow",   "right_elbow",
    "left_wrist",    "right_wrist",    "left_hand",    "right_hand"};

const std::array<int, kNumJoints> kSmplParents = {
    -1, 0, 0, 0,  1,  2,  3,  4,  5,  6,  7,  8,
    9,  9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21};

const std::array<int, kNumJoints> kMirroredJoints = {
    0,  2,  1,  3,  5,  4,  6,  8,  7,  9,  11, 10,
    12, 14, 13, 15, 17, 16, 19, 18, 21, 20, 23, 22};

PoseVector MirrorBodyPose(const PoseVector& pose) {
  PoseVector mirrored;
  for (int j = 0; j < kNumJoints; ++j) {
    const Eigen::Vector3d rotation = pose.segment<3>(3 * kMirroredJoints[j]);
    mirrored.segment<3>(3 * j) =
        Eigen::Vector3d(rotation.x(), -rotation.y(), -rotation.z());
  }
  return mirrored;
}

PoseVector DaPose(double leg_angle) {
  PoseVector pose = PoseVector::Zero();
  pose[3 * 1 + 2] = leg_angle;   // left_hip about z.
  pose[3 * 2 + 2] = -leg_angle;  // right_hip about z.
  return pose;
}

}  // namespace pina
