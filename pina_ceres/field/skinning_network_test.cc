#include "pina_ceres/field/skinning_network.h"

#include <gtest/gtest.h>

#include <iostream>
#include <random>
#include <vector>

#include "pina_ceres/util/parallel.h"
#include "tests/test_util.h"

namespace pina {
namespace {

TEST(SkinningNetwork, DefaultWeightsArePositiveAndSumToOne) {
  const SkinningNetwork network{SkinningNetworkOptions()};
  EXPECT_EQ(network.num_bones(), 24);
  ASSERT_EQ(network.mlp().layers().size(), 5u);
  EXPECT_EQ(network.mlp().layers()[0].in, 3);
  EXPECT_EQ(network.mlp().layers()[0].out, 128);
  std::vector<double> parameters(network.num_parameters());
  network.Initialize(1, parameters.data());
  const Eigen::MatrixXd points = RandomMatrix(3, 500, 0.5, 2);
  Eigen::MatrixXd weights, jacobians;
  network.WeightsAndJacobians(
      parameters.data(), points, &weights, &jacobians, nullptr);
  ASSERT_EQ(weights.rows(), 24);
  ASSERT_EQ(jacobians.cols(), 1500);
  EXPECT_GT(weights.minCoeff(), 0.0);
  EXPECT_LT((weights.colwise().sum().array() - 1.0).abs().maxCoeff(), 1e-14);
  // The weights sum to one everywhere, so their derivatives sum to zero.
  EXPECT_LT(jacobians.colwise().sum().cwiseAbs().maxCoeff(), 1e-12);
  // Unit-scale initial logits: not one-hot (the largest weight of every
  // point stays well below 1).
  std::cout << "initial max weight per point: "
            << weights.colwise().maxCoeff().minCoeff() << " .. "
            << weights.colwise().maxCoeff().maxCoeff() << "\n";
  EXPECT_LT(weights.colwise().maxCoeff().maxCoeff(), 0.99);
  Eigen::MatrixXd plain_weights;
  network.Weights(parameters.data(), points, &plain_weights, nullptr);
  EXPECT_LT(RelativeError(plain_weights, weights), 1e-14);
}

struct SmallSkinning {
  explicit SmallSkinning(double beta) : network(Options(beta)) {
    parameters.resize(network.num_parameters());
    network.Initialize(3, parameters.data());
    std::mt19937_64 random(4);
    std::normal_distribution<double> normal(0.0, 0.05);
    for (double& p : parameters) p += normal(random);
  }
  static SkinningNetworkOptions Options(double beta) {
    SkinningNetworkOptions options;
    options.hidden_widths = {16, 16};
    options.softplus_beta = beta;
    options.num_bones = 6;
    return options;
  }
  SkinningNetwork network;
  std::vector<double> parameters;
};

double StepFor(double beta) { return beta > 50 ? 1e-7 : 1e-5; }

class SkinningDerivativeTest : public testing::TestWithParam<double> {
 protected:
  void SetUp() override { SetNumThreads(1); }
  void TearDown() override { SetNumThreads(0); }
};

TEST_P(SkinningDerivativeTest, JacobiansMatchCentralDifferences) {
  const double beta = GetParam();
  const SmallSkinning skinning(beta);
  const int n = 30;
  const Eigen::MatrixXd points = RandomMatrix(3, n, 0.4, 5);
  Eigen::MatrixXd weights, jacobians;
  skinning.network.WeightsAndJacobians(
      skinning.parameters.data(), points, &weights, &jacobians, nullptr);
  const double step = StepFor(beta);
  Eigen::MatrixXd numeric(6, 3 * n);
  for (int j = 0; j < 3; ++j) {
    Eigen::MatrixXd plus = points, minus = points, w_plus, w_minus;
    plus.row(j).array() += step;
    minus.row(j).array() -= step;
    skinning.network.Weights(
        skinning.parameters.data(), plus, &w_plus, nullptr);
    skinning.network.Weights(
        skinning.parameters.data(), minus, &w_minus, nullptr);
    for (int p = 0; p < n; ++p) {
      numeric.col(3 * p + j) = (w_plus.col(p) - w_minus.col(p)) / (2 * step);
    }
  }
  EXPECT_LT(RelativeError(jacobians, numeric), 1e-6) << "beta " << beta;
  // The softmax is not saturated: the Jacobians are not trivially zero.
  EXPECT_GT(numeric.norm(), 1e-2);
}

// L = sum(A .* w) + sum(B .* dw/dx): Backward with (A, B), and with A alone
// after Weights().
TEST_P(SkinningDerivativeTest, BackwardMatchesCentralDifferences) {
  const double beta = GetParam();
  const SmallSkinning skinning(beta);
  const int n = 30;
  const Eigen::MatrixXd points = RandomMatrix(3, n, 0.4, 5);
  const Eigen::MatrixXd a = RandomMatrix(6, n, 1.0, 7);
  const Eigen::MatrixXd b = RandomMatrix(6, 3 * n, 1.0, 8);
  for (const bool with_jacobians : {true, false}) {
    const auto loss = [&](const double* parameters, const Eigen::MatrixXd& at) {
      Eigen::MatrixXd weights, jacobians;
      skinning.network.WeightsAndJacobians(
          parameters, at, &weights, &jacobians, nullptr);
      return (a.array() * weights.array()).sum() +
             (with_jacobians ? (b.array() * jacobians.array()).sum() : 0.0);
    };
    SkinningNetwork::Workspace workspace;
    Eigen::MatrixXd weights, jacobians, point_gradient;
    if (with_jacobians) {
      skinning.network.WeightsAndJacobians(
          skinning.parameters.data(), points, &weights, &jacobians, &workspace);
    } else {
      skinning.network.Weights(
          skinning.parameters.data(), points, &weights, &workspace);
    }
    std::vector<double> parameter_gradient(skinning.network.num_parameters(),
                                           0.0);
    skinning.network.Backward(skinning.parameters.data(),
                              workspace,
                              a,
                              with_jacobians ? b : Eigen::MatrixXd(),
                              parameter_gradient.data(),
                              &point_gradient);
    const double step = StepFor(beta);
    Eigen::VectorXd numeric_parameters(skinning.network.num_parameters());
    for (int i = 0; i < skinning.network.num_parameters(); ++i) {
      std::vector<double> plus = skinning.parameters,
                          minus = skinning.parameters;
      plus[i] += step;
      minus[i] -= step;
      numeric_parameters[i] =
          (loss(plus.data(), points) - loss(minus.data(), points)) / (2 * step);
    }
    Eigen::MatrixXd numeric_points(3, n);
    for (int i = 0; i < points.size(); ++i) {
      Eigen::MatrixXd plus = points, minus = points;
      plus.data()[i] += step;
      minus.data()[i] -= step;
      numeric_points.data()[i] = (loss(skinning.parameters.data(), plus) -
                                  loss(skinning.parameters.data(), minus)) /
                                 (2 * step);
    }
    const Eigen::Map<Eigen::VectorXd> analytic(
        parameter_gradient.data(), skinning.network.num_parameters());
    EXPECT_LT(RelativeError(analytic, numeric_parameters), 1e-6)
        << "beta " << beta << " jacobians " << with_jacobians;
    EXPECT_LT(RelativeError(point_gradient, numeric_points), 1e-6)
        << "beta " << beta << " jacobians " << with_jacobians;
    std::cout << "beta " << beta << (with_jacobians ? ", w and dw/dx" : ", w")
              << ": relative errors parameters "
              << RelativeError(analytic, numeric_parameters) << ", points "
              << RelativeError(point_gradient, numeric_points) << "\n";
  }
}

INSTANTIATE_TEST_SUITE_P(SoftAndProductionBeta,
                         SkinningDerivativeTest,
                         testing::Values(5.0, 100.0));

}  // namespace
}  // namespace pina
