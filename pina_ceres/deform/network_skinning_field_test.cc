// Tests of the skinning-network adapter: the same weights as the network, the
// documented gradient layout against central differences, and concurrent use.
#include "pina_ceres/deform/network_skinning_field.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <memory>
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

// Bones of a made-up pose: a rotation about a random axis and a translation
// per bone.
BoneTransforms<double> RandomBones(uint64_t seed) {
  const Eigen::MatrixXd random = RandomMatrix(6, kNumJoints, 0.5, seed);
  BoneTransforms<double> bones;
  for (int i = 0; i < kNumJoints; ++i) {
    const Eigen::Vector3d axis_angle = random.col(i).head<3>();
    bones[i].leftCols<3>() =
        Eigen::AngleAxisd(axis_angle.norm(), axis_angle.normalized())
            .toRotationMatrix();
    bones[i].col(3) = random.col(i).tail<3>();
  }
  return bones;
}

// Blended() keeps the blendings of the last poses of the current grid, each
// equal to a fresh BlendedGridSkinning, and one per pose however many
// threads ask for it at once.
TEST(NetworkSkinningGridCache, BlendsEachPoseOnce) {
  const SkinningNetwork network(SmallOptions());
  std::vector<double> parameters(network.num_parameters());
  network.Initialize(11, parameters.data());
  const NetworkSkinningGridCache cache(
      Eigen::AlignedBox3d(Eigen::Vector3d::Constant(-1.0),
                          Eigen::Vector3d::Constant(1.0)),
      Eigen::Vector3i(8, 8, 4));
  const BoneTransforms<double> bones = RandomBones(12);
  const std::shared_ptr<const BlendedGridSkinning> first =
      cache.Blended(network, parameters.data(), bones);
  EXPECT_EQ(cache.Blended(network, parameters.data(), bones), first);
  EXPECT_EQ(cache.num_blendings(), 1);
  const Eigen::Matrix3Xd points = RandomMatrix(3, 30, 0.9, 13);
  const BlendedGridSkinning fresh(*cache.Get(network, parameters.data()),
                                  bones);
  EXPECT_EQ((first->Deform(points) - fresh.Deform(points)).norm(), 0.0);

  // Other poses, up to the cache's size, leave the first one cached.
  for (int k = 1; k < NetworkSkinningGridCache::kMaxBlendedPoses; ++k) {
    cache.Blended(network, parameters.data(), RandomBones(20 + k));
  }
  EXPECT_EQ(cache.num_blendings(), NetworkSkinningGridCache::kMaxBlendedPoses);
  EXPECT_EQ(cache.Blended(network, parameters.data(), bones), first);
  // One more evicts the least recently used (not `first`, just used).
  cache.Blended(network, parameters.data(), RandomBones(30));
  EXPECT_EQ(cache.Blended(network, parameters.data(), bones), first);
  const int blendings = cache.num_blendings();

  std::vector<std::shared_ptr<const BlendedGridSkinning>> concurrent(16);
  const BoneTransforms<double> other = RandomBones(31);
  ParallelFor(0, 16, [&](int64_t k) {
    concurrent[k] = cache.Blended(network, parameters.data(), other);
  });
  EXPECT_EQ(cache.num_blendings(), blendings + 1);
  for (const auto& blended : concurrent) EXPECT_EQ(blended, concurrent[0]);

  // New parameters: a new grid, so new blendings.
  parameters[0] += 0.1;
  const std::shared_ptr<const BlendedGridSkinning> moved =
      cache.Blended(network, parameters.data(), bones);
  EXPECT_NE(moved, first);
  EXPECT_EQ(cache.num_samplings(), 2);
  EXPECT_GT((moved->Deform(points) - first->Deform(points)).norm(), 0.0);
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
