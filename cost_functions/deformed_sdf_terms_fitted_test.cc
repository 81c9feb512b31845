// The deformed-space terms (cost_functions/deformed_sdf_terms.h) on a skinning
// network fitted to the default body's skinning weights (a few hundred L-BFGS
// iterations of SkinningWeightTerm through fit/term_objective.h, a test
// dependency of this module), at deformed points made by forward-skinning
// canonical body-surface points with a modest pose: the roots are found, every
// block's Jacobian matches central differences, batched ranges equal single
// samples, the training path (TermObjective) equals a ceres::Problem of the
// same terms, and the search on a grid sampled from the network finds the
// network's roots.
#include <ceres/ceres.h>
#include <ceres/gradient_problem.h>
#include <ceres/gradient_problem_solver.h>
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>
#include <vector>

#include "cost_functions/canonical_terms.h"
#include "cost_functions/deformed_sdf_terms.h"
#include "cost_functions/residual_term_cost_function.h"
#include "pina_ceres/body/default_body.h"
#include "pina_ceres/deform/forward_skinning.h"
#include "pina_ceres/deform/network_skinning_field.h"
#include "pina_ceres/fit/pretrain.h"
#include "pina_ceres/fit/term_objective.h"
#include "pina_ceres/util/parallel.h"
#include "tests/test_util.h"

namespace pina {
namespace {

// Central-difference step and tolerance (the issue asks for relative errors
// <= 1e-6 per block).
constexpr double kStep = 1e-6;
constexpr double kTolerance = 1e-6;
constexpr int kNumPoints = 40;

// Everything the tests share, built once: the body, a fitted skinning network,
// a perturbed geometric shape network and the deformed points.
struct Scene {
  BodyModel body = MakeDefaultBody();
  BodyPoser poser{body, Eigen::VectorXd()};
  CanonicalSkeleton skeleton{poser};
  ShapeNetwork shape{ShapeOptions()};
  SkinningNetwork skinning{SkinningOptions()};
  std::vector<double> shape_parameters;
  std::vector<double> skinning_parameters;
  double initial_skinning_l1 = 0.0, fitted_skinning_l1 = 0.0;
  PoseVector pose;
  Eigen::Vector3d translation{0.05, 0.9, 2.5};
  Eigen::Matrix3Xd canonical;  // 3 x kNumPoints, on the body surface.
  Eigen::Matrix3Xd deformed;   // Their images under the fitted network.
  Eigen::Matrix3Xd normals;    // Observed normals (the body's, posed roughly).
  DeformedAvatarModel model;

  static ShapeNetworkOptions ShapeOptions() {
    ShapeNetworkOptions options;
    options.hidden_widths = {16, 16};
    options.skip_layers = {};
    options.num_frequencies = 2;
    options.softplus_beta = 5.0;  // Low curvature: strict central differences.
    return options;
  }
  static SkinningNetworkOptions SkinningOptions() {
    SkinningNetworkOptions options;
    options.hidden_widths = {16, 16};
    options.softplus_beta = 5.0;
    return options;
  }

  // Mean over `points` of sum_b |w_b - target_b|.
  double SkinningL1(const Eigen::MatrixXd& points,
                    const Eigen::MatrixXd& targets) const {
    Eigen::MatrixXd weights;
    skinning.Weights(skinning_parameters.data(), points, &weights, nullptr);
    return (weights - targets).cwiseAbs().colwise().sum().mean();
  }

