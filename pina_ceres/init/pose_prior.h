// The pose and shape priors of pose initialisation (no learned or licensed
// prior such as SMPLify's GMM):
//   * joint limits: every axis-angle component of the 23 body joints has a
//     range [lower, upper] (radians, kJointLimits in pose_prior.cc; hinge-like
//     knees and elbows get tight off-axis ranges) and a soft hinge penalty
//     w_limit * max(0, value - upper, lower - value) per component;
//   * a natural-pose pull: w_natural * (value - natural) per component, towards
//     NaturalPose() (zero pose with the arms lowered 60 degrees), which keeps
//     joints the depth cannot see (hands, feet, head roll) in place;
//   * a shape prior: w_shape * beta per coefficient (betas are in units of one
//     standard deviation).
//   * an occluded-joint hold: w_j * (value - reference) per component of
//     joint j, towards a reference pose (the previous frame, the mean of the
//     temporal neighbours, or the neighbouring frame itself in the joint
//     pass), w_j large only for joints the camera cannot see, so a hidden arm
//     follows the sequence instead of drifting into the torso's points or
//     snapping to the natural pose.
//   * an upright pull for a body whose legs the camera does not see (a close
//     camera framing the upper body): the unseen legs stay at the prior,
//     standing, so the pelvis does not tilt for free (UprightCost).
// The global orientation (joint 0) is otherwise free. Analytic Jacobians.
#ifndef PINA_CERES_INIT_POSE_PRIOR_H_
#define PINA_CERES_INIT_POSE_PRIOR_H_

#include <ceres/sized_cost_function.h>

#include <Eigen/Core>
#include <array>

#include "pina_ceres/body/skeleton.h"
#include "pina_ceres/init/body_fit_model.h"

namespace pina {

struct JointLimit {
  std::array<double, 3> lower;
  std::array<double, 3> upper;
};
// Per joint (SMPL order); joint 0 is unlimited.
const std::array<JointLimit, kNumJoints>& JointLimits();

// Zero pose with both arms lowered 60 degrees from the T-pose.
PoseVector NaturalPose();

struct PosePriorWeights {
  double natural = 0.05;  // Per radian away from NaturalPose().
  double limit = 3.0;     // Per radian beyond a limit.
};

// Residuals: [natural pull (69); limit hinges (69)] over joints 1..23.
// Parameter block: pose (72).
class PosePriorCost
    : public ceres::SizedCostFunction<2 * kNumBodyPoseParameters,
                                      kNumPoseParameters> {
 public:
  explicit PosePriorCost(const PosePriorWeights& weights);

  bool Evaluate(double const* const* parameters,
                double* residuals,
                double** jacobians) const override;

 private:
  PosePriorWeights weights_;
  PoseVector natural_;
};

// r = weight * betas. Parameter block: betas (kFitBetas).
class ShapePriorCost : public ceres::SizedCostFunction<kFitBetas, kFitBetas> {
 public:
  explicit ShapePriorCost(double weight) : weight_(weight) {}

  bool Evaluate(double const* const* parameters,
                double* residuals,
                double** jacobians) const override;

 private:
  double weight_;
};

// r = weights[j] * (pose - reference) per component of joints 1..23
// (weights[0] unused). Parameter blocks: reference pose (72), pose (72).
class JointHoldCost : public ceres::SizedCostFunction<kNumBodyPoseParameters,
                                                      kNumPoseParameters,
                                                      kNumPoseParameters> {
 public:
  explicit JointHoldCost(const std::array<double, kNumJoints>& weights)
      : weights_(weights) {}

  bool Evaluate(double const* const* parameters,
                double* residuals,
                double** jacobians) const override;

 private:
  std::array<double, kNumJoints> weights_;
};

// r = weight * (R(root) * body_up - world_up): the body's up axis (its rest
// pose's vertical, +y for SMPL) turned by the global orientation, against the
// world's up direction (unit). Zero for any turn about the vertical, so it
// pulls only the tilt. Parameter block: pose (72; only the root is used).
class UprightCost : public ceres::SizedCostFunction<3, kNumPoseParameters> {
 public:
  UprightCost(double weight,
              const Eigen::Vector3d& body_up,
              const Eigen::Vector3d& world_up)
      : weight_(weight), body_up_(body_up), world_up_(world_up) {}

  bool Evaluate(double const* const* parameters,
                double* residuals,
                double** jacobians) const override;

 private:
  double weight_;
  Eigen::Vector3d body_up_;
  Eigen::Vector3d world_up_;
};

}  // namespace pina

#endif  // PINA_CERES_INIT_POSE_PRIOR_H_
