#include "pina_ceres/fit/pretrain.h"

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/fit/term_objective.h"
#include "pina_ceres/util/parallel.h"
#include "tests/test_util.h"

namespace pina {
namespace {

Eigen::Matrix3Xd ToPoints(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Matrix3Xd matrix(3, points.size());
  for (size_t i = 0; i < points.size(); ++i) matrix.col(i) = points[i];
  return matrix;
}

// A few hundred L-BFGS iterations on small networks and few samples: the errors
// against the proxy body must fall well below those of the initial sphere and
// random weights, and the extracted canonical mesh must be a body-sized closed
// surface.
TEST(Pretrain, ShapeAndSkinningApproachTheProxyBody) {
  const BodyModel body = MakeDefaultBody();
  Avatar initial;
  initial.shape_options.hidden_widths = {32, 32, 32};
  initial.shape_options.skip_layers = {};
  initial.shape_options.num_frequencies = 4;
  initial.skinning_options.hidden_widths = {32, 32, 32};
  PretrainOptions options;
  options.num_near_surface_points = 1500;
  options.num_uniform_points = 500;
  options.num_eikonal_points = 500;  // Off by default; exercised here.
  options.num_skinning_points = 1000;
  options.num_evaluation_points = 1000;
  options.max_iterations = 150;
  options.time_limit_seconds =
      1e6;  // The iteration count decides: deterministic.
  int calls = 0;
  const PretrainResult result = PretrainAvatar(
      body, initial, options, [&](const PretrainIteration&) { ++calls; });
  EXPECT_EQ(calls, static_cast<int>(result.iterations.size()));
  ASSERT_GT(result.iterations.size(), 100u) << result.solver_report;
  EXPECT_EQ(result.iterations.front().problem, "skinning");
  EXPECT_EQ(result.iterations.back().problem, "shape");
  EXPECT_LT(result.final_errors.near_surface_sdf_rms,
            0.25 * result.initial_errors.near_surface_sdf_rms)
      << result.solver_report;
  EXPECT_LT(result.final_errors.near_surface_sdf_rms, 0.05);
  EXPECT_LT(result.final_errors.skinning_l1,
            0.5 * result.initial_errors.skinning_l1);
  // The KL loss does not leave points on a wrong bone: the squared loss
  // plateaus at ~0.2 on this body (BENCHMARKS.md), the KL loss reaches ~0.06
  // here.
  EXPECT_LT(result.final_errors.skinning_l1, 0.1);
  ASSERT_EQ(result.solves.size(), 2u);
  EXPECT_EQ(result.solves[0].problem, "skinning");
  EXPECT_EQ(result.solves[1].problem, "shape");
  for (const PretrainSolveStats& solve : result.solves) {
    EXPECT_EQ(solve.iterations, options.max_iterations + 1) << solve.problem;
    EXPECT_LT(solve.final_cost, 0.1 * solve.initial_cost) << solve.problem;
  }
  printf("sdf rms %g -> %g, skinning %g -> %g, %zu iterations\n",
         result.initial_errors.near_surface_sdf_rms,
         result.final_errors.near_surface_sdf_rms,
         result.initial_errors.skinning_l1,
         result.final_errors.skinning_l1,
         result.iterations.size());

  const TriangleMesh body_mesh =
      CanonicalBodyMesh(body, initial.betas, initial.canonical_pose);
  Eigen::Vector3d body_min, body_max;
  body_mesh.BoundingBox(&body_min, &body_max);
  const Eigen::Vector3d padding = Eigen::Vector3d::Constant(0.05);
  const TriangleMesh mesh = ExtractCanonicalMesh(
      result.avatar, body_min - padding, body_max + padding, 48);
  ASSERT_GT(mesh.faces.size(), 100u);
  Eigen::Vector3d mesh_min, mesh_max;
  mesh.BoundingBox(&mesh_min, &mesh_max);
  EXPECT_LT((mesh_min - body_min).cwiseAbs().maxCoeff(), 0.1);
  EXPECT_LT((mesh_max - body_max).cwiseAbs().maxCoeff(), 0.1);

  // Stage 1 teaches no pose dependence: the pretrained shape is the same
  // under the canonical pose's conditioning and a walking pose's.
  ASSERT_TRUE(result.avatar.shape_options.pose_conditioning);
  const Eigen::Matrix3Xd points = ToPoints(body_mesh.vertices);
  const Eigen::VectorXd at_canonical =
      EvaluateAvatarSdf(result.avatar, points, initial.canonical_pose);
  const Eigen::VectorXd at_walk = EvaluateAvatarSdf(
      result.avatar, points, MakeProceduralMotion("walk", 10).poses[3]);
  EXPECT_LT((at_canonical - at_walk).cwiseAbs().maxCoeff(), 1e-12);
}

// Random distributions over the bones (columns sum to 1).
Eigen::MatrixXd RandomDistributions(int bones, int count, uint64_t seed) {
  Eigen::MatrixXd weights =
      RandomMatrix(bones, count, 1.5, seed).array().exp().matrix();
  weights.array().rowwise() /= weights.colwise().sum().array();
  return weights;
}

// The KL term's training gradient (through TermObjective) against central
// differences of its cost, with the networks' softplus beta of 100 and a
// smoother 10 (the finite-difference step must resolve the curvature).
TEST(SkinningKlTerm, GradientMatchesCentralDifferences) {
  for (double beta : {10.0, 100.0}) {
    SkinningNetworkOptions network_options;
    network_options.hidden_widths = {8, 8};
    network_options.softplus_beta = beta;
    const SkinningNetwork network(network_options);
    Eigen::VectorXd parameters(network.num_parameters());
    network.Initialize(3, parameters.data());
    const Eigen::Matrix3Xd points = 0.3 * RandomMatrix(3, 20, 1.0, 4);
    const SkinningKlTerm term(
        &network, points, RandomDistributions(24, 20, 5), 1.7);
    TermObjective objective({network.num_parameters()});
    objective.AddTerm("kl", &term, {0});
    double cost = 0.0;
    Eigen::VectorXd gradient(network.num_parameters());
    ASSERT_TRUE(objective.Evaluate(parameters.data(), &cost, gradient.data()));
    EXPECT_GT(cost, 0.0);
    const Eigen::MatrixXd numeric = NumericJacobian(
        [&](const Eigen::VectorXd& x) {
          double value = 0.0;
          EXPECT_TRUE(objective.Evaluate(x.data(), &value, nullptr));
          return Eigen::VectorXd::Constant(1, value);
        },
        parameters,
        beta > 50 ? 1e-7 : 1e-6);
    EXPECT_LT(RelativeError(gradient.transpose(), numeric), 1e-5)
        << "beta " << beta;
  }
}

// r = weight sqrt(2 KL): zero where the targets are the network's own
// weights, and 1/2 r^2 = weight^2 KL otherwise.
TEST(SkinningKlTerm, ResidualIsScaledRootOfKl) {
  SkinningNetworkOptions network_options;
  network_options.hidden_widths = {8, 8};
  const SkinningNetwork network(network_options);
  std::vector<double> parameters(network.num_parameters());
  network.Initialize(6, parameters.data());
  const Eigen::Matrix3Xd points = 0.3 * RandomMatrix(3, 10, 1.0, 7);
  Eigen::MatrixXd own;
  network.Weights(parameters.data(), points, &own, nullptr);
  const double* blocks[] = {parameters.data()};
  Eigen::VectorXd residuals(10);
  const SkinningKlTerm perfect(&network, points, own, 2.0);
  ASSERT_TRUE(
      perfect.Evaluate(blocks, 0, 10, residuals.data(), nullptr, nullptr));
  EXPECT_LT(residuals.cwiseAbs().maxCoeff(), 1e-6);
  const Eigen::MatrixXd target = RandomDistributions(24, 10, 8);
  const SkinningKlTerm term(&network, points, target, 2.0);
  ASSERT_TRUE(term.Evaluate(blocks, 0, 10, residuals.data(), nullptr, nullptr));
  for (int s = 0; s < 10; ++s) {
    double kl = 0.0;
    for (int b = 0; b < 24; ++b) {
      kl += target(b, s) * std::log(target(b, s) / own(b, s));
    }
    EXPECT_NEAR(0.5 * residuals[s] * residuals[s], 4.0 * kl, 1e-9 * (1 + kl));
  }
}

// Solving the two problems at the same time on two threads gives exactly the
// networks of solving them one after the other single-threaded (the problems
// are independent and each runs single-threaded either way), and the thread
// settings are put back.
TEST(Pretrain, ConcurrentSolvesMatchSequentialOnes) {
  const BodyModel body = MakeDefaultBody();
  Avatar initial;
  initial.shape_options.hidden_widths = {16, 16};
  initial.shape_options.skip_layers = {};
  initial.shape_options.num_frequencies = 2;
  initial.skinning_options.hidden_widths = {16, 16};
  PretrainOptions options;
  options.num_near_surface_points = 400;
  options.num_uniform_points = 100;
  options.num_skinning_points = 300;
  options.num_evaluation_points = 200;
  options.max_iterations = 30;
  options.time_limit_seconds = 1e6;
  const int eigen_threads = Eigen::nbThreads();
  SetNumThreads(2);
  options.concurrent_solves = true;
  const PretrainResult concurrent = PretrainAvatar(body, initial, options);
  EXPECT_EQ(NumThreads(), 2);
  EXPECT_EQ(Eigen::nbThreads(), eigen_threads);
  SetNumThreads(1);
  Eigen::setNbThreads(1);
  options.concurrent_solves = false;
  const PretrainResult sequential = PretrainAvatar(body, initial, options);
  SetNumThreads(0);
  Eigen::setNbThreads(eigen_threads);
  EXPECT_EQ(concurrent.avatar.shape_parameters,
            sequential.avatar.shape_parameters);
  EXPECT_EQ(concurrent.avatar.skinning_parameters,
            sequential.avatar.skinning_parameters);
  ASSERT_EQ(concurrent.iterations.size(), sequential.iterations.size());
  for (size_t i = 0; i < concurrent.iterations.size(); ++i) {
    EXPECT_EQ(concurrent.iterations[i].problem,
              sequential.iterations[i].problem);
    EXPECT_EQ(concurrent.iterations[i].cost, sequential.iterations[i].cost);
  }
}

}  // namespace
}  // namespace pina
