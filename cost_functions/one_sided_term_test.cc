// OneSidedTerm on a toy term with known derivatives: residuals are the
// inner's negative parts, and the Jacobian rows (Ceres path) and the gradient
// of a loss over it (training path, fused weight function) match central
// differences, with zero rows where the inner residual is positive.
#include "cost_functions/one_sided_term.h"

#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include <memory>
#include <vector>

#include "cost_functions/residual_term_cost_function.h"
#include "pina_ceres/fit/term_objective.h"
#include "tests/test_util.h"
#include "tests/toy_residual_term.h"

namespace pina {
namespace {

// Samples of the toy term whose residuals have both signs at the parameters
// below.
std::unique_ptr<ToyResidualTerm> MakeToyTerm() {
  std::vector<double> x, y;
  for (int s = 0; s < 30; ++s) {
    x.push_back(0.07 * s - 1.0);
    y.push_back(1.5 * std::exp(-0.7 * x.back()) + 0.3 * std::sin(4.0 * s));
  }
  return std::make_unique<ToyResidualTerm>(x, y);
}

struct Fixture {
  Fixture()
      : inner(MakeToyTerm()), term(std::make_unique<ToyResidualTerm>(*inner)) {}
  std::unique_ptr<ToyResidualTerm> inner;
  OneSidedTerm term;
  double curve[2] = {1.2, -0.4};
  double offset[1] = {0.1};
  std::vector<double*> blocks() { return {curve, offset}; }
};

// Raw residuals of the inner term, and the samples whose first residual is
// clearly negative / clearly positive (away from the kink for differences).
std::vector<double> InnerResiduals(Fixture* f) {
  const int n = f->inner->num_samples();
  std::vector<double> r(2 * n);
  const std::vector<double*> blocks = f->blocks();
  EXPECT_TRUE(
      f->inner->Evaluate(blocks.data(), 0, n, r.data(), nullptr, nullptr));
  return r;
}

TEST(OneSidedTerm, ResidualsAreTheNegativeParts) {
  Fixture f;
  const std::vector<double> raw = InnerResiduals(&f);
  const int n = f.term.num_samples();
  std::vector<double> r(2 * n);
  const std::vector<double*> blocks = f.blocks();
  ASSERT_TRUE(f.term.Evaluate(blocks.data(), 0, n, r.data(), nullptr, nullptr));
  int negative = 0, positive = 0;
  for (int i = 0; i < 2 * n; ++i) {
    EXPECT_EQ(r[i], std::min(raw[i], 0.0)) << i;
    negative += raw[i] < 0.0 ? 1 : 0;
    positive += raw[i] > 0.0 ? 1 : 0;
  }
  // Both sides are exercised.
  EXPECT_GT(negative, 5);
  EXPECT_GT(positive, 5);
}

TEST(OneSidedTerm, JacobianRowsMatchCentralDifferences) {
  Fixture f;
  const std::vector<double> raw = InnerResiduals(&f);
  int checked_active = 0, checked_inactive = 0;
  for (int s = 0; s < f.term.num_samples(); ++s) {
    // Away from the kink at 0 for both residuals of the sample.
    if (std::abs(raw[2 * s]) < 0.05 || std::abs(raw[2 * s + 1]) < 0.05) {
      continue;
    }
    const ResidualTermCostFunction cost(&f.term, s);
    ExpectJacobiansMatchCentralDifferences(cost, f.blocks(), 1e-6, 1e-7);
    // The batched rows of the Ceres path: zero for the inactive residual.
    std::vector<double> jacobian_curve(4, 1.0), jacobian_offset(2, 1.0);
    double* jacobians[] = {jacobian_curve.data(), jacobian_offset.data()};
    double residuals[2];
    const std::vector<double*> blocks = f.blocks();
    ASSERT_TRUE(f.term.EvaluateJacobians(
        blocks.data(), s, s + 1, residuals, jacobians));
    for (int k = 0; k < 2; ++k) {
      if (raw[2 * s + k] > 0.0) {
        ++checked_inactive;
        EXPECT_EQ(residuals[k], 0.0);
        EXPECT_EQ(jacobian_curve[2 * k], 0.0);
        EXPECT_EQ(jacobian_curve[2 * k + 1], 0.0);
        EXPECT_EQ(jacobian_offset[k], 0.0);
      } else {
        ++checked_active;
        EXPECT_EQ(residuals[k], raw[2 * s + k]);
      }
    }
  }
  EXPECT_GT(checked_active, 3);
  EXPECT_GT(checked_inactive, 3);
}

// The training path: a loss over the clamped residuals, its gradient through
// the fused weight function against central differences of the cost.
TEST(OneSidedTerm, ObjectiveGradientMatchesCentralDifferences) {
  Fixture f;
  const ceres::SoftLOneLoss loss(0.2);
  TermObjective objective({2, 1});
  objective.AddTerm("one_sided", &f.term, {0, 1}, &loss);
  Eigen::VectorXd x(3);
  x << f.curve[0], f.curve[1], f.offset[0];
  Eigen::VectorXd gradient(3);
  double cost = 0.0;
  ASSERT_TRUE(objective.Evaluate(x.data(), &cost, gradient.data()));
  EXPECT_GT(cost, 0.0);
  const Eigen::MatrixXd numeric = NumericJacobian(
      [&](const Eigen::VectorXd& at) {
        double value = 0.0;
        EXPECT_TRUE(objective.Evaluate(at.data(), &value, nullptr));
        return Eigen::VectorXd::Constant(1, value);
      },
      x,
      1e-7);
  EXPECT_LT(RelativeError(gradient.transpose(), numeric), 1e-6);
  EXPECT_GT(gradient.norm(), 1e-3);

  // Given VJP weights (the Evaluate path) reach only the active residuals.
  const int n = f.term.num_samples();
  const std::vector<double> raw = InnerResiduals(&f);
  std::vector<double> ones(2 * n, 1.0), masked(2 * n), r(2 * n);
  for (int i = 0; i < 2 * n; ++i) masked[i] = raw[i] < 0.0 ? 1.0 : 0.0;
  double g_term[3] = {0, 0, 0}, g_inner[3] = {0, 0, 0};
  double* term_gradients[] = {g_term, g_term + 2};
  double* inner_gradients[] = {g_inner, g_inner + 2};
  const std::vector<double*> blocks = f.blocks();
  ASSERT_TRUE(f.term.Evaluate(
      blocks.data(), 0, n, r.data(), ones.data(), term_gradients));
  ASSERT_TRUE(f.inner->Evaluate(
      blocks.data(), 0, n, r.data(), masked.data(), inner_gradients));
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(g_term[i], g_inner[i], 1e-12);
}

}  // namespace
}  // namespace pina
