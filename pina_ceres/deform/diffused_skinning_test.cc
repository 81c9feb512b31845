// Tests of the diffused skinning field: the exact discrete solution between
// two plates, the body's weights on its surface, and a skirt's hem region
// skinned by the pelvis and thighs, not the hands.
#include "pina_ceres/deform/diffused_skinning.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/geometry/mesh_distance.h"
#include "pina_ceres/geometry/surface_sampling.h"
#include "pina_ceres/util/error.h"

namespace pina {
namespace {

// Two slabs across the whole box (x in [-0.5, 0.5], z in [-0.3125, 0.3125]),
// y in [-0.5, -0.4] (bone 3) and [0.4, 0.5] (bone 7).
void TwoPlates(TriangleMesh* mesh, Eigen::MatrixXd* weights) {
  *mesh = MakeBoxMesh(Eigen::Vector3d(-0.5, -0.5, -0.3125),
                      Eigen::Vector3d(0.5, -0.4, 0.3125));
  const TriangleMesh top = MakeBoxMesh(Eigen::Vector3d(-0.5, 0.4, -0.3125),
                                       Eigen::Vector3d(0.5, 0.5, 0.3125));
  const int offset = mesh->num_vertices();
  mesh->vertices.insert(
      mesh->vertices.end(), top.vertices.begin(), top.vertices.end());
  for (const Eigen::Vector3i& face : top.faces) {
    mesh->faces.push_back(face + Eigen::Vector3i::Constant(offset));
  }
  *weights = Eigen::MatrixXd::Zero(mesh->num_vertices(), kNumJoints);
  for (int v = 0; v < mesh->num_vertices(); ++v) {
    (*weights)(v, v < offset ? 3 : 7) = 1.0;
  }
}

// Between two plates the solution depends on y alone: the nodes at y =
// -0.375 and 0.375 (j = 2 and 14 of 17, within half a spacing of a plate)
// are fixed, the 11 layers between them solve the 1-D equation
// (2 + c) u_j - u_(j-1) - u_(j+1) = 0, c = h^2 / l^2. Unscreened (c = 0) the
// weights are linear in j; screened, u = sinh(mu (j - 2)) / sinh(12 mu) for
// the top plate's bone (sinh(mu (14 - j)) / ... for the bottom's) with
// cosh mu = 1 + c / 2, normalised to sum 1.
void ExpectPlateProfile(double decay_length) {
  TriangleMesh mesh;
  Eigen::MatrixXd weights;
  TwoPlates(&mesh, &weights);
  DiffusedSkinningOptions options;
  options.decay_length = decay_length;
  options.margin = 0.0;
  options.cell_size = 0.0625;  // Whole cells: 16 x 16 x 10.
  options.num_levels = 2;
  options.tolerance = 1e-10;
  DiffusedSkinningStats stats;
  const SkinningWeightGrid grid =
      DiffuseSkinningWeights(mesh, weights, options, &stats);
  ASSERT_EQ(stats.dims, Eigen::Vector3i(17, 17, 11));
  EXPECT_EQ(stats.iterations.size(), 2u);
  EXPECT_LT(stats.relative_residual, 1e-10);
  const GridLattice& lattice = grid.lattice();
  for (int64_t n = 0; n < lattice.num_nodes(); ++n) {
    const Eigen::Vector3d p = lattice.NodePosition(n);
    const double j = std::round((p.y() + 0.5) / 0.0625);
    const double t = std::clamp(j - 2.0, 0.0, 12.0);
    double expected = t / 12.0;
    if (decay_length > 0.0) {
      const double c = std::pow(0.0625 / decay_length, 2);
      const double mu = std::acosh(1.0 + 0.5 * c);
      const double top = std::sinh(mu * t), bottom = std::sinh(mu * (12 - t));
      expected = top / (top + bottom);
    }
    ASSERT_NEAR(grid.node_weights()(7, n), expected, 1e-8) << p.transpose();
    ASSERT_NEAR(grid.node_weights()(3, n), 1.0 - expected, 1e-8);
  }
}

TEST(DiffusedSkinning, IsLinearBetweenTwoPlatesWithoutScreening) {
  ExpectPlateProfile(0.0);
}

TEST(DiffusedSkinning, SolvesTheScreenedEquationBetweenTwoPlates) {
  ExpectPlateProfile(0.1);
}

TEST(DiffusedSkinning, BadInputIsReported) {
  TriangleMesh mesh;
  Eigen::MatrixXd weights;
  TwoPlates(&mesh, &weights);
  EXPECT_THROW(DiffuseSkinningWeights(mesh, weights.leftCols(10)), InputError);
  DiffusedSkinningOptions options;
  options.cell_size = 0.0;
  EXPECT_THROW(DiffuseSkinningWeights(mesh, weights, options), InputError);
  options = DiffusedSkinningOptions();
  options.decay_length = -1.0;
  EXPECT_THROW(DiffuseSkinningWeights(mesh, weights, options), InputError);
  options = DiffusedSkinningOptions();
  options.parent_blend = 1.5;
  EXPECT_THROW(DiffuseSkinningWeights(mesh, weights, options), InputError);
  options = DiffusedSkinningOptions();
  options.parent_blend_end = options.parent_blend_start;
  EXPECT_THROW(DiffuseSkinningWeights(mesh, weights, options), InputError);
  options = DiffusedSkinningOptions();
  options.parents[5] = 7;  // Not a tree ordered from the root.
  EXPECT_THROW(DiffuseSkinningWeights(mesh, weights, options), InputError);
  EXPECT_THROW(DiffuseSkinningWeights(TriangleMesh(), weights), InputError);
}

class DiffusedBodySkinning : public testing::Test {
 protected:
  static void SetUpTestSuite() {
    body_ = new BodyModel(MakeDefaultBody());
    poser_ = new BodyPoser(*body_, Eigen::VectorXd());
    skeleton_ = new CanonicalSkeleton(*poser_);
    grid_ = new SkinningWeightGrid(
        DiffuseBodySkinningWeights(*poser_, *skeleton_, {}, &stats_));
    canonical_ = new TriangleMesh(poser_->PosedMesh(skeleton_->canonical_pose(),
                                                    Eigen::Vector3d::Zero()));
  }
  static void TearDownTestSuite() {
    delete canonical_;
    delete grid_;
    delete skeleton_;
    delete poser_;
    delete body_;
  }