  Scene() {
    const TriangleMesh mesh =
        CanonicalBodyMesh(body, Eigen::VectorXd(), DaPose());
    const int num_vertices = mesh.num_vertices();
    // Fit the skinning network to the body's vertex weights.
    const int fit_stride = 12;
    const int num_fit = (num_vertices + fit_stride - 1) / fit_stride;
    Eigen::Matrix3Xd fit_points(3, num_fit);
    Eigen::MatrixXd fit_weights(kNumJoints, num_fit);
    for (int k = 0; k < num_fit; ++k) {
      fit_points.col(k) = mesh.vertices[k * fit_stride];
      fit_weights.col(k) =
          body.skinning_weights.row(k * fit_stride).transpose();
    }
    skinning_parameters.resize(skinning.num_parameters());
    skinning.Initialize(1, skinning_parameters.data());
    initial_skinning_l1 = SkinningL1(fit_points, fit_weights);
    const SkinningWeightTerm term(&skinning, fit_points, fit_weights, 1.0);
    auto* objective = new TermObjective({skinning.num_parameters()});
    objective->AddTerm("skinning", &term, {0});
    const ceres::GradientProblem problem(objective);  // Owns the objective.
    ceres::GradientProblemSolver::Options options;
    options.max_num_iterations = 200;
    options.function_tolerance = 1e-15;
    options.gradient_tolerance = 1e-15;
    options.parameter_tolerance = 1e-15;
    options.logging_type = ceres::SILENT;
    ceres::GradientProblemSolver::Summary summary;
    ceres::Solve(options, problem, skinning_parameters.data(), &summary);
    fitted_skinning_l1 = SkinningL1(fit_points, fit_weights);

    shape_parameters.resize(shape.num_parameters());
    shape.InitializeGeometric(0.4, 2, shape_parameters.data());
    // Geometric initialisation zeroes the pose and encoding weights: perturb
    // all of them so that every path carries a derivative.
    const Eigen::MatrixXd noise =
        RandomMatrix(shape.num_parameters(), 1, 0.1, 3);
    for (int i = 0; i < shape.num_parameters(); ++i) {
      shape_parameters[i] += noise(i);
    }

    std::mt19937 random(4);
    std::normal_distribution<double> angle(0.0, 0.15);
    pose = DaPose();
    for (int p = 0; p < kNumPoseParameters; ++p) pose[p] += angle(random);

    // Canonical surface points spread over the body, 1 cm off the surface
    // either way.
    std::vector<Eigen::Vector3d> vertex_normals = mesh.vertex_normals;
    if (vertex_normals.size() != mesh.vertices.size()) {
      TriangleMesh with_normals = mesh;
      with_normals.ComputeVertexNormals();
      vertex_normals = with_normals.vertex_normals;
    }
    canonical.resize(3, kNumPoints);
    Eigen::Matrix3Xd canonical_normals(3, kNumPoints);
    for (int k = 0; k < kNumPoints; ++k) {
      const int v = (k * 7919) % num_vertices;
      const double offset = (k % 2 == 0 ? 1.0 : -1.0) * 0.01;
      canonical.col(k) = mesh.vertices[v] + offset * vertex_normals[v];
      canonical_normals.col(k) = vertex_normals[v];
    }
    const NetworkSkinningField field(skinning, skinning_parameters.data());
    const BoneTransforms<double> bones = skeleton.Bones(pose, translation);
    const FieldSkinning forward(field, bones);
    Matrix9Xd rotations;
    Eigen::Matrix3Xd images;
    forward.Deform(canonical, &images, nullptr, &rotations);
    deformed = images;
    normals.resize(3, kNumPoints);
    for (int k = 0; k < kNumPoints; ++k) {
      normals.col(k) =
          (Eigen::Map<const Eigen::Matrix3d>(rotations.col(k).data()) *
           canonical_normals.col(k))
              .normalized();
    }

    model.shape = &shape;
    model.skinning = &skinning;
    model.skeleton = &skeleton;
    // Candidates leaving the body box are dropped at once (the recommended
    // setting; it also keeps the many evaluations of the checks fast).
    Eigen::MatrixXd vertices(num_vertices, 3);
    for (int v = 0; v < num_vertices; ++v) {
      vertices.row(v) = mesh.vertices[v].transpose();
    }
    model.search.canonical_box = ScaledBoundingBox(vertices, 1.2);
  }

