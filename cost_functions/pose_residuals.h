// Residuals on the per-frame pose blocks of a PINA fit: staying near the
// initial pose estimate and temporal smoothness between consecutive frames.
// Both are linear in the parameters; analytic Jacobians (constant, scaled
// identities).
//
// Parameter blocks of a frame (shared by every PINA cost function):
//   pose         72 values, SMPL axis-angle per joint (kNumPoseParameters)
//   translation   3 values, metres (root translation)
#ifndef PINA_CERES_COST_FUNCTIONS_POSE_RESIDUALS_H_
#define PINA_CERES_COST_FUNCTIONS_POSE_RESIDUALS_H_

#include <ceres/sized_cost_function.h>

#include <Eigen/Core>

#include "pina_ceres/body/skeleton.h"

namespace pina {

inline constexpr int kTranslationSize = 3;
inline constexpr int kPoseResidualSize = kNumPoseParameters + kTranslationSize;

// Weights of the pose residuals: radians of joint rotation and metres of
// translation are different units, so each gets its own scale (a residual of 1
// = one "sigma").
struct PoseResidualWeights {
  double rotation = 1.0;     // Per radian of axis-angle difference.
  double translation = 1.0;  // Per metre.
};

// r = [w_r (pose - pose_init); w_t (translation - translation_init)].
// Parameter blocks: pose (72), translation (3).
class InitialPoseCost : public ceres::SizedCostFunction<kPoseResidualSize,
                                                        kNumPoseParameters,
                                                        kTranslationSize> {
 public:
  InitialPoseCost(const PoseVector& initial_pose,
                  const Eigen::Vector3d& initial_translation,
                  const PoseResidualWeights& weights);

  bool Evaluate(double const* const* parameters,
                double* residuals,
                double** jacobians) const override;

 private:
  PoseVector initial_pose_;
  Eigen::Vector3d initial_translation_;
  PoseResidualWeights weights_;
};

// r = [w_r (pose_next - pose_previous); w_t (translation_next -
// translation_previous)]. The axis-angle difference is a first-order stand-in
// for the relative rotation, good for the small motions between consecutive
// frames. Parameter blocks: pose_previous (72), translation_previous (3),
// pose_next (72), translation_next (3).
class TemporalSmoothnessCost
    : public ceres::SizedCostFunction<kPoseResidualSize,
                                      kNumPoseParameters,
                                      kTranslationSize,
                                      kNumPoseParameters,
                                      kTranslationSize> {
 public:
  explicit TemporalSmoothnessCost(const PoseResidualWeights& weights);

  bool Evaluate(double const* const* parameters,
                double* residuals,
                double** jacobians) const override;

 private:
  PoseResidualWeights weights_;
};

}  // namespace pina

#endif  // PINA_CERES_COST_FUNCTIONS_POSE_RESIDUALS_H_
