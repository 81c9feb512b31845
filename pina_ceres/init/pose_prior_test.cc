#include "pina_ceres/init/pose_prior.h"

#include <gtest/gtest.h>

#include "tests/test_util.h"

namespace pina {
namespace {

TEST(PosePriorCost, ZeroAtTheNaturalPoseAndHingesOnlyBeyondLimits) {
  const PosePriorCost cost(PosePriorWeights{0.1, 2.0});
  PoseVector pose = NaturalPose();
  pose.head<3>() = Eigen::Vector3d(1.0, -2.0, 0.5);  // Global: free.
  Eigen::VectorXd residuals(cost.num_residuals());
  const double* parameters[] = {pose.data()};
  ASSERT_TRUE(cost.Evaluate(parameters, residuals.data(), nullptr));
  EXPECT_LT(residuals.norm(), 1e-15);

  // Left knee bent sideways by 0.4 (limit 0.15) and 1.0 forward (allowed).
  pose[3 * 4 + 0] = 1.0;
  pose[3 * 4 + 2] = 0.4;
  ASSERT_TRUE(cost.Evaluate(parameters, residuals.data(), nullptr));
  const int offset = kNumBodyPoseParameters;
  for (int k = 0; k < kNumBodyPoseParameters; ++k) {
    const double expected = k + 3 == 3 * 4 + 2 ? 2.0 * (0.4 - 0.15) : 0.0;
    EXPECT_NEAR(residuals[offset + k], expected, 1e-12) << k;
  }
  EXPECT_NEAR(residuals[3 * 4 + 0 - 3], 0.1 * 1.0, 1e-12);
}

TEST(PosePriorCost, JacobianMatchesCentralDifferences) {
  const PosePriorCost cost(PosePriorWeights{0.05, 3.0});
  // Large random pose: many components beyond their limits (but not at them).
  PoseVector pose = RandomMatrix(kNumPoseParameters, 1, 1.5, 5);
  ExpectJacobiansMatchCentralDifferences(cost, {pose.data()}, 1e-6, 1e-7);
}

TEST(ShapePriorCost, JacobianMatchesCentralDifferences) {
  const ShapePriorCost cost(0.3);
  BetasVector betas = RandomMatrix(kFitBetas, 1, 1.0, 9);
  ExpectJacobiansMatchCentralDifferences(cost, {betas.data()}, 1e-6, 1e-8);
  Eigen::VectorXd residuals(kFitBetas);
  const double* parameters[] = {betas.data()};
  ASSERT_TRUE(cost.Evaluate(parameters, residuals.data(), nullptr));
  EXPECT_LT((residuals - 0.3 * betas).norm(), 1e-15);
}

TEST(JointHoldCost, PullsOnlyWeightedJointsTowardsTheReference) {
  std::array<double, kNumJoints> weights{};
  weights[19] = 0.7;  // Right elbow only.
  const JointHoldCost cost(weights);
  PoseVector reference = RandomMatrix(kNumPoseParameters, 1, 1.0, 3);
  PoseVector pose = RandomMatrix(kNumPoseParameters, 1, 1.0, 4);
  Eigen::VectorXd residuals(cost.num_residuals());
  const double* parameters[] = {reference.data(), pose.data()};
  ASSERT_TRUE(cost.Evaluate(parameters, residuals.data(), nullptr));
  for (int k = 0; k < kNumBodyPoseParameters; ++k) {
    const int index = 3 + k;
    const double expected =
        index / 3 == 19 ? 0.7 * (pose[index] - reference[index]) : 0.0;
    EXPECT_NEAR(residuals[k], expected, 1e-15) << k;
  }
  for (int j = 0; j < kNumJoints; ++j) weights[j] = 0.1 * j;
  const JointHoldCost graded(weights);
  ExpectJacobiansMatchCentralDifferences(
      graded, {reference.data(), pose.data()}, 1e-6, 1e-8);
}

}  // namespace
}  // namespace pina