  std::vector<double*> Blocks() {
    return {shape_parameters.data(),
            skinning_parameters.data(),
            pose.data(),
            translation.data()};
  }
};

Scene& GetScene() {
  static Scene* scene = new Scene();
  return *scene;
}

// The residuals of samples [0, num_samples) of `term` and the gradients of
// sum_k weights[k] r_k with respect to each of its parameter blocks.
struct WeightedEvaluation {
  Eigen::VectorXd residuals;
  std::vector<Eigen::VectorXd> gradients;
};
WeightedEvaluation EvaluateWeighted(const ResidualTerm& term,
                                    const std::vector<double*>& blocks,
                                    int num_samples,
                                    const Eigen::VectorXd& weights) {
  WeightedEvaluation evaluation;
  evaluation.residuals.resize(num_samples);
  std::vector<double*> gradients;
  for (int size : term.parameter_block_sizes()) {
    evaluation.gradients.push_back(Eigen::VectorXd::Zero(size));
  }
  for (Eigen::VectorXd& gradient : evaluation.gradients) {
    gradients.push_back(gradient.data());
  }
  EXPECT_TRUE(term.Evaluate(blocks.data(),
                            0,
                            num_samples,
                            evaluation.residuals.data(),
                            weights.data(),
                            gradients.data()));
  return evaluation;
}

// Samples of `term` whose point has a root, in order.
std::vector<int> SamplesWithRoots(const ResidualTerm& term,
                                  std::vector<double*> blocks,
                                  const std::function<int()>& without_root) {
  std::vector<int> samples;
  std::vector<double> r(term.residuals_per_sample());
  for (int s = 0; s < term.num_samples(); ++s) {
    EXPECT_TRUE(
        term.Evaluate(blocks.data(), s, s + 1, r.data(), nullptr, nullptr));
    if (without_root() == 0) samples.push_back(s);
  }
  return samples;
}

TEST(DeformedSdfTermsOnFittedSkinning, SkinningFitApproachesTheBody) {
  Scene& scene = GetScene();
  printf("skinning L1 %.3f -> %.3f\n",
         scene.initial_skinning_l1,
         scene.fitted_skinning_l1);
  EXPECT_LT(scene.fitted_skinning_l1, 0.5 * scene.initial_skinning_l1);
}

TEST(DeformedSdfTermsOnFittedSkinning, RootsAreFoundForBodyPoints) {
  Scene& scene = GetScene();
  const OnSurfaceSdfTerm term(scene.model, scene.deformed, 1.0);
  const std::vector<double*> blocks = scene.Blocks();
  Eigen::VectorXd r(kNumPoints);
  ASSERT_TRUE(
      term.Evaluate(blocks.data(), 0, kNumPoints, r.data(), nullptr, nullptr));
  printf("%d of %d points without root\n", term.num_without_root(), kNumPoints);
  // Each point has a root by construction; Broyden from the 9 training bones
  // may miss a few in blend zones.
  EXPECT_LE(term.num_without_root(), kNumPoints / 10);
  // A root's SDF is at most that of the constructed preimage (minimum-SDF
  // choice; up to 1e-4, as the choice is made among Broyden's roots, accurate
  // to 1e-5 m, before the Newton refinement), and where the root is that
  // preimage the two agree to rounding.
  Eigen::MatrixXd values;
  scene.shape.Values(scene.shape_parameters.data(),
                     scene.canonical,
                     scene.pose.tail<kBodyPoseDim>(),
                     &values,
                     nullptr);
  int equal = 0;
  for (int k = 0; k < kNumPoints; ++k) {
    if (r[k] == 0.0) continue;
    EXPECT_LE(r[k], values(0, k) + 1e-4) << "point " << k;
    if (std::abs(r[k] - values(0, k)) < 1e-9) ++equal;
  }
  printf("%d of %d roots are the constructed preimage\n", equal, kNumPoints);
  EXPECT_GE(equal, kNumPoints / 2);
}

// Runs parallel loops on one thread while in scope. The central differences
// evaluate single samples thousands of times: one work item per loop, where a
// thread team only adds fork/join waits (seconds in total when the cores are
// shared with other processes).
class ScopedSingleThread {
 public:
  ScopedSingleThread() : saved_(NumThreads()) { SetNumThreads(1); }
  ~ScopedSingleThread() { SetNumThreads(saved_); }

