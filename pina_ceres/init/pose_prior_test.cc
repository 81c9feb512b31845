#include "pina_ceres/init/pose_prior.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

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

TEST(UprightCost, PullsOnlyTheTiltAndMatchesNumericDerivatives) {
  const Eigen::Vector3d world_up = Eigen::Vector3d(0.1, -1.0, 0.2).normalized();
  // The rest body's up (+y) turned onto world_up: any extra turn about
  // world_up costs nothing, a tilt does.
  const Eigen::Quaterniond onto =
      Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitY(), world_up);
  const UprightCost cost(0.5, Eigen::Vector3d::UnitY(), world_up);
  PoseVector pose = NaturalPose();
  Eigen::Vector3d residuals;
  const double* parameters[] = {pose.data()};
  for (const double yaw : {0.0, 1.0, 2.5}) {
    const Eigen::AngleAxisd root(Eigen::AngleAxisd(yaw, world_up) *
                                 onto.toRotationMatrix());
    pose.head<3>() = root.angle() * root.axis();
    ASSERT_TRUE(cost.Evaluate(parameters, residuals.data(), nullptr));
    EXPECT_LT(residuals.norm(), 1e-12) << yaw;
  }
  const Eigen::Vector3d across = world_up.cross(Eigen::Vector3d::UnitX());
  const Eigen::AngleAxisd tilted(Eigen::AngleAxisd(0.2, across.normalized()) *
                                 onto.toRotationMatrix());
  pose.head<3>() = tilted.angle() * tilted.axis();
  ASSERT_TRUE(cost.Evaluate(parameters, residuals.data(), nullptr));
  EXPECT_NEAR(residuals.norm(), 0.5 * 2 * std::sin(0.1), 1e-9);

  // Analytic against central differences, away from and at the identity.
  for (const Eigen::Vector3d& root : {Eigen::Vector3d(0.3, -1.2, 0.7),
                                      Eigen::Vector3d(0, 0, 0),
                                      Eigen::Vector3d(1e-9, 0, 0),
                                      Eigen::Vector3d(2.9, 0.4, -0.1)}) {
    pose.head<3>() = root;
    pose.tail<kNumBodyPoseParameters>().setConstant(0.1);
    ExpectJacobiansMatchCentralDifferences(cost, {pose.data()}, 1e-6, 1e-6);
  }
}

}  // namespace
}  // namespace pina
