#include "pina_ceres/field/shape_network.h"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>
#include <vector>

#include "pina_ceres/util/parallel.h"
#include "tests/test_util.h"

namespace pina {
namespace {

TEST(EikonalResidual, VanishesForAnExactSphereSdfOnly) {
  const Eigen::Vector3d center(0.1, -0.2, 0.3);
  const double radius = 0.4;
  const Eigen::MatrixXd points = RandomMatrix(3, 50, 0.5, 1);
  // f = |x - c| - r: gradient (x - c) / |x - c|, by central differences of f so
  // that the test does not assume the answer.
  const auto sphere = [&](const Eigen::Vector3d& x) {
    return (x - center).norm() - radius;
  };
  Eigen::MatrixXd gradients(3, points.cols());
  Eigen::MatrixXd squared_gradients(3, points.cols());
  for (int n = 0; n < points.cols(); ++n) {
    for (int j = 0; j < 3; ++j) {
      Eigen::Vector3d plus = points.col(n), minus = points.col(n);
      plus[j] += 1e-6;
      minus[j] -= 1e-6;
      gradients(j, n) = (sphere(plus) - sphere(minus)) / 2e-6;
    }
    // Not an SDF: f = |x - c|^2 - r^2 has the same zero set.
    squared_gradients.block<3, 1>(0, n) =
        2.0 * (points.block<3, 1>(0, n) - center);
  }
  const Eigen::VectorXd residual = EikonalResidual(gradients);
  ASSERT_EQ(residual.size(), 50);
  EXPECT_LT(residual.cwiseAbs().maxCoeff(), 1e-9);
  const Eigen::VectorXd squared_residual = EikonalResidual(squared_gradients);
  for (int n = 0; n < points.cols(); ++n) {
    EXPECT_NEAR(squared_residual[n],
                2.0 * (points.col(n) - center).norm() - 1.0,
                1e-12);
  }
}

TEST(EikonalResidual, BackwardMatchesCentralDifferences) {
  const Eigen::MatrixXd g = RandomMatrix(3, 7, 1.0, 2);
  const Eigen::VectorXd weights = RandomMatrix(7, 1, 1.0, 3);
  const Eigen::MatrixXd analytic = EikonalResidualBackward(g, weights);
  Eigen::MatrixXd numeric(3, 7);
  for (int i = 0; i < g.size(); ++i) {
    Eigen::MatrixXd plus = g, minus = g;
    plus.data()[i] += 1e-6;
    minus.data()[i] -= 1e-6;
    numeric.data()[i] = (weights.dot(EikonalResidual(plus)) -
                         weights.dot(EikonalResidual(minus))) /
                        2e-6;
  }
  EXPECT_LT(RelativeError(analytic, numeric), 1e-8);
}

TEST(ShapeNetwork, DefaultLayoutIsSnarfLike) {
  const ShapeNetwork network{ShapeNetworkOptions()};
  EXPECT_EQ(network.input_dim(), 3 * 13 + 69);
  ASSERT_EQ(network.mlp().layers().size(), 9u);
  EXPECT_TRUE(network.mlp().layers()[4].skip_input);
  EXPECT_EQ(network.mlp().layers()[4].in, 256 + 108);
  EXPECT_EQ(network.mlp().layers().back().out, 1);
  ShapeNetworkOptions no_pose;
  no_pose.pose_conditioning = false;
  EXPECT_EQ(ShapeNetwork(no_pose).input_dim(), 39);
}

// A small network whose parameters (geometric init plus noise, so that the
// positional-encoding and pose weights are not zero) make f depend on
// everything.
struct SmallShape {
  SmallShape(double beta, bool pose_conditioning)
      : network(Options(beta, pose_conditioning)) {
    parameters.resize(network.num_parameters());
    network.InitializeGeometric(0.5, 4, parameters.data());
    std::mt19937_64 random(8);
    std::normal_distribution<double> normal(0.0, 0.05);
    for (double& p : parameters) p += normal(random);
  }
  static ShapeNetworkOptions Options(double beta, bool pose_conditioning) {
    ShapeNetworkOptions options;
    options.hidden_widths = {12, 12, 12};
    options.skip_layers = {2};
    options.num_frequencies = 2;
    options.pose_conditioning = pose_conditioning;
    options.softplus_beta = beta;
    return options;
  }
  ShapeNetwork network;
  std::vector<double> parameters;
};

double StepFor(double beta) { return beta > 50 ? 1e-7 : 1e-5; }

class ShapeNetworkDerivativeTest : public testing::TestWithParam<double> {
 protected:
  void SetUp() override { SetNumThreads(1); }
  void TearDown() override { SetNumThreads(0); }
};

TEST_P(ShapeNetworkDerivativeTest, GradientsMatchCentralDifferences) {
  const double beta = GetParam();
  const SmallShape shape(beta, true);
  const int n = 20;
  const Eigen::MatrixXd points = RandomMatrix(3, n, 0.4, 5);
  const Eigen::MatrixXd poses = RandomMatrix(kBodyPoseDim, n, 0.5, 6);
  Eigen::MatrixXd values, gradients, plain_values;
  shape.network.ValuesAndGradients(
      shape.parameters.data(), points, poses, &values, &gradients, nullptr);
  shape.network.Values(
      shape.parameters.data(), points, poses, &plain_values, nullptr);
  EXPECT_LT(RelativeError(values, plain_values), 1e-14);
  const double step = StepFor(beta);
  Eigen::MatrixXd numeric(3, n);
  for (int j = 0; j < 3; ++j) {
    Eigen::MatrixXd plus = points, minus = points, f_plus, f_minus;
    plus.row(j).array() += step;
    minus.row(j).array() -= step;
    shape.network.Values(
        shape.parameters.data(), plus, poses, &f_plus, nullptr);
    shape.network.Values(
        shape.parameters.data(), minus, poses, &f_minus, nullptr);
    numeric.row(j) = (f_plus - f_minus) / (2 * step);
  }
  EXPECT_LT(RelativeError(gradients, numeric), 1e-6) << "beta " << beta;
}

// L = sum(a f) + sum(B .* grad f): Backward's gradients with respect to the
// parameters, the points and the poses (one per point, and one shared).
TEST_P(ShapeNetworkDerivativeTest, DoubleBackwardMatchesCentralDifferences) {
  const double beta = GetParam();
  const SmallShape shape(beta, true);
  const int n = 20;
  const Eigen::MatrixXd points = RandomMatrix(3, n, 0.4, 5);
  const Eigen::MatrixXd a = RandomMatrix(1, n, 1.0, 7);
  const Eigen::MatrixXd b = RandomMatrix(3, n, 1.0, 9);
  for (int pose_columns : {n, 1}) {
    const Eigen::MatrixXd poses =
        RandomMatrix(kBodyPoseDim, pose_columns, 0.5, 6);
    const auto loss = [&](const double* parameters,
                          const Eigen::MatrixXd& at_points,
                          const Eigen::MatrixXd& at_poses) {
      Eigen::MatrixXd values, gradients;
      shape.network.ValuesAndGradients(
          parameters, at_points, at_poses, &values, &gradients, nullptr);
      return (a.array() * values.array()).sum() +
             (b.array() * gradients.array()).sum();
    };
    ShapeNetwork::Workspace workspace;
    Eigen::MatrixXd values, gradients, point_gradient, pose_gradient;
    shape.network.ValuesAndGradients(shape.parameters.data(),
                                     points,
                                     poses,
                                     &values,
                                     &gradients,
                                     &workspace);
    std::vector<double> parameter_gradient(shape.network.num_parameters(), 0.0);
    shape.network.Backward(shape.parameters.data(),
                           workspace,
                           a,
                           b,
                           parameter_gradient.data(),
                           &point_gradient,
                           &pose_gradient);
    const double step = StepFor(beta);
    Eigen::VectorXd numeric_parameters(shape.network.num_parameters());
    for (int i = 0; i < shape.network.num_parameters(); ++i) {
      std::vector<double> plus = shape.parameters, minus = shape.parameters;
      plus[i] += step;
      minus[i] -= step;
      numeric_parameters[i] = (loss(plus.data(), points, poses) -
                               loss(minus.data(), points, poses)) /
                              (2 * step);
    }
    Eigen::MatrixXd numeric_points(3, n);
    for (int i = 0; i < points.size(); ++i) {
      Eigen::MatrixXd plus = points, minus = points;
      plus.data()[i] += step;
      minus.data()[i] -= step;
      numeric_points.data()[i] = (loss(shape.parameters.data(), plus, poses) -
                                  loss(shape.parameters.data(), minus, poses)) /
                                 (2 * step);
    }
    Eigen::MatrixXd numeric_poses(poses.rows(), poses.cols());
    for (int i = 0; i < poses.size(); ++i) {
      Eigen::MatrixXd plus = poses, minus = poses;
      plus.data()[i] += step;
      minus.data()[i] -= step;
      numeric_poses.data()[i] = (loss(shape.parameters.data(), points, plus) -
                                 loss(shape.parameters.data(), points, minus)) /
                                (2 * step);
    }
    const Eigen::Map<Eigen::VectorXd> analytic(parameter_gradient.data(),
                                               shape.network.num_parameters());
    ASSERT_EQ(pose_gradient.rows(), kBodyPoseDim);
    ASSERT_EQ(pose_gradient.cols(), pose_columns);
    EXPECT_GT(numeric_poses.norm(), 1e-3);  // The pose does matter.
    EXPECT_LT(RelativeError(analytic, numeric_parameters), 1e-6)
        << "beta " << beta;
    EXPECT_LT(RelativeError(point_gradient, numeric_points), 1e-6)
        << "beta " << beta;
    EXPECT_LT(RelativeError(pose_gradient, numeric_poses), 1e-6)
        << "beta " << beta;
    std::cout << "beta " << beta << ", " << pose_columns
              << " pose column(s): relative errors parameters "
              << RelativeError(analytic, numeric_parameters) << ", points "
              << RelativeError(point_gradient, numeric_points) << ", poses "
              << RelativeError(pose_gradient, numeric_poses) << "\n";
  }
}

// Backward after Values() (a loss on the values only) agrees with the
// central differences too, and without pose conditioning the pose is ignored.
TEST_P(ShapeNetworkDerivativeTest, ValuesBackwardWithoutPoseConditioning) {
  const double beta = GetParam();
  const SmallShape shape(beta, false);
  EXPECT_EQ(shape.network.input_dim(), 15);
  const int n = 20;
  const Eigen::MatrixXd points = RandomMatrix(3, n, 0.4, 5);
  const Eigen::MatrixXd a = RandomMatrix(1, n, 1.0, 7);
  const Eigen::MatrixXd no_pose;
  ShapeNetwork::Workspace workspace;
  Eigen::MatrixXd values, point_gradient, pose_gradient;
  shape.network.Values(
      shape.parameters.data(), points, no_pose, &values, &workspace);
  std::vector<double> parameter_gradient(shape.network.num_parameters(), 0.0);
  shape.network.Backward(shape.parameters.data(),
                         workspace,
                         a,
                         Eigen::MatrixXd(),
                         parameter_gradient.data(),
                         &point_gradient,
                         &pose_gradient);
  EXPECT_EQ(pose_gradient.size(), 0);
  const auto loss = [&](const double* parameters, const Eigen::MatrixXd& at) {
    Eigen::MatrixXd f;
    shape.network.Values(parameters, at, no_pose, &f, nullptr);
    return (a.array() * f.array()).sum();
  };
  const double step = StepFor(beta);
  Eigen::VectorXd numeric_parameters(shape.network.num_parameters());
  for (int i = 0; i < shape.network.num_parameters(); ++i) {
    std::vector<double> plus = shape.parameters, minus = shape.parameters;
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
    numeric_points.data()[i] = (loss(shape.parameters.data(), plus) -
                                loss(shape.parameters.data(), minus)) /
                               (2 * step);
  }
  const Eigen::Map<Eigen::VectorXd> analytic(parameter_gradient.data(),
                                             shape.network.num_parameters());
  EXPECT_LT(RelativeError(analytic, numeric_parameters), 1e-6);
  EXPECT_LT(RelativeError(point_gradient, numeric_points), 1e-6);
}

INSTANTIATE_TEST_SUITE_P(SoftAndProductionBeta,
                         ShapeNetworkDerivativeTest,
                         testing::Values(5.0, 100.0));

// The default network after geometric initialisation: negative inside,
// positive outside, pose-independent, outward gradients of non-degenerate
// length. Not a unit-slope SDF (see GeometricInit).
TEST(ShapeNetwork, GeometricInitialisationOfTheDefaultNetwork) {
  const ShapeNetwork network{ShapeNetworkOptions()};
  std::vector<double> parameters(network.num_parameters());
  network.InitializeGeometric(0.5, 1, parameters.data());
  const int num_rays = 64;
  Eigen::MatrixXd points(3, 2 * num_rays);
  const Eigen::MatrixXd directions = RandomMatrix(3, num_rays, 1.0, 3);
  for (int r = 0; r < num_rays; ++r) {
    const Eigen::Vector3d u = directions.col(r).normalized();
    points.block<3, 1>(0, r) = 0.15 * u;            // Inside.
    points.block<3, 1>(0, num_rays + r) = 0.9 * u;  // Outside.
  }
  Eigen::MatrixXd values, gradients, other_values, other_gradients;
  network.ValuesAndGradients(parameters.data(),
                             points,
                             RandomMatrix(kBodyPoseDim, 1, 1.0, 4),
                             &values,
                             &gradients,
                             nullptr);
  network.ValuesAndGradients(parameters.data(),
                             points,
                             RandomMatrix(kBodyPoseDim, 1, 1.0, 5),
                             &other_values,
                             &other_gradients,
                             nullptr);
  EXPECT_LT((values - other_values).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((gradients - other_gradients).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT(values.leftCols(num_rays).maxCoeff(), 0.0);
  EXPECT_GT(values.rightCols(num_rays).minCoeff(), 0.0);
  const Eigen::VectorXd residual = EikonalResidual(gradients);
  std::cout << "default network, geometric init: Eikonal residual "
            << residual.minCoeff() << " .. " << residual.maxCoeff()
            << ", f inside " << values.leftCols(num_rays).minCoeff() << " .. "
            << values.leftCols(num_rays).maxCoeff() << ", f outside "
            << values.rightCols(num_rays).minCoeff() << " .. "
            << values.rightCols(num_rays).maxCoeff() << "\n";
  // Seed 1 gives |grad f| = 0.24 .. 1.21 (the low end near the origin, where
  // softplus flattens the cone tip): only "not degenerate" is asserted.
  EXPECT_GT(residual.minCoeff(), -0.9);
  EXPECT_LT(residual.maxCoeff(), 1.0);
  // Outward-pointing normals.
  for (int c = 0; c < points.cols(); ++c) {
    EXPECT_GT(gradients.col(c).dot(points.col(c)), 0.0) << "point " << c;
  }
}

}  // namespace
}  // namespace pina
