// CanonicalSkeleton: the bone transforms that map the canonical space of the
// avatar (the shaped body in a fixed canonical pose, SNARF's Da-pose by
// default) to posed space, and their derivatives with respect to the pose.
//
// BodyModel's bone transforms G_i(pose, t) map the zero-pose body to posed
// space. Canonical points live in the canonical pose, so the transforms the
// skinning uses are B_i = G_i(pose, t) G_i(canonical_pose, 0)^-1.
#ifndef PINA_CERES_DEFORM_CANONICAL_SKELETON_H_
#define PINA_CERES_DEFORM_CANONICAL_SKELETON_H_

#include <Eigen/Core>
#include <array>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/skeleton.h"

namespace pina {

// Pose (72 axis-angle values) followed by the translation (3): the variables
// the pose derivatives are taken with respect to.
inline constexpr int kNumPoseVariables = kNumPoseParameters + 3;
using PoseJacobian = Eigen::Matrix<double, 3, kNumPoseVariables>;
// d B_i / d(pose, translation) per bone: row r + 3 c holds d B_i(r, c).
using BoneJacobians =
    std::array<Eigen::Matrix<double, 12, kNumPoseVariables>, kNumJoints>;

class CanonicalSkeleton {
 public:
  // `parents` as in BodyModel (root first, parents before children).
  CanonicalSkeleton(const std::array<int, kNumJoints>& parents,
                    const RestJoints& rest_joints,
                    const PoseVector& canonical_pose = DaPose());
  // Rest joints of the poser's shape.
  explicit CanonicalSkeleton(const BodyPoser& poser,
                             const PoseVector& canonical_pose = DaPose());

  const RestJoints& rest_joints() const { return rest_joints_; }
  const PoseVector& canonical_pose() const { return canonical_pose_; }
  // G_i(canonical_pose, 0): zero-pose body -> canonical space.
  const BoneTransforms<double>& canonical_transforms() const {
    return canonical_transforms_;
  }

  // B_i(pose, translation); T is double or a ceres::Jet.
  template <typename T>
  void ComputeBones(const T* pose,
                    const T* translation,
                    BoneTransforms<T>* bones) const;
  BoneTransforms<double> Bones(const PoseVector& pose,
                               const Eigen::Vector3d& translation) const;
  // Bones and d B_i / d(pose, translation), with Ceres Jets (once per pose).
  void BonesAndJacobians(const PoseVector& pose,
                         const Eigen::Vector3d& translation,
                         BoneTransforms<double>* bones,
                         BoneJacobians* jacobians) const;

 private:
  std::array<int, kNumJoints> parents_;
  RestJoints rest_joints_;
  PoseVector canonical_pose_;
  BoneTransforms<double> canonical_transforms_;
  BoneTransforms<double> canonical_inverses_;  // G_i(canonical_pose, 0)^-1.
};

// Inverse of a rigid (or any invertible affine) 3x4 transform.
Eigen::Matrix<double, 3, 4> InverseAffine(
    const Eigen::Matrix<double, 3, 4>& transform);

template <typename T>
void CanonicalSkeleton::ComputeBones(const T* pose,
                                     const T* translation,
                                     BoneTransforms<T>* bones) const {
  BoneTransforms<T> posed;
  ComputeBoneTransforms(parents_, rest_joints_, pose, translation, &posed);
  for (int i = 0; i < kNumJoints; ++i) {
    const Eigen::Matrix<T, 3, 3> rotation =
        canonical_inverses_[i].leftCols<3>().template cast<T>();
    const Eigen::Matrix<T, 3, 1> offset =
        canonical_inverses_[i].col(3).template cast<T>();
    (*bones)[i].template leftCols<3>() =
        posed[i].template leftCols<3>() * rotation;
    (*bones)[i].col(3) =
        posed[i].template leftCols<3>() * offset + posed[i].col(3);
  }
}

}  // namespace pina

#endif  // PINA_CERES_DEFORM_CANONICAL_SKELETON_H_