  Eigen::Vector3d CanonicalJoint(int joint) const {
    const Eigen::Matrix<double, 3, 4>& g =
        skeleton_->canonical_transforms()[joint];
    return g.leftCols<3>() * skeleton_->rest_joints().row(joint).transpose() +
           g.col(3);
  }

  // A skirt's hem in the canonical (Da-) pose: a ring of 36 points (point 9
  // in front, +z) at 75 % of the way from the pelvis to the knees, 7 cm clear
  // of the legs, between and around them.
  Eigen::Matrix3Xd SkirtHem() const {
    const Eigen::Vector3d pelvis = CanonicalJoint(0);
    const double knee_y = 0.5 * (CanonicalJoint(4).y() + CanonicalJoint(5).y());
    const Eigen::Vector3d center(
        pelvis.x(), pelvis.y() + 0.75 * (knee_y - pelvis.y()), pelvis.z());
    const MeshDistanceField distance(*canonical_);
    Eigen::Matrix3Xd hem(3, 36);
    for (int a = 0; a < 36; ++a) {
      const double angle = 2.0 * M_PI * a / 36;
      const Eigen::Vector3d direction(std::cos(angle), 0.0, std::sin(angle));
      // The outermost radius within 7 cm of the body, plus the clearance.
      double radius = 0.6;
      while (radius > 0.0 &&
             distance.SignedDistance(center + radius * direction) > 0.07) {
        radius -= 0.005;
      }
      hem.col(a) = center + (radius + 0.005) * direction;
    }
    return hem;
  }

