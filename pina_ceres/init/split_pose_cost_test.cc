#include "pina_ceres/init/split_pose_cost.h"

#include <gtest/gtest.h>

#include <bitset>
#include <memory>
#include <vector>

#include "cost_functions/pose_residuals.h"
#include "pina_ceres/body/default_body.h"
#include "pina_ceres/init/body_fit_residuals.h"
#include "pina_ceres/init/pose_prior.h"
#include "tests/test_util.h"

namespace pina {
namespace {

const BodyModel& Body() {
  static const BodyModel body = MakeDefaultBody();
  return body;
}

using RowMatrix =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Residuals and Jacobians of `cost` at `blocks` (all Jacobians requested).
void EvaluateAll(const ceres::CostFunction& cost,
                 const std::vector<double*>& blocks,
                 Eigen::VectorXd* residuals,
                 std::vector<RowMatrix>* jacobians) {
  const int m = cost.num_residuals();
  residuals->resize(m);
  jacobians->clear();
  std::vector<double*> pointers;
  for (int32_t size : cost.parameter_block_sizes()) {
    jacobians->emplace_back(m, size);
  }
  for (RowMatrix& jacobian : *jacobians) pointers.push_back(jacobian.data());
  ASSERT_TRUE(cost.Evaluate(blocks.data(), residuals->data(), pointers.data()));
}

// The whole cost at `blocks` and the split one at its blocks: the same
// residuals (bit for bit) and both sets of Jacobians.
struct Evaluated {
  Eigen::VectorXd residuals;
  std::vector<RowMatrix> whole_jacobians;
  std::vector<RowMatrix> split_jacobians;
};
Evaluated EvaluateBoth(const ceres::CostFunction& whole,
                       const SplitPoseCost& split,
                       const std::vector<double*>& blocks) {
  Evaluated both;
  Eigen::VectorXd split_residuals;
  EvaluateAll(whole, blocks, &both.residuals, &both.whole_jacobians);
  EvaluateAll(
      split, split.parameter_blocks(), &split_residuals, &both.split_jacobians);
  EXPECT_EQ((both.residuals - split_residuals).norm(), 0.0);
  return both;
}

TEST(SplitPoseCost, BodyPointKeepsItsChainAndTheSameDerivatives) {
  const BodyFitModel model(Body());
  PoseVector pose = RandomMatrix(kNumPoseParameters, 1, 0.2, 31);
  Eigen::Vector3d translation(0.05, -0.1, 0.1);
  BetasVector betas = RandomMatrix(kFitBetas, 1, 0.8, 32);
  const std::vector<double*> blocks = {
      pose.data(), translation.data(), betas.data()};
  // A point on the left hand: its chain runs from the pelvis up the spine
  // and the left arm, not into the legs, the head or the other arm.
  int hand_vertex = 0;  // The vertex most bound to the left wrist.
  double best = 0;
  for (int v = 0; v < model.num_vertices(); ++v) {
    for (const auto& [joint, weight] : model.Weights(v)) {
      if (joint == kLeftWrist && weight > best) {
        best = weight;
        hand_vertex = v;
      }
    }
  }
  ASSERT_GT(best, 0.5);
  const BodyPoint point = BodyPoint::Vertex(model, hand_vertex);
  const uint32_t chain = point.Chain(model);
  uint32_t bones = 0;
  for (const auto& [joint, weight] : model.Weights(hand_vertex)) {
    bones |= model.Chain(joint);
  }
  EXPECT_EQ(chain, bones);
  EXPECT_EQ(chain & model.Chain(kLeftWrist), model.Chain(kLeftWrist));
  for (int other : {kLeftKnee, kRightKnee, kHead, kRightWrist}) {
    EXPECT_EQ(chain >> other & 1u, 0u) << "joint " << other;
  }
  const auto make_inner = [&] {
    return new PointDistanceCost(model,
                                 nullptr,
                                 0,
                                 point,
                                 Eigen::Vector3d(0.2, 0.1, 0.3),
                                 Eigen::Vector3d(0.3, -0.2, 0.9).normalized(),
                                 0.3,
                                 2.0);
  };
  std::unique_ptr<ceres::CostFunction> whole(make_inner());
  const SplitPoseCost split(make_inner(), blocks, {chain, 0, 0});
  ASSERT_EQ(split.parameter_blocks().size(),
            std::bitset<32>(chain).count() + 2);

  const Evaluated both = EvaluateBoth(*whole, split, blocks);
  const Eigen::VectorXd& whole_residuals = both.residuals;
  const std::vector<RowMatrix>& whole_jacobians = both.whole_jacobians;
  const std::vector<RowMatrix>& split_jacobians = both.split_jacobians;
  // The chain's columns are the whole cost's; every other column is zero
  // there, so leaving those joints out loses nothing.
  int s = 0;
  for (int j = 0; j < kNumJoints; ++j) {
    const RowMatrix columns = whole_jacobians[0].middleCols(3 * j, 3);
    if ((chain >> j & 1u) == 0) {
      EXPECT_EQ(columns.norm(), 0.0) << "joint " << j;
      continue;
    }
    EXPECT_EQ(split.parameter_blocks()[s], pose.data() + 3 * j);
    EXPECT_EQ((split_jacobians[s] - columns).norm(), 0.0) << "joint " << j;
    ++s;
  }
  EXPECT_EQ((split_jacobians[s] - whole_jacobians[1]).norm(), 0.0);
  EXPECT_EQ((split_jacobians[s + 1] - whole_jacobians[2]).norm(), 0.0);
  ExpectJacobiansMatchCentralDifferences(
      split, split.parameter_blocks(), 1e-6, 1e-6);

  // The split joints' values come from the parameters, not the pose array:
  // a point evaluated elsewhere than the caller's memory (as a line search
  // or a numeric derivative does) sees that point.
  std::vector<std::vector<double>> moved;
  std::vector<double*> moved_pointers;
  for (size_t b = 0; b < split.parameter_blocks().size(); ++b) {
    const double* block = split.parameter_blocks()[b];
    moved.emplace_back(block, block + split.parameter_block_sizes()[b]);
  }
  for (auto& block : moved) moved_pointers.push_back(block.data());
  int first_after_root = 1;
  while ((chain >> first_after_root & 1u) == 0) ++first_after_root;
  moved[1][0] += 0.1;  // Block 1: the chain's first joint after the root.
  PoseVector moved_pose = pose;
  moved_pose[3 * first_after_root] += 0.1;
  Eigen::VectorXd expected(whole->num_residuals()), got(split.num_residuals());
  const std::vector<double*> moved_whole = {
      moved_pose.data(), translation.data(), betas.data()};
  ASSERT_TRUE(whole->Evaluate(moved_whole.data(), expected.data(), nullptr));
  ASSERT_TRUE(split.Evaluate(moved_pointers.data(), got.data(), nullptr));
  EXPECT_GT((expected - whole_residuals).norm(), 1e-4);
  EXPECT_LT((expected - got).norm(), 1e-14);
}

TEST(SplitPoseCost, TwoWholePosesSplitIntoEveryJoint) {
  PoseVector before = RandomMatrix(kNumPoseParameters, 1, 0.2, 41);
  PoseVector after = RandomMatrix(kNumPoseParameters, 1, 0.2, 42);
  Eigen::Vector3d translation_before(0.1, 0.0, 2.0);
  Eigen::Vector3d translation_after(0.12, 0.01, 2.02);
  const std::vector<double*> blocks = {before.data(),
                                       translation_before.data(),
                                       after.data(),
                                       translation_after.data()};
  const PoseResidualWeights weights{1.5, 4.0};
  std::unique_ptr<ceres::CostFunction> whole(
      new TemporalSmoothnessCost(weights));
  const SplitPoseCost split(new TemporalSmoothnessCost(weights),
                            blocks,
                            {kAllJoints, 0, kAllJoints, 0});
  ASSERT_EQ(split.parameter_blocks().size(), 2u * kNumJoints + 2);
  const Evaluated both = EvaluateBoth(*whole, split, blocks);
  const std::vector<RowMatrix>& whole_jacobians = both.whole_jacobians;
  const std::vector<RowMatrix>& split_jacobians = both.split_jacobians;
  for (int j = 0; j < kNumJoints; ++j) {
    EXPECT_EQ(
        (split_jacobians[j] - whole_jacobians[0].middleCols(3 * j, 3)).norm(),
        0.0);
    EXPECT_EQ((split_jacobians[kNumJoints + 1 + j] -
               whole_jacobians[2].middleCols(3 * j, 3))
                  .norm(),
              0.0);
  }
  EXPECT_EQ((split_jacobians[kNumJoints] - whole_jacobians[1]).norm(), 0.0);
  EXPECT_EQ((split_jacobians[2 * kNumJoints + 1] - whole_jacobians[3]).norm(),
            0.0);
  ExpectJacobiansMatchCentralDifferences(
      split, split.parameter_blocks(), 1e-6, 1e-6);
}

}  // namespace
}  // namespace pina
