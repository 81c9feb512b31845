// Tests of the deformed-space terms on small networks and the default body's
// skeleton: Jacobians of every block against central differences, exact values
// for a skinning field with constant weights (where the root is known in closed
// form), samples without roots, and batched ranges against single samples.
//
// The skinning network here is constructed, not trained: He-initialised with
// unit-scale logits plus a bias towards a few bones, a smooth field under which
// LBS stays invertible. Deformed points are canonical points skinned forward
// with it, so each has a root by construction.
// (deformed_sdf_terms_fitted_test.cc repeats the checks with a network fitted
// to the body's weights on points near the body surface.)
#include "cost_functions/deformed_sdf_terms.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>
#include <vector>

#include "cost_functions/residual_term_cost_function.h"
#include "pina_ceres/body/default_body.h"
#include "pina_ceres/deform/forward_skinning.h"
#include "pina_ceres/deform/network_skinning_field.h"
#include "pina_ceres/util/parallel.h"
#include "tests/test_util.h"

namespace pina {
namespace {

// Central-difference step and tolerance of the Jacobian checks (the issue's
// requirement is a relative error <= 1e-6).
constexpr double kStep = 1e-6;
constexpr double kTolerance = 1e-6;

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

ShapeNetworkOptions SmallShapeOptions() {
  ShapeNetworkOptions options;
  options.hidden_widths = {16, 16};
  options.skip_layers = {};
  options.num_frequencies = 2;
  options.pose_conditioning = true;
  // beta = 5 keeps the curvature low enough for strict central differences.
  options.softplus_beta = 5.0;
  return options;
}

SkinningNetworkOptions SmallSkinningOptions() {
  SkinningNetworkOptions options;
  options.hidden_widths = {16, 16};
  options.softplus_beta = 5.0;
  return options;
}

class DeformedSdfTermsTest : public testing::Test {
 protected:
  DeformedSdfTermsTest()
      : shape_(SmallShapeOptions()),
        skinning_(SmallSkinningOptions()),
        skeleton_(kSmplParents, DefaultBodyRestJoints()) {
    shape_parameters_.resize(shape_.num_parameters());
    shape_.InitializeGeometric(0.4, 1, shape_parameters_.data());
    // Geometric initialisation leaves the pose and positional-encoding weights
    // at zero; perturb everything so that every path carries a derivative.
    const Eigen::MatrixXd noise =
        RandomMatrix(shape_.num_parameters(), 1, 0.1, 2);
    for (int i = 0; i < shape_.num_parameters(); ++i) {
      shape_parameters_[i] += noise(i);
    }
    skinning_parameters_.resize(skinning_.num_parameters());
    skinning_.Initialize(3, skinning_parameters_.data());
    // Output biases (in logit units, x logit_scale in the softmax): the pelvis,
    // spine and hips dominate, so the blend is smooth and near-rigid.
    const Mlp::Layer& last = skinning_.mlp().layers().back();
    double* bias = skinning_parameters_.data() + last.bias_offset;
    bias[0] += 0.1;
    bias[1] += 0.05;
    bias[2] += 0.05;
    bias[3] += 0.05;

    std::mt19937 random(4);
    std::uniform_real_distribution<double> angle(-0.2, 0.2);
    pose_ = DaPose();
    for (int p = 0; p < kNumPoseParameters; ++p) pose_[p] += angle(random);
    translation_ = Eigen::Vector3d(0.1, -0.05, 0.3);

    model_.shape = &shape_;
    model_.skinning = &skinning_;
    model_.skeleton = &skeleton_;
  }

  // Canonical points in the torso region, and their deformed images under the
  // current skinning network and pose.
  Eigen::Matrix3Xd DeformedPoints(int count, uint64_t seed) const {
    canonical_ = RandomMatrix(3, count, 0.15, seed);
    canonical_.row(1).array() += 0.1;
    const NetworkSkinningField field(skinning_, skinning_parameters_.data());
    const FieldSkinning skinning(field, skeleton_.Bones(pose_, translation_));
    return skinning.Deform(canonical_);
  }

  std::vector<double*> Blocks() {
    return {shape_parameters_.data(),
            skinning_parameters_.data(),
            pose_.data(),
            translation_.data()};
  }

