// Tests of the skinning-network adapter: the same weights as the network, the
// documented gradient layout against central differences, and concurrent use.
#include "pina_ceres/deform/network_skinning_field.h"

#include <gtest/gtest.h>

#include <vector>

#include "pina_ceres/util/parallel.h"
#include "tests/test_util.h"

namespace pina {
namespace {

SkinningNetworkOptions SmallOptions() {
  SkinningNetworkOptions options;
  options.hidden_widths = {16, 16};
  options.softplus_beta = 5.0;
  return options;
}

TEST(NetworkSkinningField, WeightsAreTheNetworkWeights) {
  const SkinningNetwork network(SmallOptions());
  std::vector<double> parameters(network.num_parameters());
  network.Initialize(3, parameters.data());
  const NetworkSkinningField field(network, parameters.data());
  const Eigen::Matrix3Xd points = RandomMatrix(3, 20, 0.5, 4);
  Eigen::MatrixXd expected;
  network.Weights(parameters.data(), points, &expected, nullptr);
  Eigen::MatrixXd weights, with_gradients, gradients;
  field.Evaluate(points, &weights, nullptr);
  field.Evaluate(points, &with_gradients, &gradients);
  ASSERT_EQ(weights.rows(), kNumJoints);
  ASSERT_EQ(weights.cols(), 20);
  EXPECT_LT((weights - expected).norm(), 1e-14);
  EXPECT_LT((with_gradients - expected).norm(), 1e-14);
  ASSERT_EQ(gradients.rows(), kNumWeightGradientRows);
  ASSERT_EQ(gradients.cols(), 20);
  // The weights sum to one everywhere, so their gradients sum to zero.
  for (int p = 0; p < 20; ++p) {
    const Eigen::Vector3d sum =
        WeightGradientMap(gradients.col(p).data()).rowwise().sum();
    EXPECT_LT(sum.norm(), 1e-12);
  }
}

TEST(NetworkSkinningField, GradientsMatchCentralDifferences) {
  const SkinningNetwork network(SmallOptions());
  std::vector<double> parameters(network.num_parameters());
  network.Initialize(5, parameters.data());
  const NetworkSkinningField field(network, parameters.data());
  const Eigen::Matrix3Xd points = RandomMatrix(3, 6, 0.5, 6);
  Eigen::MatrixXd weights, gradients;
  field.Evaluate(points, &weights, &gradients);
  double worst = 0.0;
  for (int p = 0; p < points.cols(); ++p) {
    // 24 x 3: d w / d x at point p.
    const Eigen::MatrixXd numeric = NumericJacobian(
        [&](const Eigen::VectorXd& x) {
          return Eigen::VectorXd(field.Weights(Eigen::Vector3d(x)).col(0));
        },
        Eigen::Vector3d(points.col(p)),
        1e-5);
    const Eigen::Matrix<double, 3, kNumJoints> analytic =
        WeightGradientMap(gradients.col(p).data());
    worst = std::max(worst, RelativeError(analytic.transpose(), numeric));
  }
  EXPECT_LT(worst, 1e-8);
}

TEST(NetworkSkinningField, ConcurrentBatchesMatchOneCall) {
  const SkinningNetwork network(SmallOptions());
  std::vector<double> parameters(network.num_parameters());
  network.Initialize(7, parameters.data());
  const NetworkSkinningField field(network, parameters.data());
  const int batches = 16, per_batch = 40;
  const Eigen::Matrix3Xd points = RandomMatrix(3, batches * per_batch, 0.5, 8);
  Eigen::MatrixXd weights, gradients;
  field.Evaluate(points, &weights, &gradients);
  Eigen::MatrixXd parallel_weights(kNumJoints, points.cols());
  Eigen::MatrixXd parallel_gradients(kNumWeightGradientRows, points.cols());
  ParallelFor(0, batches, [&](int64_t b) {
    Eigen::MatrixXd w, g;
    field.Evaluate(points.middleCols(b * per_batch, per_batch), &w, &g);
    parallel_weights.middleCols(b * per_batch, per_batch) = w;
    parallel_gradients.middleCols(b * per_batch, per_batch) = g;
  });
  EXPECT_LT((parallel_weights - weights).norm(), 1e-12);
  EXPECT_LT((parallel_gradients - gradients).norm(), 1e-10);
}

TEST(NetworkSkinningField, EmptyBatch) {
  const SkinningNetwork network(SmallOptions());
  std::vector<double> parameters(network.num_parameters());
  network.Initialize(9, parameters.data());
  const NetworkSkinningField field(network, parameters.data());
  Eigen::MatrixXd weights, gradients;
  field.Evaluate(Eigen::Matrix3Xd(3, 0), &weights, &gradients);
  EXPECT_EQ(weights.rows(), kNumJoints);
  EXPECT_EQ(weights.cols(), 0);
  EXPECT_EQ(gradients.rows(), kNumWeightGradientRows);
  EXPECT_EQ(gradients.cols(), 0);
}

}  // namespace
}  // namespace pina
