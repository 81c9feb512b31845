#include "pina_ceres/init/pose_prior.h"

#include <Eigen/Core>
#include <cmath>
#include <limits>

namespace pina {
namespace {

constexpr double kFree = 1e3;  // "No limit".

JointLimit Symmetric(double x, double y, double z) {
  return JointLimit{{-x, -y, -z}, {x, y, z}};
}

}  // namespace

const std::array<JointLimit, kNumJoints>& JointLimits() {
  // Signs follow the SMPL frame (y up, z forward, left = +x): hip flexion
  // (thigh forward) is negative x, knee flexion positive x, left-leg abduction
  // positive z. Ranges are generous: they stop implausible solutions (a knee
  // bent sideways, a spine folded backwards), not ordinary motion.
  static const std::array<JointLimit, kNumJoints> limits = {
      Symmetric(kFree, kFree, kFree),                       // 0 pelvis (global)
      JointLimit{{-2.2, -0.9, -0.6}, {0.6, 0.9, 1.3}},      // 1 left hip
      JointLimit{{-2.2, -0.9, -1.3}, {0.6, 0.9, 0.6}},      // 2 right hip
      JointLimit{{-0.5, -0.6, -0.5}, {1.0, 0.6, 0.5}},      // 3 spine1
      JointLimit{{-0.1, -0.15, -0.15}, {2.6, 0.15, 0.15}},  // 4 left knee
      JointLimit{{-0.1, -0.15, -0.15}, {2.6, 0.15, 0.15}},  // 5 right knee
      JointLimit{{-0.5, -0.6, -0.5}, {1.0, 0.6, 0.5}},      // 6 spine2
      Symmetric(0.9, 0.5, 0.4),                             // 7 left ankle
      Symmetric(0.9, 0.5, 0.4),                             // 8 right ankle
      JointLimit{{-0.5, -0.6, -0.5}, {1.0, 0.6, 0.5}},      // 9 spine3
      Symmetric(0.3, 0.3, 0.3),                             // 10 left foot
      Symmetric(0.3, 0.3, 0.3),                             // 11 right foot
      JointLimit{{-0.6, -0.9, -0.5}, {0.8, 0.9, 0.5}},      // 12 neck
      Symmetric(0.4, 0.4, 0.4),                             // 13 left collar
      Symmetric(0.4, 0.4, 0.4),                             // 14 right collar
      JointLimit{{-0.5, -0.8, -0.4}, {0.6, 0.8, 0.4}},      // 15 head
      Symmetric(2.2, 2.2, 2.2),                             // 16 left shoulder
      Symmetric(2.2, 2.2, 2.2),                             // 17 right shoulder
      Symmetric(0.3, 2.6, 0.3),                             // 18 left elbow
      Symmetric(0.3, 2.6, 0.3),                             // 19 right elbow
      Symmetric(1.2, 1.2, 1.2),                             // 20 left wrist
      Symmetric(1.2, 1.2, 1.2),                             // 21 right wrist
      Symmetric(0.5, 0.5, 0.5),                             // 22 left hand
      Symmetric(0.5, 0.5, 0.5),                             // 23 right hand
  };
  return limits;
}

PoseVector NaturalPose() {
  PoseVector pose = PoseVector::Zero();
  const double down = 60.0 * M_PI / 180.0;
  pose[3 * 16 + 2] = -down;  // Left arm (+x) lowered: rotation about -z.
  pose[3 * 17 + 2] = down;
  return pose;
}

PosePriorCost::PosePriorCost(const PosePriorWeights& weights)
    : weights_(weights), natural_(NaturalPose()) {}

bool PosePriorCost::Evaluate(double const* const* parameters,
                             double* residuals,
                             double** jacobians) const {
  const double* pose = parameters[0];
  const std::array<JointLimit, kNumJoints>& limits = JointLimits();
  double* jacobian = jacobians != nullptr ? jacobians[0] : nullptr;
  if (jacobian != nullptr) {
    Eigen::Map<Eigen::Matrix<double,
                             2 * kNumBodyPoseParameters,
                             kNumPoseParameters,
                             Eigen::RowMajor>>(jacobian)
        .setZero();
  }
  for (int k = 0; k < kNumBodyPoseParameters; ++k) {
    const int index = 3 + k;
    const JointLimit& limit = limits[index / 3];
    const double value = pose[index];
    residuals[k] = weights_.natural * (value - natural_[index]);
    double hinge = 0, slope = 0;
    if (value > limit.upper[index % 3]) {
      hinge = value - limit.upper[index % 3];
      slope = 1;
    } else if (value < limit.lower[index % 3]) {
      hinge = limit.lower[index % 3] - value;
      slope = -1;
    }
    residuals[kNumBodyPoseParameters + k] = weights_.limit * hinge;
    if (jacobian != nullptr) {
      jacobian[k * kNumPoseParameters + index] = weights_.natural;
      jacobian[(kNumBodyPoseParameters + k) * kNumPoseParameters + index] =
          weights_.limit * slope;
    }
  }
  return true;
}

bool ShapePriorCost::Evaluate(double const* const* parameters,
                              double* residuals,
                              double** jacobians) const {
  for (int b = 0; b < kFitBetas; ++b) residuals[b] = weight_ * parameters[0][b];
  if (jacobians != nullptr && jacobians[0] != nullptr) {
    Eigen::Map<Eigen::Matrix<double, kFitBetas, kFitBetas, Eigen::RowMajor>>
        jacobian(jacobians[0]);
    jacobian =
        weight_ * Eigen::Matrix<double, kFitBetas, kFitBetas>::Identity();
  }
  return true;
}

bool JointHoldCost::Evaluate(double const* const* parameters,
                             double* residuals,
                             double** jacobians) const {
  const double* reference = parameters[0];
  const double* pose = parameters[1];
  for (int k = 0; k < kNumBodyPoseParameters; ++k) {
    const int index = 3 + k;
    residuals[k] = weights_[index / 3] * (pose[index] - reference[index]);
  }
  if (jacobians == nullptr) return true;
  for (int block = 0; block < 2; ++block) {
    if (jacobians[block] == nullptr) continue;
    Eigen::Map<Eigen::Matrix<double,
                             kNumBodyPoseParameters,
                             kNumPoseParameters,
                             Eigen::RowMajor>>
        jacobian(jacobians[block]);
    jacobian.setZero();
    const double sign = block == 0 ? -1.0 : 1.0;
    for (int k = 0; k < kNumBodyPoseParameters; ++k) {
      jacobian(k, 3 + k) = sign * weights_[(3 + k) / 3];
    }
  }
  return true;
}

namespace {

// [v]_x: the matrix of the cross product v x .
Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d skew;
  skew << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return skew;
}

}  // namespace