 private:
  int saved_;
};

void CheckTerm(const char* name,
               const ResidualTerm& term,
               const std::function<int()>& without_root) {
  Scene& scene = GetScene();
  const std::vector<int> samples =
      SamplesWithRoots(term, scene.Blocks(), without_root);
  ASSERT_GE(samples.size(), 1u);
  const ScopedSingleThread single_thread;
  double worst = 0.0;
  // One sample per term here: cost_functions/deformed_sdf_terms_test.cc checks
  // more on the cheaper constructed field.
  for (int sample : {samples[samples.size() / 2]}) {
    const ResidualTermCostFunction cost(&term, sample);
    worst = std::max(worst,
                     ExpectJacobiansMatchCentralDifferences(
                         cost, scene.Blocks(), kStep, kTolerance));
  }
  printf(
      "%s: worst relative Jacobian error %.3g (step %g)\n", name, worst, kStep);
}

TEST(DeformedSdfTermsOnFittedSkinning, OnSurfaceJacobians) {
  Scene& scene = GetScene();
  const OnSurfaceSdfTerm term(scene.model, scene.deformed, 2.0);
  CheckTerm("OnSurfaceSdfTerm", term, [&] { return term.num_without_root(); });
}

TEST(DeformedSdfTermsOnFittedSkinning, OffSurfaceJacobians) {
  Scene& scene = GetScene();
  const OffSurfaceSdfTerm term(
      scene.model, scene.deformed, RandomMatrix(kNumPoints, 1, 0.05, 5), 0.5);
  CheckTerm("OffSurfaceSdfTerm", term, [&] { return term.num_without_root(); });
}

TEST(DeformedSdfTermsOnFittedSkinning, NormalJacobians) {
  Scene& scene = GetScene();
  const SurfaceNormalTerm term(scene.model, scene.deformed, scene.normals, 0.3);
  CheckTerm("SurfaceNormalTerm", term, [&] { return term.num_without_root(); });
}

// The whole range in one call equals the samples one at a time (residuals and
// VJP with random weights).
TEST(DeformedSdfTermsOnFittedSkinning, BatchedRangeMatchesSingleSamples) {
  Scene& scene = GetScene();
  const SurfaceNormalTerm normal_term(
      scene.model, scene.deformed, scene.normals, 1.0);
  const OnSurfaceSdfTerm sdf_term(scene.model, scene.deformed, 1.0);
  const std::vector<double*> blocks = scene.Blocks();
  for (const ResidualTerm* term :
       std::vector<const ResidualTerm*>{&sdf_term, &normal_term}) {
    const int rows = term->residuals_per_sample();
    const int n = term->num_samples();
    const std::vector<int>& sizes = term->parameter_block_sizes();
    const Eigen::VectorXd weights = RandomMatrix(n * rows, 1, 1.0, 6);
    Eigen::VectorXd batched(n * rows), single(n * rows);
    std::vector<Eigen::VectorXd> batched_gradients, summed;
    std::vector<double*> pointers, summed_pointers;
    for (int size : sizes) {
      batched_gradients.push_back(Eigen::VectorXd::Zero(size));
      summed.push_back(Eigen::VectorXd::Zero(size));
    }
    for (auto& g : batched_gradients) pointers.push_back(g.data());
    for (auto& g : summed) summed_pointers.push_back(g.data());
    ASSERT_TRUE(term->Evaluate(
        blocks.data(), 0, n, batched.data(), weights.data(), pointers.data()));
    for (int s = 0; s < n; ++s) {
      ASSERT_TRUE(term->Evaluate(blocks.data(),
                                 s,
                                 s + 1,
                                 single.data() + s * rows,
                                 weights.data() + s * rows,
                                 summed_pointers.data()));
    }
    EXPECT_LT((batched - single).norm(), 1e-11 * (1.0 + single.norm()));
    for (size_t b = 0; b < sizes.size(); ++b) {
      EXPECT_GT(summed[b].norm(), 0.0) << "block " << b;
      EXPECT_LT(RelativeError(batched_gradients[b], summed[b]), 1e-10)
          << "block " << b;
    }
  }
}

// The training path (TermObjective, batched VJPs) and a ceres::Problem of
// per-sample ResidualTermCostFunctions with the same losses agree in cost and
// gradient over all four blocks, for the three deformed terms together.
TEST(DeformedSdfTermsOnFittedSkinning, TrainingPathEqualsCeresProblem) {
  Scene& scene = GetScene();
  const OnSurfaceSdfTerm on_surface(scene.model, scene.deformed, 1.0);
  const OffSurfaceSdfTerm off_surface(
      scene.model, scene.deformed, RandomMatrix(kNumPoints, 1, 0.05, 7), 0.5);
  const SurfaceNormalTerm normal(
      scene.model, scene.deformed, scene.normals, 0.3);
  const std::vector<int>& sizes = on_surface.parameter_block_sizes();
  TermObjective objective(sizes);
  const ceres::SoftLOneLoss soft_l1(0.01);
  objective.AddTerm("on_surface", &on_surface, {0, 1, 2, 3}, &soft_l1);
  objective.AddTerm("off_surface", &off_surface, {0, 1, 2, 3});
  objective.AddTerm("normal", &normal, {0, 1, 2, 3});

  const std::vector<double*> scene_blocks = scene.Blocks();
  std::vector<double> x;
  for (int b = 0; b < 4; ++b) {
    x.insert(x.end(), scene_blocks[b], scene_blocks[b] + sizes[b]);
  }
  ASSERT_EQ(static_cast<int>(x.size()), objective.NumParameters());
  double cost = 0.0;
  Eigen::VectorXd gradient(x.size());
  ASSERT_TRUE(objective.Evaluate(x.data(), &cost, gradient.data()));

  std::vector<double*> blocks;
  for (int b = 0; b < 4; ++b)
    blocks.push_back(x.data() + objective.block_offset(b));
  ceres::Problem::Options options;
  options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(options);
  for (int s = 0; s < kNumPoints; ++s) {
    problem.AddResidualBlock(new ResidualTermCostFunction(&on_surface, s),
                             const_cast<ceres::SoftLOneLoss*>(&soft_l1),
                             blocks);
    problem.AddResidualBlock(
        new ResidualTermCostFunction(&off_surface, s), nullptr, blocks);
    problem.AddResidualBlock(
        new ResidualTermCostFunction(&normal, s), nullptr, blocks);
  }
  double problem_cost = 0.0;
  std::vector<double> problem_gradient;
  ceres::Problem::EvaluateOptions evaluate_options;
  evaluate_options.parameter_blocks = blocks;  // The objective's order.
  ASSERT_TRUE(problem.Evaluate(
      evaluate_options, &problem_cost, nullptr, &problem_gradient, nullptr));
  ASSERT_EQ(problem_gradient.size(), x.size());
  EXPECT_GT(cost, 0.0);
  EXPECT_NEAR(cost, problem_cost, 1e-9 * problem_cost);
  const Eigen::Map<const Eigen::VectorXd> expected(problem_gradient.data(),
                                                   problem_gradient.size());
  for (int b = 0; b < 4; ++b) {
    const auto block = gradient.segment(objective.block_offset(b), sizes[b]);
    const auto expected_block =
        expected.segment(objective.block_offset(b), sizes[b]);
    EXPECT_GT(expected_block.norm(), 0.0) << "block " << b;
    EXPECT_LT((block - expected_block).norm(), 1e-9 * expected.norm())
        << "block " << b;
  }
}

// Broyden on a voxel grid sampled from the network, then Newton on the
// network, finds the network's own roots: the same residuals and the same
// VJP as the search on the network, for the points both find; the grid is
// sampled once per skinning-parameter vector.
TEST(DeformedSdfTermsOnFittedSkinning, GridSearchFindsTheNetworkRoots) {
  Scene& scene = GetScene();
  DeformedAvatarModel grid_model = scene.model;
  auto cache = std::make_shared<NetworkSkinningGridCache>(
      scene.model.search.canonical_box);
  grid_model.search_grid = cache;
  grid_model.newton_steps = 4;
  const OnSurfaceSdfTerm network_term(scene.model, scene.deformed, 1.0);
  const OnSurfaceSdfTerm grid_term(grid_model, scene.deformed, 1.0);
  std::vector<double*> blocks = scene.Blocks();
  Eigen::VectorXd network_r(kNumPoints), grid_r(kNumPoints);
  ASSERT_TRUE(network_term.Evaluate(
      blocks.data(), 0, kNumPoints, network_r.data(), nullptr, nullptr));
  ASSERT_TRUE(grid_term.Evaluate(
      blocks.data(), 0, kNumPoints, grid_r.data(), nullptr, nullptr));
  EXPECT_EQ(cache->num_samplings(), 1);
  printf("without root: network search %d, grid search %d of %d\n",
         network_term.num_without_root(),
         grid_term.num_without_root(),
         kNumPoints);
  EXPECT_LE(grid_term.num_without_root(), kNumPoints / 10);
  // Points whose residuals agree (the same root chosen), weighted 1 below.
  Eigen::VectorXd weights = Eigen::VectorXd::Zero(kNumPoints);
  int both = 0, same = 0;
  for (int k = 0; k < kNumPoints; ++k) {
    if (network_r[k] == 0.0 || grid_r[k] == 0.0) continue;
    ++both;
    if (std::abs(network_r[k] - grid_r[k]) < 1e-9) {
      ++same;
      weights[k] = 1.0;
    }
  }
  printf("%d of %d points with both roots have the same root\n", same, both);
  EXPECT_GE(same, both * 9 / 10);
  const std::vector<Eigen::VectorXd> network_g =
      EvaluateWeighted(network_term, blocks, kNumPoints, weights).gradients;
  const std::vector<Eigen::VectorXd> grid_g =
      EvaluateWeighted(grid_term, blocks, kNumPoints, weights).gradients;
  EXPECT_EQ(cache->num_samplings(), 1);  // Same parameters: no resampling.
  for (int b = 0; b < 4; ++b) {
    EXPECT_GT(network_g[b].norm(), 0.0) << "block " << b;
    EXPECT_LT(RelativeError(grid_g[b], network_g[b]), 1e-7) << "block " << b;
  }
  // New skinning weights: the grid follows.
  std::vector<double> moved = scene.skinning_parameters;
  moved[0] += 1e-3;
  blocks[1] = moved.data();
  ASSERT_TRUE(grid_term.Evaluate(
      blocks.data(), 0, kNumPoints, grid_r.data(), nullptr, nullptr));
  EXPECT_EQ(cache->num_samplings(), 2);
}

// The terms of one frame, and all ranges of a term, share one blending of the
// grid with the frame's bones; another pose is blended anew. The residuals are
// those of a term that blends by itself (a fresh cache).
TEST(DeformedSdfTermsOnFittedSkinning, TermsOfOneFrameShareOneBlending) {
  Scene& scene = GetScene();
  DeformedAvatarModel grid_model = scene.model;
  auto cache = std::make_shared<NetworkSkinningGridCache>(
      scene.model.search.canonical_box);
  grid_model.search_grid = cache;
  grid_model.newton_steps = 4;
  const OnSurfaceSdfTerm surface(grid_model, scene.deformed, 1.0);
  const OffSurfaceSdfTerm off_surface(
      grid_model, scene.deformed, Eigen::VectorXd::Zero(kNumPoints), 1.0);
  std::vector<double*> blocks = scene.Blocks();
  Eigen::VectorXd surface_r(kNumPoints), off_r(kNumPoints);
  ASSERT_TRUE(surface.Evaluate(
      blocks.data(), 0, kNumPoints, surface_r.data(), nullptr, nullptr));
  const int half = kNumPoints / 2;
  ASSERT_TRUE(off_surface.Evaluate(
      blocks.data(), 0, half, off_r.data(), nullptr, nullptr));
  ASSERT_TRUE(off_surface.Evaluate(
      blocks.data(), half, kNumPoints, off_r.data() + half, nullptr, nullptr));
  EXPECT_EQ(cache->num_blendings(), 1);
  EXPECT_EQ(cache->num_samplings(), 1);

  DeformedAvatarModel own_model = grid_model;
  own_model.search_grid = std::make_shared<NetworkSkinningGridCache>(
      scene.model.search.canonical_box);
  const OnSurfaceSdfTerm own(own_model, scene.deformed, 1.0);
  Eigen::VectorXd own_r(kNumPoints);
  ASSERT_TRUE(own.Evaluate(
      blocks.data(), 0, kNumPoints, own_r.data(), nullptr, nullptr));
  EXPECT_EQ((surface_r - own_r).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((off_r - own_r).cwiseAbs().maxCoeff(), 0.0);

  PoseVector other_pose = scene.pose;
  other_pose[5] += 0.05;
  blocks[2] = other_pose.data();
  ASSERT_TRUE(surface.Evaluate(
      blocks.data(), 0, kNumPoints, surface_r.data(), nullptr, nullptr));
  EXPECT_EQ(cache->num_blendings(), 2);
}

// The candidates scored in single precision (the default) give the roots
// the double scoring does: the same residuals and VJPs, on the grid search as
// on the network search.
TEST(DeformedSdfTermsOnFittedSkinning,
     SinglePrecisionScoringChoosesTheSameRoots) {
  Scene& scene = GetScene();
  for (bool grid : {false, true}) {
    DeformedAvatarModel single = scene.model;
    if (grid) {
      single.search_grid = std::make_shared<NetworkSkinningGridCache>(
          scene.model.search.canonical_box);
    }
    single.newton_steps = 4;
    single.single_precision_search = true;
    DeformedAvatarModel double_model = single;
    double_model.single_precision_search = false;
    const OnSurfaceSdfTerm single_term(single, scene.deformed, 1.0);
    const OnSurfaceSdfTerm double_term(double_model, scene.deformed, 1.0);
    const std::vector<double*> blocks = scene.Blocks();
    const Eigen::VectorXd weights = Eigen::VectorXd::Ones(kNumPoints);
    const WeightedEvaluation single_e =
        EvaluateWeighted(single_term, blocks, kNumPoints, weights);
    const WeightedEvaluation double_e =
        EvaluateWeighted(double_term, blocks, kNumPoints, weights);
    const std::vector<Eigen::VectorXd>& single_g = single_e.gradients;
    const std::vector<Eigen::VectorXd>& double_g = double_e.gradients;
    EXPECT_EQ(single_term.num_without_root(), double_term.num_without_root());
    const double residual_error =
        (single_e.residuals - double_e.residuals).cwiseAbs().maxCoeff();
    printf("grid %d: largest residual difference %g\n", grid, residual_error);
    EXPECT_LT(residual_error, 1e-12);
    for (int b = 0; b < 4; ++b) {
      EXPECT_GT(double_g[b].norm(), 0.0) << "block " << b;
      EXPECT_LT(RelativeError(single_g[b], double_g[b]), 1e-10)
          << "block " << b;
    }
  }
}

}  // namespace
}  // namespace pina
