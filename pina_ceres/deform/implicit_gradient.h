// Implicit differentiation of the correspondence roots (SNARF; PINA Sec. 3.2)
// and the posed normal (PINA eq. 6).
//
// At a root x_c* of F(x_c, theta) = sum_i w_i(x_c) B_i [x_c; 1] - x_d,
//   J = dF/dx_c = sum_i w_i R_i + sum_i (B_i [x_c; 1]) grad w_i^T,
//   d x_c* / d theta = -J^-1 dF/d theta,   d x_c* / d x_d = J^-1.
// The search itself is not differentiated: the root is a fixed point and only
// its linearisation enters the gradients.
//
// Two forms are offered. Jacobians per root (small: 3 x 75 for the pose) for
// checks and small problems; and vector-Jacobian products for training, where
// upstream gradients dL/dx_c* of many points are pulled back in one pass:
//   pose    through per-bone gradients dL/dB_i (3 x 4 each, accumulated over
//           points), contracted once with d B_i / d(pose, translation);
//   weights through the 24-vector g per point that the skinning network's own
//           VJP consumes at the (fixed) input x_c*.
#ifndef PINA_CERES_DEFORM_IMPLICIT_GRADIENT_H_
#define PINA_CERES_DEFORM_IMPLICIT_GRADIENT_H_

#include <Eigen/Core>
#include <vector>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/deform/canonical_skeleton.h"
#include "pina_ceres/deform/skinning_field.h"

namespace pina {

using Vector24d = Eigen::Matrix<double, kNumJoints, 1>;
using PoseGradientVector = Eigen::Matrix<double, kNumPoseVariables, 1>;
// dL/dB_i per bone.
using BoneGradients = BoneTransforms<double>;

// F linearised at one root.
struct RootLinearization {
  Eigen::Vector3d canonical;                         // x_c*.
  Vector24d weights;                                 // w(x_c*).
  Eigen::Matrix<double, 3, kNumJoints> bone_points;  // Column i: B_i [x_c*; 1].
  Eigen::Matrix3d jacobian;                          // J = dF/dx_c.
  // J^-1 = d x_c* / d x_d. Zero when J is singular (then every derivative
  // below is zero: such a root carries no gradient).
  Eigen::Matrix3d inverse_jacobian;
  bool singular = false;
};

RootLinearization LinearizeRoot(const SkinningField& field,
                                const BoneTransforms<double>& bones,
                                const Eigen::Vector3d& canonical);
// Batched field evaluation, parallel over chunks. canonical: 3 x N.
std::vector<RootLinearization> LinearizeRoots(
    const SkinningField& field,
    const BoneTransforms<double>& bones,
    const Eigen::Matrix3Xd& canonical);

// (i) d x_c* / d(pose, translation) = -J^-1 sum_i w_i (d B_i / d theta) [x_c*;
// 1].
PoseJacobian RootPoseJacobian(const RootLinearization& root,
                              const BoneJacobians& bone_jacobians);

// dL/dB_i += w_i v [x_c*; 1]^T with v = -J^-T upstream, upstream = dL/dx_c*.
void AccumulateRootBoneGradients(const RootLinearization& root,
                                 const Eigen::Vector3d& upstream,
                                 BoneGradients* bone_gradients);
// sum_i <dL/dB_i, d B_i / d theta>: dL/d(pose, translation).
PoseGradientVector PoseGradientFromBones(const BoneGradients& bone_gradients,
                                         const BoneJacobians& bone_jacobians);
// Both at once for many roots: sum_n (d x_c*_n / d theta)^T upstream(:, n).
// upstream: 3 x N.
PoseGradientVector RootPoseGradient(const std::vector<RootLinearization>& roots,
                                    const Eigen::Matrix3Xd& upstream,
                                    const BoneJacobians& bone_jacobians);
BoneGradients ZeroBoneGradients();

// dL/dx_d = J^-T upstream (for deformed points that depend on parameters).
Eigen::Vector3d DeformedPointGradient(const RootLinearization& root,
                                      const Eigen::Vector3d& upstream);

// (ii) The skinning network's output gradient at x_c*:
// g_i = -(J^-T upstream) . (B_i [x_c*; 1]), so that for any weight
// parameters phi, dL/dphi = sum_i g_i d w_i(x_c*) / d phi.
Vector24d SkinningOutputGradient(const RootLinearization& root,
                                 const Eigen::Vector3d& upstream);
// Batched: 24 x N, column n for root n and upstream(:, n).
Eigen::MatrixXd SkinningOutputGradients(
    const std::vector<RootLinearization>& roots,
    const Eigen::Matrix3Xd& upstream);

// (iii) PINA eq. 6: n_d = normalize(sum_i w_i R_i n_c), and its partial
// derivatives with x_c* held fixed (the dependence of w and n_c on x_c*, hence
// on the pose, is the caller's chain through RootPoseJacobian).
struct PosedNormal {
  Eigen::Vector3d normal;
  Eigen::Matrix3d d_canonical_normal;              // d n_d / d n_c.
  Eigen::Matrix<double, 3, kNumJoints> d_weights;  // d n_d / d w.
  PoseJacobian d_pose;  // d n_d / d(pose, translation); zero without jacobians.
};
// `bone_jacobians` may be null (d_pose is then zero). n_c need not be unit.
PosedNormal PoseNormal(const Eigen::Vector3d& canonical_normal,
                       const Vector24d& weights,
                       const BoneTransforms<double>& bones,
                       const BoneJacobians* bone_jacobians);
// VJP form: given dL/dn_d, adds the pose part to `bone_gradients` (rotation
// columns) and returns dL/dn_c; `weight_gradient` (may be null) gets dL/dw.
Eigen::Vector3d AccumulateNormalGradients(
    const Eigen::Vector3d& canonical_normal,
    const Vector24d& weights,
    const BoneTransforms<double>& bones,
    const Eigen::Vector3d& upstream,
    BoneGradients* bone_gradients,
    Vector24d* weight_gradient);

}  // namespace pina

#endif  // PINA_CERES_DEFORM_IMPLICIT_GRADIENT_H_
