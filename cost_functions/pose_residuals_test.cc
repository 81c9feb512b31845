#include "cost_functions/pose_residuals.h"

#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include <memory>
#include <random>
#include <vector>

#include "tests/test_util.h"

namespace pina {
namespace {

PoseVector RandomPose(std::mt19937_64* random) {
  std::normal_distribution<double> normal(0.0, 0.3);
  PoseVector pose;
  for (int i = 0; i < kNumPoseParameters; ++i) pose[i] = normal(*random);
  return pose;
}

// The residuals are linear, so central differences are exact up to rounding:
// the tolerance can be tight.
TEST(InitialPoseCost, ResidualIsWeightedDifferenceAndJacobiansMatch) {
  std::mt19937_64 random(3);
  const PoseVector initial_pose = RandomPose(&random);
  const Eigen::Vector3d initial_translation(0.1, -0.2, 2.5);
  const PoseResidualWeights weights{2.0, 30.0};
  const InitialPoseCost cost(initial_pose, initial_translation, weights);

  PoseVector pose = RandomPose(&random);
  Eigen::Vector3d translation(0.12, -0.25, 2.4);
  std::vector<double*> parameters = {pose.data(), translation.data()};
  Eigen::Matrix<double, kPoseResidualSize, 1> residuals;
  ASSERT_TRUE(cost.Evaluate(parameters.data(), residuals.data(), nullptr));
  EXPECT_NEAR(residuals[7], 2.0 * (pose[7] - initial_pose[7]), 1e-15);
  EXPECT_NEAR(residuals[kNumPoseParameters + 2], 30.0 * (2.4 - 2.5), 1e-13);
  ExpectJacobiansMatchCentralDifferences(cost, parameters, 1e-6, 1e-9);

  // At the initial pose the residual vanishes.
  pose = initial_pose;
  translation = initial_translation;
  ASSERT_TRUE(cost.Evaluate(parameters.data(), residuals.data(), nullptr));
  EXPECT_EQ(residuals.norm(), 0.0);
}

TEST(TemporalSmoothnessCost, JacobiansMatchAndConstantMotionIsFree) {
  std::mt19937_64 random(4);
  const TemporalSmoothnessCost cost(PoseResidualWeights{1.5, 10.0});
  PoseVector pose_previous = RandomPose(&random);
  PoseVector pose_next = RandomPose(&random);
  Eigen::Vector3d translation_previous(0, 0, 2);
  Eigen::Vector3d translation_next(0.01, 0, 2.02);
  std::vector<double*> parameters = {pose_previous.data(),
                                     translation_previous.data(),
                                     pose_next.data(),
                                     translation_next.data()};
  ExpectJacobiansMatchCentralDifferences(cost, parameters, 1e-6, 1e-9);
  Eigen::Matrix<double, kPoseResidualSize, 1> residuals;
  ASSERT_TRUE(cost.Evaluate(parameters.data(), residuals.data(), nullptr));
  EXPECT_NEAR(residuals[kNumPoseParameters], 10.0 * 0.01, 1e-14);

  pose_next = pose_previous;
  translation_next = translation_previous;
  ASSERT_TRUE(cost.Evaluate(parameters.data(), residuals.data(), nullptr));
  EXPECT_EQ(residuals.norm(), 0.0);
}

// In a Problem, the smoothness term pulls a noisy middle frame towards its
// neighbours while the prior keeps it near its own estimate: the optimum is the
// weighted average.
TEST(PoseResiduals, SolveGivesTheWeightedAverage) {
  PoseVector poses[3] = {PoseVector::Constant(0.0),
                         PoseVector::Constant(0.3),
                         PoseVector::Constant(0.0)};
  Eigen::Vector3d translations[3] = {Eigen::Vector3d::Zero(),
                                     Eigen::Vector3d(0, 0, 0.3),
                                     Eigen::Vector3d::Zero()};
  ceres::Problem problem;
  for (int frame = 0; frame < 3; ++frame) {
    problem.AddParameterBlock(poses[frame].data(), kNumPoseParameters);
    problem.AddParameterBlock(translations[frame].data(), kTranslationSize);
  }
  problem.SetParameterBlockConstant(poses[0].data());
  problem.SetParameterBlockConstant(translations[0].data());
  problem.SetParameterBlockConstant(poses[2].data());
  problem.SetParameterBlockConstant(translations[2].data());
  problem.AddResidualBlock(
      new InitialPoseCost(
          poses[1], translations[1], PoseResidualWeights{1.0, 1.0}),
      nullptr,
      poses[1].data(),
      translations[1].data());
  for (int frame = 0; frame < 2; ++frame) {
    problem.AddResidualBlock(
        new TemporalSmoothnessCost(PoseResidualWeights{1.0, 1.0}),
        nullptr,
        poses[frame].data(),
        translations[frame].data(),
        poses[frame + 1].data(),
        translations[frame + 1].data());
  }
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  // A linear problem: with a huge trust region LM takes the exact Gauss-Newton
  // step.
  options.initial_trust_region_radius = 1e16;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  // Minimises (p - 0.3)^2 + 2 p^2: p = 0.1.
  EXPECT_NEAR(poses[1][10], 0.1, 1e-9) << summary.BriefReport();
  EXPECT_NEAR(translations[1].z(), 0.1, 1e-9);
}

}  // namespace
}  // namespace pina
