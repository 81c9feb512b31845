#include "pina_ceres/init/personal_shape_residuals.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/geometry/mesh_distance.h"
#include "tests/test_util.h"

namespace pina {
namespace {

const BodyModel& Body() {
  static const BodyModel body = MakeDefaultBody();
  return body;
}

Eigen::VectorXd Betas() {
  return RandomMatrix(kNumDefaultBodyBetas, 1, 0.8, 5);
}

PoseVector Pose() {
  PoseVector pose = RandomMatrix(kNumPoseParameters, 1, 0.25, 6);
  return pose;
}

const Eigen::Vector3d kTranslation(0.05, -0.1, 0.2);

std::vector<double> Scales(const PersonalShapeModel& model, uint64_t seed) {
  const Eigen::MatrixXd noise = RandomMatrix(model.num_scales(), 1, 0.08, seed);
  std::vector<double> scales(model.num_scales());
  for (int g = 0; g < model.num_scales(); ++g) scales[g] = 1.0 + noise(g);
  return scales;
}

TEST(PersonalShapeModel, OffsetsPointAlongTheOutwardRestNormals) {
  const PersonalShapeModel model(Body(), Betas(), MakeBoneScaleGroups(true));
  TriangleMesh mesh;
  for (int v = 0; v < model.num_vertices(); ++v) {
    mesh.vertices.push_back(model.shaped_vertices().row(v).transpose());
  }
  for (int f = 0; f < Body().faces.rows(); ++f) {
    mesh.faces.push_back(Body().faces.row(f).transpose());
  }
  const MeshDistanceField field(mesh);
  int outward = 0;
  for (int v = 0; v < model.num_vertices(); ++v) {
    EXPECT_NEAR(model.OffsetDirection(v).norm(), 1.0, 1e-12) << v;
    outward += field.SignedDistance(mesh.vertices[v] +
                                    0.003 * model.OffsetDirection(v)) > 0;
  }
  EXPECT_GT(outward, 0.99 * model.num_vertices());
}

TEST(BoneScaleGroups, SymmetricPairsShareAScale) {
  const BoneScaleGroups symmetric = MakeBoneScaleGroups(true);
  EXPECT_EQ(symmetric.num_groups, 14);
  EXPECT_EQ(symmetric.group[0], -1);
  EXPECT_EQ(symmetric.group[4], symmetric.group[5]);    // Thighs.
  EXPECT_EQ(symmetric.group[20], symmetric.group[21]);  // Forearms.
  EXPECT_NE(symmetric.group[4], symmetric.group[7]);    // Thigh, shin.
  const BoneScaleGroups each = MakeBoneScaleGroups(false);
  EXPECT_EQ(each.num_groups, 23);
  for (int j = 1; j < kNumJoints; ++j) EXPECT_EQ(each.group[j], j - 1);
}

// The posed personalised body is linear blend skinning of the personalised
// rest vertices with the bone transforms of the scaled rest joints, and at
// unit scales and zero offsets the body model's own posing.
TEST(PosedFrame, MatchesBoneTransformsOfTheScaledJoints) {
  const PersonalShapeModel model(Body(), Betas(), MakeBoneScaleGroups(true));
  const PosedFrame frame(model, Pose(), kTranslation);
  const std::vector<double> ones(model.num_scales(), 1.0);
  const BodyPoser poser(Body(), Betas());
  const Eigen::MatrixXd reference = poser.PoseVertices(Pose(), kTranslation);
  const std::vector<Eigen::Vector3d> at_ones =
      frame.PoseVertices(ones.data(), nullptr);
  for (int v = 0; v < model.num_vertices(); v += 37) {
    EXPECT_LT((at_ones[v] - reference.row(v).transpose()).norm(), 1e-12) << v;
  }

  const std::vector<double> scales = Scales(model, 7);
  const Eigen::MatrixXd offsets =
      RandomMatrix(3 * model.num_vertices(), 1, 0.01, 8);
  const RestJoints joints = model.ScaledJoints(scales.data());
  BoneTransforms<double> transforms;
  const PoseVector pose = Pose();
  ComputeBoneTransforms(
      Body().parents, joints, pose.data(), kTranslation.data(), &transforms);
  const std::vector<Eigen::Vector3d> posed =
      frame.PoseVertices(scales.data(), offsets.data());
  for (int v = 0; v < model.num_vertices(); v += 37) {
    const Eigen::Vector3d rest =
        model.RestVertex(v, scales.data(), offsets.data() + 3 * v);
    Eigen::Vector3d expected = Eigen::Vector3d::Zero();
    for (const auto& [k, w] : model.Weights(v)) {
      expected +=
          w * (transforms[k].leftCols<3>() * rest + transforms[k].col(3));
    }
    EXPECT_LT((posed[v] - expected).norm(), 1e-12) << v;
  }
}

// Scaling one bone moves its joint and everything below it along the bone,
// stretches the bone's body part, and leaves the rest of the body alone.
TEST(PersonalShapeModel, AScaledShinStretchesTheShinAndMovesTheFoot) {
  const BoneScaleGroups groups = MakeBoneScaleGroups(false);
  const PersonalShapeModel model(Body(), Eigen::VectorXd(), groups);
  std::vector<double> scales(model.num_scales(), 1.0);
  scales[groups.group[7]] = 1.2;  // Left ankle's bone: the left shin.
  const RestJoints joints = model.ScaledJoints(scales.data());
  const RestJoints& rest = model.rest_joints();
  const Eigen::Vector3d shin = (rest.row(7) - rest.row(4)).transpose();
  EXPECT_LT(
      (joints.row(7) - rest.row(7)).transpose().norm() - 0.2 * shin.norm(),
      1e-12);
  EXPECT_LT((joints.row(10) - rest.row(10) - 0.2 * shin.transpose()).norm(),
            1e-12);
  for (int j : {0, 1, 2, 4, 5, 8, 15, 20}) {
    EXPECT_LT((joints.row(j) - rest.row(j)).norm(), 1e-12) << kJointNames[j];
  }
  for (int v = 0; v < model.num_vertices(); ++v) {
    const Eigen::Vector3d x = model.shaped_vertices().row(v).transpose();
    const Eigen::Vector3d moved = model.RestVertex(v, scales.data(), nullptr);
    double left_leg_weight = 0;
    for (const auto& [k, w] : model.Weights(v)) {
      if (k == 4 || k == 7 || k == 10) left_leg_weight += w;
    }
    if (left_leg_weight == 0) {
      EXPECT_LT((moved - x).norm(), 1e-12) << v;
    } else {
      // By about the ankle's motion at most (a little more below the ankle).
      EXPECT_LE((moved - x).norm(), 1.1 * 0.2 * shin.norm()) << v;
    }
  }
}

void ExpectSurfaceCostJacobians(int num_corners, double side) {
  const PersonalShapeModel model(Body(), Betas(), MakeBoneScaleGroups(true));
  const PosedFrame frame(model, Pose(), kTranslation);
  std::vector<double> scales = Scales(model, 9);
  Eigen::MatrixXd heights = RandomMatrix(model.num_vertices(), 1, 0.01, 10);
  const Eigen::Vector3i face = Body().faces.row(1234).transpose();
  std::vector<int> vertices;
  std::vector<double> barycentric;
  const double weights[3] = {0.2, 0.5, 0.3};
  for (int c = 0; c < num_corners; ++c) {
    vertices.push_back(face[c]);
    barycentric.push_back(num_corners == 1 ? 1.0 : weights[c]);
  }
  Eigen::Vector3d q = Eigen::Vector3d::Zero();
  for (int c = 0; c < num_corners; ++c) {
    Eigen::Vector3d p;
    const Eigen::Vector3d offset =
        heights(vertices[c]) * model.OffsetDirection(vertices[c]);
    frame.PoseVertex(
        vertices[c], scales.data(), offset.data(), &p, nullptr, nullptr);
    q += barycentric[c] * p;
  }
  const Eigen::Vector3d normal = Eigen::Vector3d(0.3, -0.2, 0.9).normalized();
  // side > 0: the observed point outside the body (the outside weight).
  const SurfacePointCost cost(
      frame, vertices, barycentric, q + side * 0.02 * normal, normal, 2.0, 0.3);
  ASSERT_EQ(cost.num_residuals(), 1);
  ASSERT_EQ(cost.parameter_block_sizes().size(), 1u + num_corners);
  std::vector<double*> blocks = {scales.data()};
  for (int v : vertices) blocks.push_back(heights.data() + v);
  double residual = 0;
  ASSERT_TRUE(cost.Evaluate(blocks.data(), &residual, nullptr));
  EXPECT_NEAR(residual, 2.0 * (side > 0 ? 0.3 : 1.0) * side * 0.02, 1e-12);
  ExpectJacobiansMatchCentralDifferences(cost, blocks, 1e-6, 1e-6);
}

TEST(SurfacePointCost, JacobiansMatchCentralDifferences) {
  for (double side : {1.0, -1.0}) {
    ExpectSurfaceCostJacobians(3, side);
    ExpectSurfaceCostJacobians(1, side);
  }
}

TEST(RegularizerCosts, JacobiansMatchCentralDifferences) {
  Eigen::MatrixXd heights = RandomMatrix(6, 1, 0.01, 11);
  std::vector<double*> blocks;
  for (int i = 0; i < 6; ++i) blocks.push_back(heights.data() + i);
  const OffsetLaplacianCost laplacian(5, 3.0);
  ExpectJacobiansMatchCentralDifferences(laplacian, blocks, 1e-6, 1e-8);
  double residual = 0;
  ASSERT_TRUE(laplacian.Evaluate(blocks.data(), &residual, nullptr));
  EXPECT_NEAR(
      residual, 3.0 * (heights(0) - heights.bottomRows(5).mean()), 1e-15);

  const OffsetMagnitudeCost magnitude(2.0);
  ExpectJacobiansMatchCentralDifferences(magnitude, {blocks[0]}, 1e-6, 1e-8);

  Eigen::VectorXd scales =
      Eigen::VectorXd::Ones(14) + RandomMatrix(14, 1, 0.1, 12);
  const BoneScalePriorCost prior(14, 0.5);
  ExpectJacobiansMatchCentralDifferences(prior, {scales.data()}, 1e-6, 1e-8);
}

}  // namespace
}  // namespace pina
