#include "pina_ceres/field/mlp.h"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "pina_ceres/util/parallel.h"
#include "tests/test_util.h"

namespace pina {
namespace {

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
      points.block<3, 1>(0, ray * num_radii + k) = 0.05 * (k + 1) * direction;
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

// The quadrature variant is a sphere SDF to 1e-2 away from the cone tip at the
// origin, with unit slope along rays, and ignores the pose: for the pretraining
// default (4 x 96, skip at 2) and a wide network with the skip elsewhere.
TEST(Mlp, SphericalQuadratureInitialisationIsASphereSdf) {
  const PositionalEncoding encoding(3, 6);
  const int pose_dims = 69;
  for (const auto& [widths, skip] :
       std::vector<std::pair<std::vector<int>, int>>{
           {{96, 96, 96, 96}, 2}, {{256, 256, 256, 256, 256, 256}, 3}}) {
    MlpOptions options;
    options.input_dim = encoding.output_dim() + pose_dims;
    options.hidden_widths = widths;
    options.skip_layers = {skip};
    const Mlp mlp(options);
    std::vector<double> parameters(mlp.num_parameters());
    const double radius = 0.5;
    GeometricInit init{radius, 3};
    init.spherical_quadrature = true;
    mlp.InitializeGeometric(init, 1, parameters.data());

    // Random points at radii 0.1 .. 1.0, with two random poses.
    const int n = 4000;
    std::mt19937_64 random(3);
    std::normal_distribution<double> normal(0.0, 1.0);
    std::uniform_real_distribution<double> radial(0.1, 1.0);
    Eigen::MatrixXd points(3, n);
    Eigen::VectorXd norms(n);
    for (int i = 0; i < n; ++i) {
      norms[i] = radial(random);
      points.block<3, 1>(0, i) =
          norms[i] *
          Eigen::Vector3d(normal(random), normal(random), normal(random))
              .normalized();
    }
    Eigen::MatrixXd features;
    encoding.Encode(points, &features);
    Eigen::MatrixXd inputs(options.input_dim, n);
    inputs.topRows(encoding.output_dim()) = features;
    inputs.bottomRows(pose_dims).setRandom();
    Eigen::MatrixXd sdf, sdf_other_pose;
    mlp.Forward(parameters.data(), inputs, &sdf, nullptr);
    inputs.bottomRows(pose_dims).setRandom();
    mlp.Forward(parameters.data(), inputs, &sdf_other_pose, nullptr);
    EXPECT_LT((sdf - sdf_other_pose).cwiseAbs().maxCoeff(), 1e-12);
    const double max_error =
        (sdf.row(0).transpose() - (norms.array() - radius).matrix())
            .cwiseAbs()
            .maxCoeff();
    printf("%d x %d: max |f(x) - (|x| - r)| = %.4f\n",
           static_cast<int>(widths.size()),
           widths[0],
           max_error);
    EXPECT_LT(max_error, 1e-2);
  }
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

// A small network with a skip layer and perturbed parameters (non-zero
// biases), and inputs spread so that pre-activations fall on both sides of the
// softplus knee.
struct TestNetwork {
  explicit TestNetwork(double beta) : mlp(Options(beta)) {
    parameters.resize(mlp.num_parameters());
    mlp.InitializeParameters(3, parameters.data());
    std::mt19937_64 random(5);
    std::normal_distribution<double> normal(0.0, 0.3);
    for (double& value : parameters) value += 0.1 * normal(random);
    inputs.resize(5, kPoints);
    for (int i = 0; i < inputs.size(); ++i) inputs.data()[i] = normal(random);
    tangents.resize(kTangentRows, kDirections * kPoints);
    for (int i = 0; i < tangents.size(); ++i)
      tangents.data()[i] = normal(random);
  }
  static MlpOptions Options(double beta) {
    MlpOptions options;
    options.input_dim = 5;
    options.output_dim = 2;
    options.hidden_widths = {7, 6, 5};
    options.skip_layers = {2};
    options.softplus_beta = beta;
    return options;
  }
  // 70 points: two chunks of 35 with two threads.
  static constexpr int kPoints = 70;
  static constexpr int kDirections = 3;
  static constexpr int kTangentRows = 4;  // The 5th input has no tangent.
  Mlp mlp;
  std::vector<double> parameters;
  Eigen::MatrixXd inputs, tangents;
};

// Central-difference steps: small against the softplus knee width 1/beta
// (truncation error ~ (step beta)^2), large against rounding (~1e-16 / step).
double StepFor(double beta) { return beta > 50 ? 1e-7 : 1e-5; }

// One thread: thousands of tiny forward passes for the central differences,
// where thread start-up on a loaded machine costs more than the work.
// ChunksAndThreadsGiveTheSameResult covers the multi-chunk path.
class MlpTangentTest : public testing::TestWithParam<double> {
 protected:
  void SetUp() override { SetNumThreads(1); }
  void TearDown() override { SetNumThreads(0); }
};

TEST_P(MlpTangentTest, TangentsAreDirectionalDerivatives) {
  const double beta = GetParam();
  const TestNetwork net(beta);
  const int n = TestNetwork::kPoints, d = TestNetwork::kDirections;
  Eigen::MatrixXd outputs, output_tangents;
  Mlp::Workspace workspace;
  net.mlp.ForwardWithTangents(net.parameters.data(),
                              net.inputs,
                              net.tangents,
                              d,
                              &outputs,
                              &output_tangents,
                              &workspace);
  ASSERT_EQ(output_tangents.rows(), 2);
  ASSERT_EQ(output_tangents.cols(), d * n);
  Eigen::MatrixXd plain_outputs;
  net.mlp.Forward(net.parameters.data(), net.inputs, &plain_outputs, nullptr);
  EXPECT_LT(RelativeError(outputs, plain_outputs), 1e-14);

  // Moving every point n along its own tangent column n d + j at once: the
  // points do not interact.
  const double step = StepFor(beta);
  Eigen::MatrixXd numeric(2, d * n);
  for (int j = 0; j < d; ++j) {
    Eigen::MatrixXd direction = Eigen::MatrixXd::Zero(5, n);
    for (int p = 0; p < n; ++p) {
      direction.col(p).head(TestNetwork::kTangentRows) =
          net.tangents.col(p * d + j);
    }
    Eigen::MatrixXd plus, minus;
    net.mlp.Forward(
        net.parameters.data(), net.inputs + step * direction, &plus, nullptr);
    net.mlp.Forward(
        net.parameters.data(), net.inputs - step * direction, &minus, nullptr);
    for (int p = 0; p < n; ++p) {
      numeric.col(p * d + j) = (plus.col(p) - minus.col(p)) / (2 * step);
    }
  }
  const double error = RelativeError(output_tangents, numeric);
  EXPECT_LT(error, 1e-6) << "beta " << beta;
  RecordProperty("tangent_relative_error", std::to_string(error));

  // Identity tangents give the input Jacobian of the first d inputs.
  Eigen::MatrixXd identity_outputs, jacobian;
  net.mlp.ForwardWithTangents(net.parameters.data(),
                              net.inputs,
                              Mlp::IdentityTangents(2, n),
                              2,
                              &identity_outputs,
                              &jacobian,
                              nullptr);
  for (int j = 0; j < 2; ++j) {
    Eigen::MatrixXd plus = net.inputs, minus = net.inputs;
    plus.row(j).array() += step;
    minus.row(j).array() -= step;
    Eigen::MatrixXd f_plus, f_minus;
    net.mlp.Forward(net.parameters.data(), plus, &f_plus, nullptr);
    net.mlp.Forward(net.parameters.data(), minus, &f_minus, nullptr);
    for (int p = 0; p < n; ++p) {
      const Eigen::Vector2d expected =
          (f_plus.col(p) - f_minus.col(p)) / (2 * step);
      EXPECT_LT((jacobian.col(p * 2 + j) - expected).norm(),
                1e-6 * std::max(1.0, expected.norm()));
    }
  }
}

// L = sum(A .* outputs) + sum(B .* output_tangents): BackwardWithTangents with
// (A, B) is its exact gradient with respect to parameters, inputs and input
// tangents.
TEST_P(MlpTangentTest, DoubleBackwardMatchesCentralDifferences) {
  const double beta = GetParam();
  const TestNetwork net(beta);
  const int n = TestNetwork::kPoints, d = TestNetwork::kDirections;
  std::mt19937_64 random(9);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  Eigen::MatrixXd a(2, n), b(2, d * n);
  for (int i = 0; i < a.size(); ++i) a.data()[i] = uniform(random);
  for (int i = 0; i < b.size(); ++i) b.data()[i] = uniform(random);
  const auto loss = [&](const double* parameters,
                        const Eigen::MatrixXd& inputs,
                        const Eigen::MatrixXd& tangents) {
    Eigen::MatrixXd outputs, output_tangents;
    net.mlp.ForwardWithTangents(
        parameters, inputs, tangents, d, &outputs, &output_tangents, nullptr);
    return (a.array() * outputs.array()).sum() +
           (b.array() * output_tangents.array()).sum();
  };

  Mlp::Workspace workspace;
  Eigen::MatrixXd outputs, output_tangents;
  net.mlp.ForwardWithTangents(net.parameters.data(),
                              net.inputs,
                              net.tangents,
                              d,
                              &outputs,
                              &output_tangents,
                              &workspace);
  std::vector<double> parameter_gradient(net.mlp.num_parameters(), 1.0);
  Eigen::MatrixXd input_gradient, tangent_gradient;
  net.mlp.BackwardWithTangents(net.parameters.data(),
                               workspace,
                               a,
                               b,
                               parameter_gradient.data(),
                               &input_gradient,
                               &tangent_gradient);
  // The parameter gradient is added to what was there (1.0).
  Eigen::VectorXd analytic =
      Eigen::Map<Eigen::VectorXd>(parameter_gradient.data(),
                                  net.mlp.num_parameters())
          .array() -
      1.0;

  const double step = StepFor(beta);
  Eigen::VectorXd numeric_parameters(net.mlp.num_parameters());
  for (int i = 0; i < net.mlp.num_parameters(); ++i) {
    std::vector<double> plus = net.parameters, minus = net.parameters;
    plus[i] += step;
    minus[i] -= step;
    numeric_parameters[i] = (loss(plus.data(), net.inputs, net.tangents) -
                             loss(minus.data(), net.inputs, net.tangents)) /
                            (2 * step);
  }
  Eigen::MatrixXd numeric_inputs(5, n);
  for (int i = 0; i < net.inputs.size(); ++i) {
    Eigen::MatrixXd plus = net.inputs, minus = net.inputs;
    plus.data()[i] += step;
    minus.data()[i] -= step;
    numeric_inputs.data()[i] =
        (loss(net.parameters.data(), plus, net.tangents) -
         loss(net.parameters.data(), minus, net.tangents)) /
        (2 * step);
  }
  Eigen::MatrixXd numeric_tangents(net.tangents.rows(), net.tangents.cols());
  for (int i = 0; i < net.tangents.size(); ++i) {
    Eigen::MatrixXd plus = net.tangents, minus = net.tangents;
    plus.data()[i] += step;
    minus.data()[i] -= step;
    numeric_tangents.data()[i] =
        (loss(net.parameters.data(), net.inputs, plus) -
         loss(net.parameters.data(), net.inputs, minus)) /
        (2 * step);
  }
  EXPECT_LT(RelativeError(analytic, numeric_parameters), 1e-6)
      << "beta " << beta;
  EXPECT_LT(RelativeError(input_gradient, numeric_inputs), 1e-6)
      << "beta " << beta;
  EXPECT_LT(RelativeError(tangent_gradient, numeric_tangents), 1e-6)
      << "beta " << beta;
  std::cout << "beta " << beta << " relative errors: parameters "
            << RelativeError(analytic, numeric_parameters) << ", inputs "
            << RelativeError(input_gradient, numeric_inputs) << ", tangents "
            << RelativeError(tangent_gradient, numeric_tangents) << "\n";

  // Without a tangent gradient it is Backward() of a plain Forward().
  Mlp::Workspace plain_workspace;
  Eigen::MatrixXd plain_outputs;
  net.mlp.Forward(
      net.parameters.data(), net.inputs, &plain_outputs, &plain_workspace);
  std::vector<double> plain_gradient(net.mlp.num_parameters(), 0.0),
      values_gradient(net.mlp.num_parameters(), 0.0);
  Eigen::MatrixXd plain_input_gradient, values_input_gradient;
  net.mlp.Backward(net.parameters.data(),
                   plain_workspace,
                   a,
                   plain_gradient.data(),
                   &plain_input_gradient);
  net.mlp.Backward(net.parameters.data(),
                   workspace,
                   a,
                   values_gradient.data(),
                   &values_input_gradient);
  for (int i = 0; i < net.mlp.num_parameters(); ++i) {
    EXPECT_NEAR(plain_gradient[i], values_gradient[i], 1e-12);
  }
  EXPECT_LT(RelativeError(values_input_gradient, plain_input_gradient), 1e-13);
}

INSTANTIATE_TEST_SUITE_P(SoftAndProductionBeta,
                         MlpTangentTest,
                         testing::Values(5.0, 100.0));

TEST(Mlp, ChunksAndThreadsGiveTheSameResult) {
  const TestNetwork net(100.0);
  const int n = TestNetwork::kPoints, d = TestNetwork::kDirections;
  const Eigen::MatrixXd a = Eigen::MatrixXd::Random(2, n);
  const Eigen::MatrixXd b = Eigen::MatrixXd::Random(2, d * n);
  std::vector<std::vector<double>> gradients;
  std::vector<Eigen::MatrixXd> tangent_outputs, input_gradients;
  for (int threads : {1, 2}) {
    SetNumThreads(threads);
    Mlp::Workspace workspace;
    Eigen::MatrixXd outputs, output_tangents, input_gradient;
    net.mlp.ForwardWithTangents(net.parameters.data(),
                                net.inputs,
                                net.tangents,
                                d,
                                &outputs,
                                &output_tangents,
                                &workspace);
    EXPECT_EQ(static_cast<int>(workspace.chunks.size()), threads);
    std::vector<double> gradient(net.mlp.num_parameters(), 0.0);
    net.mlp.BackwardWithTangents(net.parameters.data(),
                                 workspace,
                                 a,
                                 b,
                                 gradient.data(),
                                 &input_gradient,
                                 nullptr);
    gradients.push_back(gradient);
    tangent_outputs.push_back(output_tangents);
    input_gradients.push_back(input_gradient);
  }
  SetNumThreads(0);
  EXPECT_LT(RelativeError(tangent_outputs[1], tangent_outputs[0]), 1e-13);
  EXPECT_LT(RelativeError(input_gradients[1], input_gradients[0]), 1e-13);
  for (int i = 0; i < net.mlp.num_parameters(); ++i) {
    EXPECT_NEAR(gradients[1][i], gradients[0][i], 1e-11);
  }
}

// Largest |a - b| over the largest |b|.
double ScaledMaxError(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).cwiseAbs().maxCoeff() / b.cwiseAbs().maxCoeff();
}

// Single- and double-precision passes agree to kSinglePrecisionTolerance of
// the outputs' (and the tangents') largest magnitude, on the layouts stage 2
// fits (pretrain.h's DefaultAvatarLayout: the shape network 4 x 96 with the
// skip at layer 2 and 39 + 69 inputs, the skinning network 3 x 64 with 24
// outputs; beta 100), over two chunks of points and both thread counts. The
// measured errors are ~1e-7..1e-6 (float's epsilon is 6e-8); the bound is
// also the one BENCHMARKS.md states. They must also differ (the float path
// ran).
constexpr double kSinglePrecisionTolerance = 1e-5;

TEST(Mlp, SingleAndDoublePrecisionPassesAgree) {
  struct Layout {
    int input_dim, output_dim;
    std::vector<int> widths, skips;
  };
  for (const Layout& layout : {Layout{108, 1, {96, 96, 96, 96}, {2}},
                               Layout{3, 24, {64, 64, 64}, {}}}) {
    MlpOptions options;
    options.input_dim = layout.input_dim;
    options.output_dim = layout.output_dim;
    options.hidden_widths = layout.widths;
    options.skip_layers = layout.skips;
    options.softplus_beta = 100.0;
    const Mlp mlp(options);
    std::vector<double> parameters(mlp.num_parameters());
    mlp.InitializeParameters(7, parameters.data());
    const int n = 300, d = 3;
    const Eigen::MatrixXd inputs = RandomMatrix(layout.input_dim, n, 0.5, 8);
    const Eigen::MatrixXd tangents = Mlp::IdentityTangents(d, n);
    for (int threads : {1, 2}) {
      SetNumThreads(threads);
      Eigen::MatrixXd values, single_values, gradients, single_gradients;
      mlp.ForwardWithTangents(
          parameters.data(), inputs, tangents, d, &values, &gradients, nullptr);
      mlp.ForwardWithTangents(parameters.data(),
                              inputs,
                              tangents,
                              d,
                              &single_values,
                              &single_gradients,
                              nullptr,
                              Precision::kSingle);
      Eigen::MatrixXd plain_values, single_plain_values;
      mlp.Forward(parameters.data(), inputs, &plain_values, nullptr);
      mlp.Forward(parameters.data(),
                  inputs,
                  &single_plain_values,
                  nullptr,
                  Precision::kSingle);
      const double value_error = ScaledMaxError(single_values, values);
      const double gradient_error = ScaledMaxError(single_gradients, gradients);
      const double plain_error =
          ScaledMaxError(single_plain_values, plain_values);
      std::cout << "inputs " << layout.input_dim << ", " << threads
                << " thread(s): single vs double, values " << value_error
                << ", tangents " << gradient_error << ", values only "
                << plain_error << "\n";
      EXPECT_LT(value_error, kSinglePrecisionTolerance);
      EXPECT_LT(gradient_error, kSinglePrecisionTolerance);
      EXPECT_LT(plain_error, kSinglePrecisionTolerance);
      EXPECT_GT(value_error, 0.0);
      EXPECT_GT(plain_error, 0.0);
    }
  }
  SetNumThreads(0);
}

TEST(PositionalEncoding, TangentsAndTheirBackwardMatchCentralDifferences) {
  const PositionalEncoding encoding(3, 4);
  const int n = 5;
  const Eigen::MatrixXd x = Eigen::MatrixXd::Random(3, n);
  Eigen::MatrixXd features, tangents;
  encoding.EncodeWithTangents(x, &features, &tangents);
  ASSERT_EQ(tangents.rows(), 27);
  ASSERT_EQ(tangents.cols(), 3 * n);
  const double step = 1e-6;
  for (int j = 0; j < 3; ++j) {
    Eigen::MatrixXd plus = x, minus = x;
    plus.row(j).array() += step;
    minus.row(j).array() -= step;
    Eigen::MatrixXd f_plus, f_minus;
    encoding.Encode(plus, &f_plus);
    encoding.Encode(minus, &f_minus);
    for (int p = 0; p < n; ++p) {
      const Eigen::VectorXd expected =
          (f_plus.col(p) - f_minus.col(p)) / (2 * step);
      EXPECT_LT(RelativeError(tangents.col(p * 3 + j), expected), 1e-8);
    }
  }
  const Eigen::MatrixXd a = Eigen::MatrixXd::Random(27, n);
  const Eigen::MatrixXd b = Eigen::MatrixXd::Random(27, 3 * n);
  const auto loss = [&](const Eigen::MatrixXd& at) {
    Eigen::MatrixXd f, t;
    encoding.EncodeWithTangents(at, &f, &t);
    return (a.array() * f.array()).sum() + (b.array() * t.array()).sum();
  };
  Eigen::MatrixXd analytic;
  encoding.BackwardWithTangents(x, a, b, &analytic);
  Eigen::MatrixXd numeric(3, n);
  for (int i = 0; i < x.size(); ++i) {
    Eigen::MatrixXd plus = x, minus = x;
    plus.data()[i] += step;
    minus.data()[i] -= step;
    numeric.data()[i] = (loss(plus) - loss(minus)) / (2 * step);
  }
  EXPECT_LT(RelativeError(analytic, numeric), 1e-8);
}

}  // namespace
}  // namespace pina
