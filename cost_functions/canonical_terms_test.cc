#include "cost_functions/canonical_terms.h"

#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "cost_functions/residual_term_cost_function.h"
#include "tests/test_util.h"

namespace pina {
namespace {

// Small networks keep central differences over every weight cheap. beta = 5
// keeps the curvature low enough for a strict tolerance (with beta = 100 a step
// small enough for the softplus kinks is too small for rounding).
ShapeNetworkOptions SmallShapeOptions() {
  ShapeNetworkOptions options;
  options.hidden_widths = {8, 8};
  options.skip_layers = {};
  options.num_frequencies = 1;
  options.softplus_beta = 5.0;
  return options;
}

Eigen::Matrix3Xd RandomPoints(int count, uint64_t seed) {
  std::mt19937_64 random(seed);
  std::uniform_real_distribution<double> uniform(-0.6, 0.6);
  Eigen::Matrix3Xd points(3, count);
  for (int i = 0; i < points.size(); ++i) points.data()[i] = uniform(random);
  return points;
}

std::vector<double> RandomParameters(int size, uint64_t seed) {
  std::mt19937_64 random(seed);
  std::normal_distribution<double> normal(0.0, 0.5);
  std::vector<double> parameters(size);
  for (double& p : parameters) p = normal(random);
  return parameters;
}

Eigen::VectorXd RandomBodyPose(uint64_t seed) {
  std::mt19937_64 random(seed);
  std::normal_distribution<double> normal(0.0, 0.3);
  Eigen::VectorXd pose(kBodyPoseDim);
  for (int i = 0; i < kBodyPoseDim; ++i) pose[i] = normal(random);
  return pose;
}

void ExpectSampleJacobiansMatch(const ResidualTerm& term,
                                std::vector<double>* parameters) {
  for (int sample : {0, term.num_samples() - 1}) {
    const ResidualTermCostFunction cost(&term, sample);
    ExpectJacobiansMatchCentralDifferences(
        cost, {parameters->data()}, 1e-6, 1e-6);
  }
}

TEST(CanonicalSdfTerm, JacobianMatchesCentralDifferences) {
  const ShapeNetwork network(SmallShapeOptions());
  std::vector<double> parameters =
      RandomParameters(network.num_parameters(), 1);
  const Eigen::Matrix3Xd points = RandomPoints(5, 2);
  const Eigen::VectorXd targets =
      points.colwise().norm().transpose().array() - 0.4;
  const CanonicalSdfTerm term(
      &network, points, targets, RandomBodyPose(3), 2.0);
  ExpectSampleJacobiansMatch(term, &parameters);
}

TEST(EikonalTerm, JacobianMatchesCentralDifferences) {
  const ShapeNetwork network(SmallShapeOptions());
  std::vector<double> parameters =
      RandomParameters(network.num_parameters(), 4);
  const EikonalTerm term(&network, RandomPoints(5, 5), RandomBodyPose(6), 0.5);
  ExpectSampleJacobiansMatch(term, &parameters);
}

SkinningNetworkOptions SmallSkinningOptions() {
  SkinningNetworkOptions options;
  options.hidden_widths = {8, 8};
  options.softplus_beta = 5.0;
  options.logit_scale = 2.0;
  return options;
}

TEST(SkinningWeightTerm, JacobianMatchesCentralDifferences) {
  const SkinningNetwork network(SmallSkinningOptions());
  std::vector<double> parameters =
      RandomParameters(network.num_parameters(), 7);
  const Eigen::Matrix3Xd points = RandomPoints(4, 8);
  Eigen::MatrixXd targets = Eigen::MatrixXd::Zero(network.num_bones(), 4);
  for (int i = 0; i < 4; ++i) targets(3 * i, i) = 1.0;
  const SkinningWeightTerm term(&network, points, targets, 10.0);
  ExpectSampleJacobiansMatch(term, &parameters);
}

TEST(SkinningSmoothnessTerm, JacobianMatchesCentralDifferences) {
  const SkinningNetwork network(SmallSkinningOptions());
  std::vector<double> parameters =
      RandomParameters(network.num_parameters(), 12);
  const Eigen::Matrix3Xd offsets = 0.05 * RandomPoints(4, 14);
  const SkinningSmoothnessTerm term(
      &network, RandomPoints(4, 13), offsets, 3.0);
  ExpectSampleJacobiansMatch(term, &parameters);
}

// r = weight (w(x) - w(x + delta)): zero (but for rounding) without an
// offset, and the difference of two SkinningWeightTerm residuals otherwise.
TEST(SkinningSmoothnessTerm, IsTheWeightDifference) {
  const SkinningNetwork network(SmallSkinningOptions());
  const std::vector<double> parameters =
      RandomParameters(network.num_parameters(), 15);
  const double* blocks[] = {parameters.data()};
  const Eigen::Matrix3Xd points = RandomPoints(3, 16);
  const Eigen::Matrix3Xd offsets = 0.1 * RandomPoints(3, 17);
  const int size = 3 * network.num_bones();
  const Eigen::MatrixXd zero_targets =
      Eigen::MatrixXd::Zero(network.num_bones(), 3);
  Eigen::VectorXd at_points(size), at_offset(size), difference(size);
  ASSERT_TRUE(SkinningWeightTerm(&network, points, zero_targets, 1.0)
                  .Evaluate(blocks, 0, 3, at_points.data(), nullptr, nullptr));
  ASSERT_TRUE(SkinningWeightTerm(&network, points + offsets, zero_targets, 1.0)
                  .Evaluate(blocks, 0, 3, at_offset.data(), nullptr, nullptr));
  ASSERT_TRUE(SkinningSmoothnessTerm(&network, points, offsets, 2.0)
                  .Evaluate(blocks, 0, 3, difference.data(), nullptr, nullptr));
  EXPECT_LT((difference - 2.0 * (at_points - at_offset)).norm(), 1e-14);
  ASSERT_TRUE(SkinningSmoothnessTerm(
                  &network, points, Eigen::Matrix3Xd::Zero(3, 3), 2.0)
                  .Evaluate(blocks, 0, 3, difference.data(), nullptr, nullptr));
  EXPECT_LT(difference.norm(), 1e-14);
}

// Batched evaluation of a range equals evaluating the samples one by one, for
// the residuals and for the VJP (the training gradient is one batched VJP).
TEST(CanonicalSdfTerm, BatchedRangesAndTrainingGradientAgree) {
  const ShapeNetwork network(SmallShapeOptions());
  std::vector<double> parameters =
      RandomParameters(network.num_parameters(), 9);
  const Eigen::Matrix3Xd points = RandomPoints(12, 10);
  const Eigen::VectorXd targets = Eigen::VectorXd::Constant(12, 0.1);
  const CanonicalSdfTerm term(
      &network, points, targets, RandomBodyPose(11), 1.0);
  const double* blocks[] = {parameters.data()};
  std::vector<double> batched(12), single(1);
  ASSERT_TRUE(term.Evaluate(blocks, 0, 12, batched.data(), nullptr, nullptr));
  Eigen::VectorXd summed_gradient =
      Eigen::VectorXd::Zero(network.num_parameters());
  for (int s = 0; s < 12; ++s) {
    ASSERT_TRUE(
        term.Evaluate(blocks, s, s + 1, single.data(), nullptr, nullptr));
    EXPECT_NEAR(single[0], batched[s], 1e-14);
    // d(1/2 r^2)/dθ = r dr/dθ.
    Eigen::VectorXd row = Eigen::VectorXd::Zero(network.num_parameters());
    double* rows[] = {row.data()};
    const double weight = single[0];
    ASSERT_TRUE(term.Evaluate(blocks, s, s + 1, single.data(), &weight, rows));
    summed_gradient += row;
  }
  Eigen::VectorXd batched_gradient =
      Eigen::VectorXd::Zero(network.num_parameters());
  double* gradients[] = {batched_gradient.data()};
  std::vector<double> scratch(12);
  ASSERT_TRUE(
      term.Evaluate(blocks, 0, 12, scratch.data(), batched.data(), gradients));
  EXPECT_LT((batched_gradient - summed_gradient).norm(),
            1e-12 * summed_gradient.norm());

  // The fused training path (one forward pass, weights from the residuals)
  // agrees.
  Eigen::VectorXd fused_gradient =
      Eigen::VectorXd::Zero(network.num_parameters());
  double* fused[] = {fused_gradient.data()};
  const auto identity = [](const double* r, double* w) {
    std::copy(r, r + 12, w);
  };
  ASSERT_TRUE(term.EvaluateWithWeightFunction(
      blocks, 0, 12, scratch.data(), identity, fused));
  EXPECT_LT((fused_gradient - batched_gradient).norm(),
            1e-14 * batched_gradient.norm());
}

}  // namespace
}  // namespace pina