bool UprightCost::Evaluate(double const* const* parameters,
                           double* residuals,
                           double** jacobians) const {
  const Eigen::Map<const Eigen::Vector3d> root(parameters[0]);
  const Eigen::Matrix3d rotation = AxisAngleToRotation(root.data());
  const Eigen::Vector3d turned = rotation * body_up_;
  Eigen::Map<Eigen::Vector3d> residual(residuals);
  residual = weight_ * (turned - world_up_);
  if (jacobians == nullptr || jacobians[0] == nullptr) return true;
  Eigen::Map<Eigen::Matrix<double, 3, kNumPoseParameters, Eigen::RowMajor>>
      jacobian(jacobians[0]);
  jacobian.setZero();
  // d(R(w) a)/dw = -R [a]_x J_r(w), J_r the right Jacobian of SO(3).
  const double angle = root.norm();
  Eigen::Matrix3d right_jacobian = Eigen::Matrix3d::Identity();
  const Eigen::Matrix3d hat = Skew(root);
  if (angle > 1e-8) {
    right_jacobian +=
        -(1 - std::cos(angle)) / (angle * angle) * hat +
        (angle - std::sin(angle)) / (angle * angle * angle) * hat * hat;
  } else {
    right_jacobian += -0.5 * hat;
  }
  jacobian.leftCols<3>() =
      -weight_ * rotation * Skew(body_up_) * right_jacobian;
  return true;
}

}  // namespace pina
