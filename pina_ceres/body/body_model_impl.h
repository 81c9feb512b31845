// Template implementations for body_model.h (Rodrigues, forward kinematics,
// linear blend skinning with pose blend shapes), written for double and
// ceres::Jet alike; include body_model.h instead.
#ifndef PINA_CERES_BODY_BODY_MODEL_IMPL_H_
#define PINA_CERES_BODY_BODY_MODEL_IMPL_H_

#include <glog/logging.h>

#include <cmath>
#include <limits>

namespace pina {

template <typename T>
Eigen::Matrix<T, 3, 3> AxisAngleToRotation(const T* axis_angle) {
  using std::cos;
  using std::sin;
  using std::sqrt;
  const T& x = axis_angle[0];
  const T& y = axis_angle[1];
  const T& z = axis_angle[2];
  const T theta2 = x * x + y * y + z * z;
  // R = c I + a [w]_x + b w w^T with c = cos(theta), a = sin(theta) / theta,
  // b = (1 - cos(theta)) / theta^2.
  T c, a, b;
  if (theta2 > T(std::numeric_limits<double>::epsilon())) {
    const T theta = sqrt(theta2);
    c = cos(theta);
    a = sin(theta) / theta;
    b = (T(1.0) - c) / theta2;
  } else {
    // Taylor series: avoids 0/0 and sqrt(0) (whose derivative is infinite) so
    // that Jets get the exact value and derivatives, dR = [dw]_x, at zero
    // rotation.
    c = T(1.0) - theta2 / T(2.0);
    a = T(1.0) - theta2 / T(6.0);
    b = T(0.5) - theta2 / T(24.0);
  }
  Eigen::Matrix<T, 3, 3> rotation;
  rotation(0, 0) = c + b * x * x;
  rotation(0, 1) = b * x * y - a * z;
  rotation(0, 2) = b * x * z + a * y;
  rotation(1, 0) = b * x * y + a * z;
  rotation(1, 1) = c + b * y * y;
  rotation(1, 2) = b * y * z - a * x;
  rotation(2, 0) = b * x * z - a * y;
  rotation(2, 1) = b * y * z + a * x;
  rotation(2, 2) = c + b * z * z;
  return rotation;
}

template <typename T>
void ComputeBoneTransforms(
    const std::array<int, kNumJoints>& parents,
    const std::array<Eigen::Matrix<T, 3, 1>, kNumJoints>& rest_joints,
    const T* pose,
    const T* translation,
    BoneTransforms<T>* bone_transforms) {
  CHECK(bone_transforms != nullptr);
  BoneTransforms<T>& transforms = *bone_transforms;
  // Chain [R_i | j_i - j_parent] from the root; parents precede children
  // (Validate()).
  for (int i = 0; i < kNumJoints; ++i) {
    const Eigen::Matrix<T, 3, 3> rotation = AxisAngleToRotation(pose + 3 * i);
    const int parent = parents[i];
    if (parent < 0) {
      CHECK_EQ(i, 0) << "only joint 0 may be the root";
      transforms[i].template leftCols<3>() = rotation;
      transforms[i].col(3) = rest_joints[i];
    } else {
      CHECK_LT(parent, i) << "parents must precede their children";
      const Eigen::Matrix<T, 3, 3> parent_rotation =
          transforms[parent].template leftCols<3>();
      transforms[i].template leftCols<3>() = parent_rotation * rotation;
      transforms[i].col(3) =
          parent_rotation * (rest_joints[i] - rest_joints[parent]) +
          transforms[parent].col(3);
    }
  }
  // G_i <- G_i [I | -j_i], so G_i maps rest-pose points (not joint-relative
  // ones); then the global translation.
  const Eigen::Matrix<T, 3, 1> t(
      translation[0], translation[1], translation[2]);
  for (int i = 0; i < kNumJoints; ++i) {
    transforms[i].col(3) =
        transforms[i].col(3) -
        transforms[i].template leftCols<3>() * rest_joints[i] + t;
  }
}

template <typename T>
void ComputeBoneTransforms(const std::array<int, kNumJoints>& parents,
                           const RestJoints& rest_joints,
                           const T* pose,
                           const T* translation,
                           BoneTransforms<T>* bone_transforms) {
  std::array<Eigen::Matrix<T, 3, 1>, kNumJoints> joints;
  for (int i = 0; i < kNumJoints; ++i) {
    joints[i] = rest_joints.row(i).transpose().template cast<T>();
  }
  ComputeBoneTransforms(parents, joints, pose, translation, bone_transforms);
}

template <typename T>
PoseFeature<T> ComputePoseFeature(const T* pose) {
  PoseFeature<T> feature(kNumPoseFeatures);
  for (int joint = 1; joint < kNumJoints; ++joint) {
    const Eigen::Matrix<T, 3, 3> rotation =
        AxisAngleToRotation(pose + 3 * joint);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) {
        feature[9 * (joint - 1) + 3 * r + c] =
            r == c ? rotation(r, c) - T(1.0) : rotation(r, c);
      }
    }
  }
  return feature;
}

template <typename T>
Eigen::Matrix<T, 3, 1> BodyPoser::PoseVertex(
    int v,
    const BoneTransforms<T>& bone_transforms,
    const PoseFeature<T>& pose_feature) const {
  DCHECK_GE(v, 0);
  DCHECK_LT(v, shaped_vertices_.rows());
  Eigen::Matrix<T, 3, 1> x =
      shaped_vertices_.row(v).transpose().template cast<T>();
  if (model_.has_pose_blend_shapes()) {
    CHECK_EQ(pose_feature.size(), kNumPoseFeatures);
    for (int axis = 0; axis < 3; ++axis) {
      T offset(0.0);
      for (int k = 0; k < kNumPoseFeatures; ++k) {
        offset += model_.posedirs(3 * v + axis, k) * pose_feature[k];
      }
      x[axis] += offset;
    }
  }
  // Blend the transforms (not the transformed points): one 3x4 product per
  // vertex.
  Eigen::Matrix<T, 3, 4> blended = Eigen::Matrix<T, 3, 4>::Zero();
  for (int joint = 0; joint < kNumJoints; ++joint) {
    const double weight = model_.skinning_weights(v, joint);
    if (weight == 0.0) continue;  // SMPL weights are sparse.
    for (int c = 0; c < 4; ++c) {
      for (int r = 0; r < 3; ++r)
        blended(r, c) += weight * bone_transforms[joint](r, c);
    }
  }
  return blended.template leftCols<3>() * x + blended.col(3);
}

template <typename T>
Eigen::Matrix<T, 3, 1> BodyPoser::PoseVertex(
    int v, const BoneTransforms<T>& bone_transforms, const T* pose) const {
  if (!model_.has_pose_blend_shapes()) {
    return PoseVertex(v, bone_transforms, PoseFeature<T>());
  }
  return PoseVertex(v, bone_transforms, ComputePoseFeature(pose));
}

}  // namespace pina

#endif  // PINA_CERES_BODY_BODY_MODEL_IMPL_H_