  // Jacobians of samples `samples` against central differences; returns the
  // worst relative error over blocks and samples.
  double CheckJacobians(const ResidualTerm& term,
                        const std::vector<int>& samples) {
    const ScopedSingleThread single_thread;
    double worst = 0.0;
    for (int sample : samples) {
      const ResidualTermCostFunction cost(&term, sample);
      worst = std::max(worst,
                       ExpectJacobiansMatchCentralDifferences(
                           cost, Blocks(), kStep, kTolerance));
    }
    return worst;
  }

  // Every block's Jacobian of `sample` is nonzero (the check above means
  // something).
  void ExpectAllBlocksDepend(const ResidualTerm& term, int sample) {
    const int rows = term.residuals_per_sample();
    std::vector<Eigen::MatrixXd> jacobians;
    std::vector<double*> pointers;
    for (int size : term.parameter_block_sizes()) {
      jacobians.emplace_back(rows, size);
    }
    for (auto& j : jacobians) pointers.push_back(j.data());
    std::vector<double> residuals(rows);
    const std::vector<double*> blocks = Blocks();
    ASSERT_TRUE(EvaluateSampleWithJacobians(
        term, blocks.data(), sample, residuals.data(), pointers.data()));
    for (size_t b = 0; b < jacobians.size(); ++b) {
      EXPECT_GT(jacobians[b].norm(), 1e-6) << "block " << b;
    }
  }

