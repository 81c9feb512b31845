#include "pina_ceres/fit/term_objective.h"

#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include <vector>

#include "cost_functions/residual_term_cost_function.h"
#include "tests/toy_residual_term.h"

namespace pina {
namespace {

ToyResidualTerm MakeToyTerm(double scale) {
  std::vector<double> x, y;
  for (int s = 0; s < 30; ++s) {
    x.push_back(0.07 * s - 1.0);
    y.push_back(scale * std::exp(-0.5 * x.back()) +
                0.2 * std::sin(7.0 * x.back()));
  }
  return ToyResidualTerm(x, y);
}

// The training path and a ceres::Problem with the same terms and losses must
// agree.
TEST(TermObjective, CostAndGradientEqualCeresProblem) {
  const ToyResidualTerm first = MakeToyTerm(1.5);
  const ToyResidualTerm second = MakeToyTerm(0.8);
  // Blocks: 0 = shared curve (2), 1 = offset of the first term, 2 = of the
  // second.
  TermObjective objective({2, 1, 1});
  const ceres::SoftLOneLoss soft_l1(0.05);
  const ceres::ScaledLoss scaled(
      new ceres::CauchyLoss(0.2), 3.0, ceres::TAKE_OWNERSHIP);
  objective.AddTerm("first", &first, {0, 1}, &soft_l1);
  objective.AddTerm("second", &second, {0, 2}, &scaled);
  ASSERT_EQ(objective.NumParameters(), 4);

  std::vector<double> x = {1.1, -0.3, 0.05, -0.1};
  double cost = 0;
  std::vector<double> gradient(4);
  ASSERT_TRUE(objective.Evaluate(x.data(), &cost, gradient.data()));

  ceres::Problem::Options options;
  options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(options);
  for (int s = 0; s < first.num_samples(); ++s) {
    problem.AddResidualBlock(new ResidualTermCostFunction(&first, s),
                             const_cast<ceres::SoftLOneLoss*>(&soft_l1),
                             &x[0],
                             &x[2]);
    problem.AddResidualBlock(new ResidualTermCostFunction(&second, s),
                             const_cast<ceres::ScaledLoss*>(&scaled),
                             &x[0],
                             &x[3]);
  }
  double problem_cost = 0;
  std::vector<double> problem_gradient;
  ceres::Problem::EvaluateOptions evaluate_options;
  evaluate_options.parameter_blocks = {
      &x[0], &x[2], &x[3]};  // The objective's order.
  problem.Evaluate(
      evaluate_options, &problem_cost, nullptr, &problem_gradient, nullptr);
  EXPECT_NEAR(cost, problem_cost, 1e-9 * problem_cost);
  ASSERT_EQ(problem_gradient.size(), 4u);
  const double gradient_norm =
      Eigen::Map<Eigen::Vector4d>(problem_gradient.data()).norm();
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(gradient[i], problem_gradient[i], 1e-9 * gradient_norm) << i;
  }

  const auto costs = objective.TermCosts(x.data());
  ASSERT_EQ(costs.size(), 2u);
  EXPECT_EQ(costs[0].first, "first");
  EXPECT_NEAR(costs[0].second + costs[1].second, cost, 1e-12 * cost);
}

TEST(TermObjective, LbfgsMinimisesTheSum) {
  const ToyResidualTerm term = MakeToyTerm(1.5);
  TermObjective* objective = new TermObjective({2, 1});
  objective->AddTerm("toy", &term, {0, 1});
  std::vector<double> x = {1.0, 0.0, 0.0};
  double initial_cost = 0;
  objective->Evaluate(x.data(), &initial_cost, nullptr);
  ceres::GradientProblem problem(objective);  // Takes ownership.
  ceres::GradientProblemSolver::Options options;
  options.max_num_iterations = 200;
  ceres::GradientProblemSolver::Summary summary;
  ceres::Solve(options, problem, x.data(), &summary);
  EXPECT_LT(summary.final_cost, 0.05 * initial_cost) << summary.FullReport();
  EXPECT_LT(summary.final_cost, summary.initial_cost);
}

}  // namespace
}  // namespace pina