  static BodyModel* body_;
  static BodyPoser* poser_;
  static CanonicalSkeleton* skeleton_;
  static SkinningWeightGrid* grid_;
  static TriangleMesh* canonical_;
  static DiffusedSkinningStats stats_;
};

BodyModel* DiffusedBodySkinning::body_ = nullptr;
BodyPoser* DiffusedBodySkinning::poser_ = nullptr;
CanonicalSkeleton* DiffusedBodySkinning::skeleton_ = nullptr;
SkinningWeightGrid* DiffusedBodySkinning::grid_ = nullptr;
TriangleMesh* DiffusedBodySkinning::canonical_ = nullptr;
DiffusedSkinningStats DiffusedBodySkinning::stats_;

TEST_F(DiffusedBodySkinning, IsAPartitionOfUnityCloseToTheBodyOnItsSurface) {
  LOG(INFO) << "diffused skinning: " << stats_.dims.transpose() << " nodes, "
            << stats_.num_fixed_nodes << " fixed, CG iterations "
            << stats_.iterations[0] << " / " << stats_.iterations[1] << " / "
            << stats_.iterations[2] << ", " << stats_.seconds << " s";
  EXPECT_LT(stats_.relative_residual, 1e-6);
  const Eigen::MatrixXd& w = grid_->node_weights();
  EXPECT_GE(w.minCoeff(), 0.0);
  EXPECT_LT((w.colwise().sum().array() - 1.0).abs().maxCoeff(), 1e-12);

  // On the surface: the grid interpolates nodes within a cell of it, whose
  // Dirichlet values are the closest points' weights.
  const SurfaceSamples samples = SampleSurface(*canonical_, 2000, 3);
  double l1 = 0.0;
  for (int s = 0; s < samples.size(); ++s) {
    const Eigen::Vector3i face = canonical_->faces[samples.faces[s]];
    Eigen::VectorXd expected = Eigen::VectorXd::Zero(kNumJoints);
    for (int c = 0; c < 3; ++c) {
      expected += samples.barycentrics[s][c] *
                  body_->skinning_weights.row(face[c]).transpose();
    }
    const Eigen::Matrix3Xd point = samples.points[s];
    l1 += (grid_->Weights(point).col(0) - expected).lpNorm<1>();
  }
  l1 /= samples.size();
  LOG(INFO) << "surface L1 " << l1;
  EXPECT_LT(l1, 0.2);
}

TEST_F(DiffusedBodySkinning, SkinsASkirtsHemWithThePelvisAndThighs) {
  const Eigen::Matrix3Xd hem = SkirtHem();
  const Eigen::MatrixXd w = grid_->Weights(hem);
  for (int a = 0; a < 36; ++a) {
    // Pelvis, hips, spine1, knees.
    const double lower_body =
        w(0, a) + w(1, a) + w(2, a) + w(3, a) + w(4, a) + w(5, a);
    // Elbows, wrists, hands.
    const double hands = w.col(a).segment<6>(18).sum();
    EXPECT_GT(lower_body, 0.9)
        << "hem point " << a << ": " << hem.col(a).transpose();
    EXPECT_LT(hands, 0.01) << "hem point " << a;
  }
}

// With parent_blend the thighs' weights off the body pass to the pelvis: on
// the hem ring (7 cm out: smoothstep(2, 10, 7 cm) = 0.68 of the blend) the
// pelvis gains what the hips lose (more than half of the weight at the front
// and back between the legs), and nodes within parent_blend_start of the body
// keep their weights.
TEST_F(DiffusedBodySkinning, ParentBlendHangsASkirtsHemFromThePelvis) {
  DiffusedSkinningOptions options;
  options.parent_blend = 1.0;
  const SkinningWeightGrid blended =
      DiffuseBodySkinningWeights(*poser_, *skeleton_, options);
  const Eigen::MatrixXd& nodes = blended.node_weights();
  EXPECT_GE(nodes.minCoeff(), 0.0);
  EXPECT_LT((nodes.colwise().sum().array() - 1.0).abs().maxCoeff(), 1e-12);

  const Eigen::Matrix3Xd hem = SkirtHem();
  const Eigen::MatrixXd plain = grid_->Weights(hem);
  const Eigen::MatrixXd w = blended.Weights(hem);
  for (int a = 0; a < 36; ++a) {
    EXPECT_GT(w(0, a), plain(0, a) + 0.3) << "hem point " << a;
    EXPECT_LT(w(1, a) + w(2, a), plain(1, a) + plain(2, a))
        << "hem point " << a;
  }
  for (int a : {9, 27}) {  // Front and back, between the legs.
    std::printf(
        "hem point %d: pelvis %.2f -> %.2f, hips %.2f / %.2f -> "
        "%.2f / %.2f\n",
        a,
        plain(0, a),
        w(0, a),
        plain(1, a),
        plain(2, a),
        w(1, a),
        w(2, a));
    EXPECT_GT(w(0, a), 0.5) << "hem point " << a;
  }

  const MeshDistanceField distance(*canonical_);
  const Eigen::Matrix3Xd positions = blended.NodePositions();
  int near = 0;
  for (Eigen::Index n = 0; n < positions.cols(); ++n) {
    if (distance.SignedDistance(positions.col(n)) > options.parent_blend_start)
      continue;
    ++near;
    ASSERT_EQ(nodes.col(n), grid_->node_weights().col(n)) << "node " << n;
  }
  EXPECT_GT(near, 1000);
}

}  // namespace
// The blend follows the tree it is given, not SMPL's: with every bone a child
// of the root, the nodes beyond the blend's end are skinned by the root alone;
// with SMPL's tree, the nodes beyond the hands keep the forearms' weights
// (the wrists' parents).
TEST_F(DiffusedBodySkinning, ParentBlendFollowsTheGivenTree) {
  DiffusedSkinningOptions options;
  options.parent_blend = 1.0;
  DiffusedSkinningOptions star = options;
  for (int bone = 1; bone < kNumJoints; ++bone) star.parents[bone] = 0;
  const SkinningWeightGrid smpl_tree = DiffuseSkinningWeights(
      *canonical_, poser_->model().skinning_weights, options);
  const SkinningWeightGrid star_tree = DiffuseSkinningWeights(
      *canonical_, poser_->model().skinning_weights, star);
  const MeshDistanceField distance(*canonical_);
  const Eigen::Matrix3Xd positions = star_tree.NodePositions();
  int far = 0;
  double smpl_min_root = 1.0;
  for (Eigen::Index n = 0; n < positions.cols(); ++n) {
    if (distance.SignedDistance(positions.col(n)) < options.parent_blend_end)
      continue;
    ++far;
    ASSERT_NEAR(star_tree.node_weights()(0, n), 1.0, 1e-12) << "node " << n;
    smpl_min_root = std::min(smpl_min_root, smpl_tree.node_weights()(0, n));
  }
  EXPECT_GT(far, 1000);
  EXPECT_LT(smpl_min_root, 0.5);
}

}  // namespace pina
