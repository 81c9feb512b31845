// Canonical-to-posed bone transforms and their pose Jacobians.
#include "pina_ceres/deform/canonical_skeleton.h"

#include <ceres/jet.h>
#include <glog/logging.h>

#include <Eigen/Dense>

namespace pina {

Eigen::Matrix<double, 3, 4> InverseAffine(
    const Eigen::Matrix<double, 3, 4>& transform) {
  Eigen::Matrix<double, 3, 4> inverse;
  const Eigen::Matrix3d linear_inverse = transform.leftCols<3>().inverse();
  inverse.leftCols<3>() = linear_inverse;
  inverse.col(3) = -linear_inverse * transform.col(3);
  return inverse;
}

CanonicalSkeleton::CanonicalSkeleton(const std::array<int, kNumJoints>& parents,
                                     const RestJoints& rest_joints,
                                     const PoseVector& canonical_pose)
    : parents_(parents),
      rest_joints_(rest_joints),
      canonical_pose_(canonical_pose) {
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  ComputeBoneTransforms(parents_,
                        rest_joints_,
                        canonical_pose_.data(),
                        zero.data(),
                        &canonical_transforms_);
  for (int i = 0; i < kNumJoints; ++i) {
    canonical_inverses_[i] = InverseAffine(canonical_transforms_[i]);
  }
}

CanonicalSkeleton::CanonicalSkeleton(const BodyPoser& poser,
                                     const PoseVector& canonical_pose)
    : CanonicalSkeleton(
          poser.model().parents, poser.rest_joints(), canonical_pose) {}

BoneTransforms<double> CanonicalSkeleton::Bones(
    const PoseVector& pose, const Eigen::Vector3d& translation) const {
  BoneTransforms<double> bones;
  ComputeBones(pose.data(), translation.data(), &bones);
  return bones;
}

void CanonicalSkeleton::BonesAndJacobians(const PoseVector& pose,
                                          const Eigen::Vector3d& translation,
                                          BoneTransforms<double>* bones,
                                          BoneJacobians* jacobians) const {
  CHECK(bones != nullptr);
  CHECK(jacobians != nullptr);
  using Jet = ceres::Jet<double, kNumPoseVariables>;
  std::array<Jet, kNumPoseParameters> pose_jets;
  std::array<Jet, 3> translation_jets;
  for (int p = 0; p < kNumPoseParameters; ++p) pose_jets[p] = Jet(pose[p], p);
  for (int a = 0; a < 3; ++a) {
    translation_jets[a] = Jet(translation[a], kNumPoseParameters + a);
  }
  BoneTransforms<Jet> bone_jets;
  ComputeBones(pose_jets.data(), translation_jets.data(), &bone_jets);
  for (int i = 0; i < kNumJoints; ++i) {
    for (int c = 0; c < 4; ++c) {
      for (int r = 0; r < 3; ++r) {
        (*bones)[i](r, c) = bone_jets[i](r, c).a;
        (*jacobians)[i].row(r + 3 * c) = bone_jets[i](r, c).v.transpose();
      }
    }
  }
}

}  // namespace pina