  ShapeNetwork shape_;
  SkinningNetwork skinning_;
  CanonicalSkeleton skeleton_;
  std::vector<double> shape_parameters_;
  std::vector<double> skinning_parameters_;
  PoseVector pose_;
  Eigen::Vector3d translation_;
  DeformedAvatarModel model_;
  mutable Eigen::Matrix3Xd canonical_;
};

TEST_F(DeformedSdfTermsTest, OnSurfaceJacobiansMatchCentralDifferences) {
  const OnSurfaceSdfTerm term(model_, DeformedPoints(3, 10), 2.0);
  for (int s = 0; s < 3; ++s) {
    double r = 0.0;
    const std::vector<double*> blocks = Blocks();
    ASSERT_TRUE(term.Evaluate(blocks.data(), s, s + 1, &r, nullptr, nullptr));
    EXPECT_EQ(term.num_without_root(), 0);
    EXPECT_NE(r, 0.0);
  }
  ExpectAllBlocksDepend(term, 0);
  const double worst = CheckJacobians(term, {0, 2});
  RecordProperty("worst_relative_error", std::to_string(worst));
  std::cout << "OnSurfaceSdfTerm worst relative error " << worst << "\n";
}

TEST_F(DeformedSdfTermsTest, OffSurfaceIsOnSurfaceMinusBodySdf) {
  const Eigen::Matrix3Xd points = DeformedPoints(4, 11);
  const Eigen::VectorXd body_sdf = Eigen::Vector4d(0.1, -0.2, 0.3, 0.05);
  const OnSurfaceSdfTerm on(model_, points, 1.5);
  const OffSurfaceSdfTerm off(model_, points, body_sdf, 1.5);
  const std::vector<double*> blocks = Blocks();
  Eigen::Vector4d r_on, r_off;
  ASSERT_TRUE(on.Evaluate(blocks.data(), 0, 4, r_on.data(), nullptr, nullptr));
  ASSERT_TRUE(
      off.Evaluate(blocks.data(), 0, 4, r_off.data(), nullptr, nullptr));
  EXPECT_LT((r_off - (r_on - 1.5 * body_sdf)).norm(), 1e-12);
  const double worst = CheckJacobians(off, {1});
  std::cout << "OffSurfaceSdfTerm worst relative error " << worst << "\n";
  EXPECT_THROW(OffSurfaceSdfTerm(model_, points, Eigen::VectorXd(3), 1.0),
               InputError);
}

TEST_F(DeformedSdfTermsTest, NormalJacobiansMatchCentralDifferences) {
  const Eigen::Matrix3Xd points = DeformedPoints(3, 12);
  Eigen::Matrix3Xd normals = RandomMatrix(3, 3, 1.0, 13);
  normals.colwise().normalize();
  const SurfaceNormalTerm term(model_, points, normals, 0.7);
  ExpectAllBlocksDepend(term, 1);
  const double worst = CheckJacobians(term, {0, 1});
  std::cout << "SurfaceNormalTerm worst relative error " << worst << "\n";
  EXPECT_THROW(SurfaceNormalTerm(model_, points, Eigen::Matrix3Xd(3, 2), 1.0),
               InputError);
}

// Without pose conditioning the shape network has no pose input: the pose
// derivatives come from the root (and, for normals, the rotations) alone.
TEST_F(DeformedSdfTermsTest, JacobiansWithoutPoseConditioning) {
  ShapeNetworkOptions options = SmallShapeOptions();
  options.pose_conditioning = false;
  const ShapeNetwork shape(options);
  std::vector<double> parameters(shape.num_parameters());
  shape.InitializeGeometric(0.4, 5, parameters.data());
  const Eigen::MatrixXd noise = RandomMatrix(shape.num_parameters(), 1, 0.1, 6);
  for (int i = 0; i < shape.num_parameters(); ++i) parameters[i] += noise(i);
  shape_parameters_ = parameters;
  DeformedAvatarModel model = model_;
  model.shape = &shape;
  const Eigen::Matrix3Xd points = DeformedPoints(2, 24);
  Eigen::Matrix3Xd normals = RandomMatrix(3, 2, 1.0, 25);
  normals.colwise().normalize();
  const OnSurfaceSdfTerm sdf_term(model, points, 1.0);
  const SurfaceNormalTerm normal_term(model, points, normals, 1.0);
  ASSERT_EQ(sdf_term.parameter_block_sizes()[0], shape.num_parameters());
  const double worst =
      std::max(CheckJacobians(sdf_term, {1}), CheckJacobians(normal_term, {0}));
  std::cout << "without pose conditioning: worst relative error " << worst
            << "\n";
}

// With constant weights (zero output-layer weights) LBS is one affine map
// A x + b, so the root is A^-1 (x_d - b): SDF and posed normal in closed form.
TEST_F(DeformedSdfTermsTest, ConstantWeightsGiveTheAffineInverse) {
  const Mlp::Layer& last = skinning_.mlp().layers().back();
  std::fill_n(skinning_parameters_.data() + last.weight_offset,
              last.in * last.out,
              0.0);
  const Eigen::Matrix3Xd points = DeformedPoints(5, 14);
  Eigen::Matrix3Xd normals = RandomMatrix(3, 5, 1.0, 15);
  normals.colwise().normalize();

  Eigen::MatrixXd weights;
  skinning_.Weights(
      skinning_parameters_.data(), Eigen::Vector3d::Zero(), &weights, nullptr);
  const BoneTransforms<double> bones = skeleton_.Bones(pose_, translation_);
  Eigen::Matrix<double, 3, 4> blended = Eigen::Matrix<double, 3, 4>::Zero();
  for (int i = 0; i < kNumJoints; ++i) blended += weights(i, 0) * bones[i];
  const Eigen::Matrix3d a = blended.leftCols<3>();
  const Eigen::Matrix3Xd roots =
      a.inverse() * (points.colwise() - blended.col(3));
  EXPECT_LT((roots - canonical_).norm(), 1e-10);
  Eigen::MatrixXd values, gradients;
  shape_.ValuesAndGradients(shape_parameters_.data(),
                            roots,
                            pose_.tail<kBodyPoseDim>(),
                            &values,
                            &gradients,
                            nullptr);

  const std::vector<double*> blocks = Blocks();
  const OnSurfaceSdfTerm sdf_term(model_, points, 3.0);
  Eigen::VectorXd sdf(5);
  ASSERT_TRUE(
      sdf_term.Evaluate(blocks.data(), 0, 5, sdf.data(), nullptr, nullptr));
  EXPECT_LT((sdf - 3.0 * values.row(0).transpose()).norm(), 1e-10);

  const SurfaceNormalTerm normal_term(model_, points, normals, 0.5);
  Eigen::Matrix3Xd normal_residuals(3, 5);
  ASSERT_TRUE(normal_term.Evaluate(
      blocks.data(), 0, 5, normal_residuals.data(), nullptr, nullptr));
  const Eigen::Matrix3Xd posed = (a * gradients).colwise().normalized();
  EXPECT_LT((normal_residuals - 0.5 * (normals - posed)).norm(), 1e-10);
}

// Points far from every bone have no root: residual 0, no derivative, counted.
TEST_F(DeformedSdfTermsTest, SamplesWithoutRootsAreZeroAndCounted) {
  Eigen::Matrix3Xd points(3, 4);
  points.leftCols(2) = DeformedPoints(2, 16);
  points.col(2) = Eigen::Vector3d(30.0, -20.0, 40.0);
  points.col(3) = Eigen::Vector3d(-25.0, 35.0, 10.0);
  Eigen::Matrix3Xd normals = RandomMatrix(3, 4, 1.0, 17);
  normals.colwise().normalize();
  const OnSurfaceSdfTerm sdf_term(model_, points, 1.0);
  const SurfaceNormalTerm normal_term(model_, points, normals, 1.0);
  const std::vector<double*> blocks = Blocks();
  const std::vector<int>& sizes = sdf_term.parameter_block_sizes();

  for (const ResidualTerm* term :
       std::vector<const ResidualTerm*>{&sdf_term, &normal_term}) {
    const int rows = term->residuals_per_sample();
    std::vector<double> residuals(4 * rows);
    ASSERT_TRUE(term->Evaluate(
        blocks.data(), 0, 4, residuals.data(), nullptr, nullptr));
    for (int k = 0; k < 2 * rows; ++k) EXPECT_NE(residuals[k], 0.0);
    for (int k = 2 * rows; k < 4 * rows; ++k) EXPECT_EQ(residuals[k], 0.0);
    // VJP of the rootless samples only: exactly zero.
    std::vector<double> weights(4 * rows, 0.0);
    for (int k = 2 * rows; k < 4 * rows; ++k) weights[k] = 1.0;
    std::vector<std::vector<double>> gradients;
    std::vector<double*> pointers;
    for (int size : sizes) gradients.emplace_back(size, 0.0);
    for (auto& g : gradients) pointers.push_back(g.data());
    ASSERT_TRUE(term->Evaluate(blocks.data(),
                               0,
                               4,
                               residuals.data(),
                               weights.data(),
                               pointers.data()));
    for (size_t b = 0; b < gradients.size(); ++b) {
      for (double g : gradients[b]) ASSERT_EQ(g, 0.0) << "block " << b;
    }
  }
  EXPECT_EQ(normal_term.num_without_root(), 2);
  double r = 1.0;
  ASSERT_TRUE(sdf_term.Evaluate(blocks.data(), 3, 4, &r, nullptr, nullptr));
  EXPECT_EQ(sdf_term.num_without_root(), 1);
  EXPECT_EQ(r, 0.0);
}

// One batched range equals the samples one at a time, for the residuals and
// the VJP; the weight-function path equals Evaluate with those weights.
void ExpectBatchedMatchesSingle(const ResidualTerm& term,
                                const std::vector<double*>& blocks) {
  const int n = term.num_samples();
  const int rows = term.residuals_per_sample();
  const std::vector<int>& sizes = term.parameter_block_sizes();
  const Eigen::VectorXd weights = RandomMatrix(n * rows, 1, 1.0, 18);

  Eigen::VectorXd batched(n * rows);
  std::vector<Eigen::VectorXd> batched_gradients;
  std::vector<double*> pointers;
  for (int size : sizes)
    batched_gradients.push_back(Eigen::VectorXd::Zero(size));
  for (auto& g : batched_gradients) pointers.push_back(g.data());
  ASSERT_TRUE(term.Evaluate(
      blocks.data(), 0, n, batched.data(), weights.data(), pointers.data()));

  Eigen::VectorXd single(n * rows);
  std::vector<Eigen::VectorXd> summed;
  for (int size : sizes) summed.push_back(Eigen::VectorXd::Zero(size));
  for (int s = 0; s < n; ++s) {
    std::vector<double*> rows_pointers;
    for (auto& g : summed) rows_pointers.push_back(g.data());
    ASSERT_TRUE(term.Evaluate(blocks.data(),
                              s,
                              s + 1,
                              single.data() + s * rows,
                              weights.data() + s * rows,
                              rows_pointers.data()));
  }
  EXPECT_LT((batched - single).norm(), 1e-12 * (1.0 + single.norm()));
  for (size_t b = 0; b < sizes.size(); ++b) {
    EXPECT_GT(summed[b].norm(), 0.0) << "block " << b;
    EXPECT_LT(RelativeError(batched_gradients[b], summed[b]), 1e-11)
        << "block " << b;
  }

  // Training path: weights = 2 r (the derivative of r^2).
  std::vector<Eigen::VectorXd> fused;
  std::vector<double*> fused_pointers;
  for (int size : sizes) fused.push_back(Eigen::VectorXd::Zero(size));
  for (auto& g : fused) fused_pointers.push_back(g.data());
  Eigen::VectorXd fused_residuals(n * rows);
  ASSERT_TRUE(term.EvaluateWithWeightFunction(
      blocks.data(),
      0,
      n,
      fused_residuals.data(),
      [&](const double* r, double* w) {
        for (int k = 0; k < n * rows; ++k) w[k] = 2.0 * r[k];
      },
      fused_pointers.data()));
  const Eigen::VectorXd twice = 2.0 * batched;
  std::vector<Eigen::VectorXd> direct;
  std::vector<double*> direct_pointers;
  for (int size : sizes) direct.push_back(Eigen::VectorXd::Zero(size));
  for (auto& g : direct) direct_pointers.push_back(g.data());
  Eigen::VectorXd scratch(n * rows);
  ASSERT_TRUE(term.Evaluate(blocks.data(),
                            0,
                            n,
                            scratch.data(),
                            twice.data(),
                            direct_pointers.data()));
  EXPECT_LT((fused_residuals - batched).norm(), 1e-14 * (1.0 + batched.norm()));
  for (size_t b = 0; b < sizes.size(); ++b) {
    EXPECT_LT(RelativeError(fused[b], direct[b]), 1e-12) << "block " << b;
  }
}

TEST_F(DeformedSdfTermsTest, BatchedRangesMatchSingleSamples) {
  Eigen::Matrix3Xd points(3, 7);
  points.leftCols(6) = DeformedPoints(6, 19);
  points.col(6) = Eigen::Vector3d(30.0, 30.0, 30.0);  // No root.
  Eigen::Matrix3Xd normals = RandomMatrix(3, 7, 1.0, 20);
  normals.colwise().normalize();
  const std::vector<double*> blocks = Blocks();
  const OnSurfaceSdfTerm on(model_, points, 1.0);
  ExpectBatchedMatchesSingle(on, blocks);
  const OffSurfaceSdfTerm off(model_, points, RandomMatrix(7, 1, 0.1, 21), 0.5);
  ExpectBatchedMatchesSingle(off, blocks);
  const SurfaceNormalTerm normal(model_, points, normals, 0.3);
  ExpectBatchedMatchesSingle(normal, blocks);
}

// The canonical correspondences of deformed points made by skinning canonical
// points forward are those points (every point has its root there; the
// skinning here is near-rigid, so no other root has a smaller SDF); a point
// without a root is left out.
TEST_F(DeformedSdfTermsTest, CanonicalCorrespondencesAreTheRoots) {
  Eigen::Matrix3Xd points(3, 6);
  points.leftCols(5) = DeformedPoints(5, 23);
  points.col(5) = Eigen::Vector3d(30.0, 30.0, 30.0);  // No root.
  const std::vector<double*> blocks = Blocks();
  const Eigen::Matrix3Xd roots =
      CanonicalCorrespondences(model_, blocks.data(), points);
  ASSERT_EQ(roots.cols(), 5);
  EXPECT_LT((roots - canonical_).cwiseAbs().maxCoeff(), 1e-9);
}

// The batched pose/translation Jacobian rows (what tracking a pose asks for)
// equal the generic per-sample rows from unit-weight VJPs, including a sample
// without a root (all-zero rows).
TEST_F(DeformedSdfTermsTest, BatchedPoseJacobiansEqualPerSampleRows) {
  Eigen::Matrix3Xd points(3, 6);
  points.leftCols(5) = DeformedPoints(5, 23);
  points.col(5) = Eigen::Vector3d(30.0, 30.0, 30.0);  // No root.
  const std::vector<double*> blocks = Blocks();
  const OnSurfaceSdfTerm on(model_, points, 1.7);
  const OffSurfaceSdfTerm off(model_, points, RandomMatrix(6, 1, 0.1, 24), 0.8);
  for (const ResidualTerm* term : {static_cast<const ResidualTerm*>(&on),
                                   static_cast<const ResidualTerm*>(&off)}) {
    Eigen::VectorXd r_batched(6), r_generic(6);
    Eigen::MatrixXd pose_batched =
        Eigen::MatrixXd::Zero(72, 6);  // Column = row.
    Eigen::MatrixXd pose_generic = pose_batched;
    Eigen::MatrixXd trans_batched = Eigen::MatrixXd::Zero(3, 6);
    Eigen::MatrixXd trans_generic = trans_batched;
    double* batched[] = {
        nullptr, nullptr, pose_batched.data(), trans_batched.data()};
    double* generic[] = {
        nullptr, nullptr, pose_generic.data(), trans_generic.data()};
    ASSERT_TRUE(term->EvaluateJacobians(
        blocks.data(), 0, 6, r_batched.data(), batched));
    ASSERT_TRUE(term->ResidualTerm::EvaluateJacobians(
        blocks.data(), 0, 6, r_generic.data(), generic));
    EXPECT_LT((r_batched - r_generic).norm(), 1e-12);
    EXPECT_GT(pose_generic.norm(), 0.0);
    EXPECT_LT(RelativeError(pose_batched, pose_generic), 1e-10);
    EXPECT_LT(RelativeError(trans_batched, trans_generic), 1e-10);
    EXPECT_EQ(pose_batched.col(5).norm(), 0.0);
  }
}

// Through ResidualTermCache (Ceres' batched path) the samples are evaluated
// concurrently: the results equal sequential single-sample evaluations.
TEST_F(DeformedSdfTermsTest, ConcurrentCacheEvaluationMatchesSequential) {
  Eigen::Matrix3Xd points(3, 9);
  points.leftCols(8) = DeformedPoints(8, 22);
  points.col(8) = Eigen::Vector3d(-30.0, 30.0, 30.0);  // No root.
  Eigen::Matrix3Xd normals = RandomMatrix(3, 9, 1.0, 23);
  normals.colwise().normalize();
  const OnSurfaceSdfTerm sdf_term(model_, points, 1.0);
  const SurfaceNormalTerm normal_term(model_, points, normals, 1.0);
  const std::vector<double*> blocks = Blocks();
  for (const ResidualTerm* term :
       std::vector<const ResidualTerm*>{&sdf_term, &normal_term}) {
    ResidualTermCache cache;
    const int index = cache.AddTerm(term, blocks);
    cache.PrepareForEvaluation(true, true);
    ASSERT_TRUE(cache.ok(index));
    const int rows = term->residuals_per_sample();
    const std::vector<int>& sizes = term->parameter_block_sizes();
    for (int s = 0; s < term->num_samples(); ++s) {
      std::vector<double> residuals(rows);
      std::vector<std::vector<double>> jacobians;
      std::vector<double*> pointers;
      for (int size : sizes) jacobians.emplace_back(rows * size);
      for (auto& j : jacobians) pointers.push_back(j.data());
      ASSERT_TRUE(EvaluateSampleWithJacobians(
          *term, blocks.data(), s, residuals.data(), pointers.data()));
      for (int k = 0; k < rows; ++k) {
        EXPECT_NEAR(cache.residuals(index, s)[k], residuals[k], 1e-13);
      }
      for (size_t b = 0; b < sizes.size(); ++b) {
        const double* cached = cache.jacobian(index, s, static_cast<int>(b));
        ASSERT_NE(cached, nullptr);
        const Eigen::Map<const Eigen::VectorXd> expected(jacobians[b].data(),
                                                         rows * sizes[b]);
        const Eigen::Map<const Eigen::VectorXd> actual(cached, rows * sizes[b]);
        EXPECT_LE((actual - expected).norm(), 1e-12 * (1.0 + expected.norm()))
            << "sample " << s << " block " << b;
      }
    }
  }
}

}  // namespace
}  // namespace pina
