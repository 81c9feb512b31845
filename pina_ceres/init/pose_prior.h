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
// The global orientation (joint 0) is free. Analytic Jacobians (diagonal).
#ifndef PINA_CERES_INIT_POSE_PRIOR_H_
#define PINA_CERES_INIT_POSE_PRIOR_H_

#include <ceres/sized_cost_function.h>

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

}  // namespace pina

#endif  // PINA_CERES_INIT_POSE_PRIOR_H_
