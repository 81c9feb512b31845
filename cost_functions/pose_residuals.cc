#include "cost_functions/pose_residuals.h"

#include <glog/logging.h>

namespace pina {
namespace {

using PoseJacobian = Eigen::Map<
    Eigen::
        Matrix<double, kPoseResidualSize, kNumPoseParameters, Eigen::RowMajor>>;
using TranslationJacobian = Eigen::Map<
    Eigen::
        Matrix<double, kPoseResidualSize, kTranslationSize, Eigen::RowMajor>>;

// Jacobian of [w_r pose; w_t translation] with respect to the pose block, times
// `sign`.
void SetPoseJacobian(double rotation_weight, double sign, double* jacobian) {
  if (jacobian == nullptr) return;
  PoseJacobian map(jacobian);
  map.setZero();
  map.topRows<kNumPoseParameters>().diagonal().setConstant(sign *
                                                           rotation_weight);
}

void SetTranslationJacobian(double translation_weight,
                            double sign,
                            double* jacobian) {
  if (jacobian == nullptr) return;
  TranslationJacobian map(jacobian);
  map.setZero();
  map.bottomRows<kTranslationSize>().diagonal().setConstant(sign *
                                                            translation_weight);
}

}  // namespace

InitialPoseCost::InitialPoseCost(const PoseVector& initial_pose,
                                 const Eigen::Vector3d& initial_translation,
                                 const PoseResidualWeights& weights)
    : initial_pose_(initial_pose),
      initial_translation_(initial_translation),
      weights_(weights) {
  CHECK(initial_pose.allFinite() && initial_translation.allFinite());
}

bool InitialPoseCost::Evaluate(double const* const* parameters,
                               double* residuals,
                               double** jacobians) const {
  const Eigen::Map<const PoseVector> pose(parameters[0]);
  const Eigen::Map<const Eigen::Vector3d> translation(parameters[1]);
  Eigen::Map<Eigen::Matrix<double, kPoseResidualSize, 1>> r(residuals);
  r.head<kNumPoseParameters>() = weights_.rotation * (pose - initial_pose_);
  r.tail<kTranslationSize>() =
      weights_.translation * (translation - initial_translation_);
  if (jacobians != nullptr) {
    SetPoseJacobian(weights_.rotation, 1.0, jacobians[0]);
    SetTranslationJacobian(weights_.translation, 1.0, jacobians[1]);
  }
  return true;
}

TemporalSmoothnessCost::TemporalSmoothnessCost(
    const PoseResidualWeights& weights)
    : weights_(weights) {}

bool TemporalSmoothnessCost::Evaluate(double const* const* parameters,
                                      double* residuals,
                                      double** jacobians) const {
  const Eigen::Map<const PoseVector> pose_previous(parameters[0]);
  const Eigen::Map<const Eigen::Vector3d> translation_previous(parameters[1]);
  const Eigen::Map<const PoseVector> pose_next(parameters[2]);
  const Eigen::Map<const Eigen::Vector3d> translation_next(parameters[3]);
  Eigen::Map<Eigen::Matrix<double, kPoseResidualSize, 1>> r(residuals);
  r.head<kNumPoseParameters>() =
      weights_.rotation * (pose_next - pose_previous);
  r.tail<kTranslationSize>() =
      weights_.translation * (translation_next - translation_previous);
  if (jacobians != nullptr) {
    SetPoseJacobian(weights_.rotation, -1.0, jacobians[0]);
    SetTranslationJacobian(weights_.translation, -1.0, jacobians[1]);
    SetPoseJacobian(weights_.rotation, 1.0, jacobians[2]);
    SetTranslationJacobian(weights_.translation, 1.0, jacobians[3]);
  }
  return true;
}

}  // namespace pina
