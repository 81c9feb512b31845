#include "pina_ceres/field/mlp.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "tests/test_util.h"

namespace pina {
namespace {

double RelativeError(const Eigen::MatrixXd& actual,
                     const Eigen::MatrixXd& expected) {
  return (actual - expected).norm() / std::max(1e-12, expected.norm());
}

// L = sum(weights .* outputs): its gradient is the vector-Jacobian product with
// `weights`.
struct LinearLoss {
  const Mlp& mlp;
  Eigen::MatrixXd weights;
  double operator()(const double* parameters,
                    const Eigen::MatrixXd& inputs) const {
    Eigen::MatrixXd outputs;
    mlp.Forward(parameters, inputs, &outputs, nullptr);
    return (weights.array() * outputs.array()).sum();
  }
};

void CheckBackwardAgainstCentralDifferences(double beta, double step) {
  MlpOptions options;
  options.input_dim = 4;
  options.output_dim = 2;
  options.hidden_widths = {7, 6, 5};
  options.skip_layers = {2};
  options.softplus_beta = beta;
  const Mlp mlp(options);
  std::vector<double> parameters(mlp.num_parameters());
  mlp.InitializeParameters(3, parameters.data());
  std::mt19937_64 random(5);
  std::normal_distribution<double> normal(0.0, 0.3);
  for (double& bias_or_weight : parameters)
    bias_or_weight += 0.1 * normal(random);
  Eigen::MatrixXd inputs(4, 6);
  for (int i = 0; i < inputs.size(); ++i) inputs.data()[i] = normal(random);
  LinearLoss loss{mlp, Eigen::MatrixXd::Random(2, 6)};

  Mlp::Workspace workspace;
  Eigen::MatrixXd outputs;
  mlp.Forward(parameters.data(), inputs, &outputs, &workspace);
  std::vector<double> parameter_gradient(mlp.num_parameters(), 0.0);
  Eigen::MatrixXd input_gradient;
  mlp.Backward(parameters.data(),
               workspace,
               loss.weights,
               parameter_gradient.data(),
               &input_gradient);

  Eigen::VectorXd numeric_parameter_gradient(mlp.num_parameters());
  for (int i = 0; i < mlp.num_parameters(); ++i) {
    std::vector<double> plus = parameters, minus = parameters;
    plus[i] += step;
    minus[i] -= step;
    numeric_parameter_gradient[i] =
        (loss(plus.data(), inputs) - loss(minus.data(), inputs)) / (2 * step);
  }
  Eigen::MatrixXd numeric_input_gradient(4, 6);
  for (int i = 0; i < inputs.size(); ++i) {
    Eigen::MatrixXd plus = inputs, minus = inputs;
    plus.data()[i] += step;
    minus.data()[i] -= step;
    numeric_input_gradient.data()[i] =
        (loss(parameters.data(), plus) - loss(parameters.data(), minus)) /
        (2 * step);
  }
  const Eigen::Map<Eigen::VectorXd> analytic(parameter_gradient.data(),
                                             mlp.num_parameters());
  EXPECT_LT(RelativeError(analytic, numeric_parameter_gradient), 1e-6)
      << "beta " << beta;
  EXPECT_LT(RelativeError(input_gradient, numeric_input_gradient), 1e-6)
      << "beta " << beta;
}

TEST(Mlp, BackwardMatchesCentralDifferences) {
  // A soft beta, and the production beta = 100 with a step small against its
  // curvature.
  CheckBackwardAgainstCentralDifferences(5.0, 1e-5);
  CheckBackwardAgainstCentralDifferences(100.0, 1e-7);
}

TEST(Mlp, ParameterLayoutCoversEveryWeightOnce) {
  MlpOptions options;
  options.input_dim = 39;
  options.hidden_widths = {64, 64, 64};
  options.skip_layers = {2};
  const Mlp mlp(options);
  int expected = 0;
  int previous = 39;
  for (size_t l = 0; l < mlp.layers().size(); ++l) {
    const Mlp::Layer& layer = mlp.layers()[l];
    EXPECT_EQ(layer.weight_offset, expected);
    EXPECT_EQ(layer.in, previous + (l == 2 ? 39 : 0));
    expected += layer.in * layer.out + layer.out;
    previous = layer.out;
  }
  EXPECT_EQ(mlp.num_parameters(), expected);
  EXPECT_EQ(mlp.layers().back().out, 1);
}

// Geometric initialisation does not give an exact sphere SDF: softplus(0) =
// log(2) / beta per unit adds a bias, and finite widths make the slope depend
// on the direction by a few per cent per layer (a lumpy sphere). What training
// needs is a star-shaped closed surface near the sphere, with the SDF growing
// along every ray at a slope near one and no dependence on the pose.
TEST(Mlp, GeometricInitialisationIsCloseToASphereSdf) {
  const PositionalEncoding encoding(3, 6);
  const int pose_dims = 69;
  MlpOptions options;
  options.input_dim =
      encoding.output_dim() + pose_dims;  // Position features and a pose.
  options.hidden_widths = {256, 256, 256, 256};
  options.skip_layers = {2};
  const Mlp mlp(options);
  std::vector<double> parameters(mlp.num_parameters());
  const double radius = 0.5;
  mlp.InitializeGeometric(GeometricInit{radius, 3}, 11, parameters.data());

  // Samples along 200 random rays at radii 0.05 .. 1.0.
  std::mt19937_64 random(2);
  std::normal_distribution<double> normal(0.0, 1.0);
  const int num_rays = 200;
  const int num_radii = 20;
  Eigen::MatrixXd points(3, num_rays * num_radii);
  for (int ray = 0; ray < num_rays; ++ray) {
    const Eigen::Vector3d direction =
        Eigen::Vector3d(normal(random), normal(random), normal(random))
            .normalized();
    for (int k = 0; k < num_radii; ++k) {
      points.col(ray * num_radii + k) = 0.05 * (k + 1) * direction;
    }
  }
  Eigen::MatrixXd features;
  encoding.Encode(points, &features);
  Eigen::MatrixXd inputs(options.input_dim, points.cols());
  inputs.topRows(encoding.output_dim()) = features;
  inputs.bottomRows(pose_dims).setRandom();
  Eigen::MatrixXd sdf;
  mlp.Forward(parameters.data(), inputs, &sdf, nullptr);
  inputs.bottomRows(pose_dims).setRandom();
  Eigen::MatrixXd sdf_other_pose;
  mlp.Forward(parameters.data(), inputs, &sdf_other_pose, nullptr);
  EXPECT_LT((sdf - sdf_other_pose).cwiseAbs().maxCoeff(), 1e-12);

  double min_crossing = 1e9, max_crossing = 0;
  double min_slope = 1e9, max_slope = 0;
  for (int ray = 0; ray < num_rays; ++ray) {
    double crossing = -1;
    for (int k = 0; k + 1 < num_radii; ++k) {
      const double a = sdf(0, ray * num_radii + k);
      const double b = sdf(0, ray * num_radii + k + 1);
      const double slope = (b - a) / 0.05;
      if (k >=
          3) {  // Within ~1/beta of the origin softplus flattens the cone tip.
        min_slope = std::min(min_slope, slope);
        max_slope = std::max(max_slope, slope);
      }
      if (a < 0 && b >= 0) crossing = 0.05 * (k + 1) - a / slope;
    }
    ASSERT_GT(crossing, 0) << "ray " << ray << " never leaves the surface";
    min_crossing = std::min(min_crossing, crossing);
    max_crossing = std::max(max_crossing, crossing);
  }
  // Seed 11 gives slopes 0.40 .. 1.25 and crossings at 0.35 .. 0.60.
  EXPECT_GT(min_slope, 0.25);
  EXPECT_LT(max_slope, 2.0);
  EXPECT_GT(min_crossing, 0.5 * radius);
  EXPECT_LT(max_crossing, 1.5 * radius);
}

TEST(PositionalEncoding, BackwardMatchesCentralDifferences) {
  const PositionalEncoding encoding(3, 4);
  EXPECT_EQ(encoding.output_dim(), 27);
  const Eigen::MatrixXd x = Eigen::MatrixXd::Random(3, 5);
  const Eigen::MatrixXd weights = Eigen::MatrixXd::Random(27, 5);
  const auto loss = [&](const Eigen::MatrixXd& at) {
    Eigen::MatrixXd features;
    encoding.Encode(at, &features);
    return (weights.array() * features.array()).sum();
  };
  Eigen::MatrixXd analytic;
  encoding.Backward(x, weights, &analytic);
  Eigen::MatrixXd numeric(3, 5);
  for (int i = 0; i < x.size(); ++i) {
    Eigen::MatrixXd plus = x, minus = x;
    plus.data()[i] += 1e-6;
    minus.data()[i] -= 1e-6;
    numeric.data()[i] = (loss(plus) - loss(minus)) / 2e-6;
  }
  EXPECT_LT(RelativeError(analytic, numeric), 1e-8);
  Eigen::MatrixXd features;
  encoding.Encode(x, &features);
  EXPECT_EQ(features.topRows(3), x);  // The input is kept.
}

}  // namespace
}  // namespace pina
