#include "cost_functions/residual_term_cost_function.h"

#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include <memory>
#include <vector>

#include "tests/test_util.h"
#include "tests/toy_residual_term.h"

namespace pina {
namespace {

ToyResidualTerm MakeToyTerm() {
  std::vector<double> x, y;
  for (int s = 0; s < 40; ++s) {
    x.push_back(0.05 * s - 1.0);
    y.push_back(1.5 * std::exp(-0.7 * x.back()) + 0.3);
  }
  return ToyResidualTerm(x, y);
}

TEST(ResidualTermCostFunction, JacobianRowsFromVjpsMatchCentralDifferences) {
  const ToyResidualTerm term = MakeToyTerm();
  double curve[2] = {1.2, -0.4};
  double offset[1] = {0.1};
  for (int sample : {0, 17, 39}) {
    const ResidualTermCostFunction cost(&term, sample);
    ExpectJacobiansMatchCentralDifferences(cost, {curve, offset}, 1e-6, 1e-8);
  }
}

// A Problem with the cache as evaluation callback gives the same cost, gradient
// and Jacobian as one without, and skips the Jacobian of a constant block.
TEST(ResidualTermCache, BatchedEvaluationEqualsPerBlockEvaluation) {
  const ToyResidualTerm term = MakeToyTerm();
  double curve[2] = {1.2, -0.4};
  double offset[1] = {0.1};

  ceres::Problem plain;
  ResidualTermCache cache;
  ceres::Problem::Options options;
  options.evaluation_callback = &cache;
  ceres::Problem cached(options);
  const int index = cache.AddTerm(&term, {curve, offset});
  for (int s = 0; s < term.num_samples(); ++s) {
    plain.AddResidualBlock(new ResidualTermCostFunction(&term, s),
                           new ceres::HuberLoss(0.1),
                           curve,
                           offset);
    cached.AddResidualBlock(
        new ResidualTermCostFunction(&term, s, &cache, index),
        new ceres::HuberLoss(0.1),
        curve,
        offset);
  }
  cache.SetProblem(&cached);

  double plain_cost = 0, cached_cost = 0;
  std::vector<double> plain_gradient, cached_gradient;
  ceres::CRSMatrix plain_jacobian, cached_jacobian;
  plain.Evaluate(ceres::Problem::EvaluateOptions(),
                 &plain_cost,
                 nullptr,
                 &plain_gradient,
                 &plain_jacobian);
  cached.Evaluate(ceres::Problem::EvaluateOptions(),
                  &cached_cost,
                  nullptr,
                  &cached_gradient,
                  &cached_jacobian);
  EXPECT_GT(plain_cost, 0.0);
  EXPECT_EQ(plain_cost, cached_cost);
  ASSERT_EQ(plain_gradient.size(), 3u);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(plain_gradient[i], cached_gradient[i]);
  EXPECT_EQ(plain_jacobian.values, cached_jacobian.values);

  cached.SetParameterBlockConstant(offset);
  cache.PrepareForEvaluation(/*evaluate_jacobians=*/true,
                             /*new_evaluation_point=*/true);
  EXPECT_NE(cache.jacobian(index, 3, 0), nullptr);
  EXPECT_EQ(cache.jacobian(index, 3, 1), nullptr);
}

// Solving with the cache follows the same path as solving without it.
TEST(ResidualTermCache, SolveMatchesTheUncachedSolve) {
  const ToyResidualTerm term = MakeToyTerm();
  double curve[2] = {1.0, 0.0};
  double offset[1] = {0.0};
  ResidualTermCache cache;
  ceres::Problem::Options options;
  options.evaluation_callback = &cache;
  ceres::Problem problem(options);
  const int index = cache.AddTerm(&term, {curve, offset});
  for (int s = 0; s < term.num_samples(); ++s) {
    problem.AddResidualBlock(
        new ResidualTermCostFunction(&term, s, &cache, index),
        nullptr,
        curve,
        offset);
  }
  cache.SetProblem(&problem);
  ceres::Solver::Options solver_options;
  solver_options.function_tolerance = 1e-14;
  solver_options.gradient_tolerance = 1e-14;
  solver_options.parameter_tolerance = 1e-14;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);
  // r1 pulls a little away from the data's (1.5, -0.7, 0.3): compare with the
  // plain (uncached) solution instead of the data.
  double plain_curve[2] = {1.0, 0.0};
  double plain_offset[1] = {0.0};
  ceres::Problem plain;
  for (int s = 0; s < term.num_samples(); ++s) {
    plain.AddResidualBlock(new ResidualTermCostFunction(&term, s),
                           nullptr,
                           plain_curve,
                           plain_offset);
  }
  ceres::Solver::Summary plain_summary;
  ceres::Solve(solver_options, &plain, &plain_summary);
  EXPECT_NEAR(curve[0], plain_curve[0], 1e-8) << summary.FullReport();
  EXPECT_NEAR(curve[1], plain_curve[1], 1e-8);
  EXPECT_NEAR(offset[0], plain_offset[0], 1e-8);
  EXPECT_LT(summary.final_cost, 0.1 * summary.initial_cost);
  EXPECT_EQ(summary.iterations.size(), plain_summary.iterations.size());
}

}  // namespace
}  // namespace pina
