// Avatar meshes on a small avatar pretrained briefly on the default body
// (both networks, a fixed number of iterations): the MISE canonical mesh is
// the dense one, the posed mesh at the canonical pose is the canonical mesh,
// and at another pose every vertex is the explicit LBS of its canonical
// vertex with the network's weights and the canonical skeleton's bones.
#include "pina_ceres/fit/avatar_mesh.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/field/skinning_network.h"
#include "pina_ceres/fit/pretrain.h"
#include "pina_ceres/geometry/iso_surface.h"
#include "pina_ceres/geometry/mesh_distance.h"

namespace pina {
namespace {

struct Scene {
  BodyModel body = MakeDefaultBody();
  Avatar avatar;
  PretrainErrors errors;
  MiseOptions mise;
  Eigen::AlignedBox3d box;

  Scene() {
    avatar.shape_options.hidden_widths = {32, 32, 32};
    avatar.shape_options.skip_layers = {};
    avatar.shape_options.num_frequencies = 2;
    avatar.skinning_options.hidden_widths = {32, 32};
    PretrainOptions options;
    options.num_near_surface_points = 1000;
    options.num_uniform_points = 250;
    options.num_skinning_points = 1000;
    options.max_iterations = 200;
    options.time_limit_seconds = 20.0;  // A guard; iterations end it first.
    options.num_evaluation_points = 1000;
    const PretrainResult result = PretrainAvatar(body, avatar, options);
    avatar = result.avatar;
    errors = result.final_errors;
    mise.base_resolution = 16;
    mise.num_upsampling_steps = 2;  // 64 cells, ~3.7 cm.
    box = CanonicalAvatarBox(avatar, body);
  }
};

const Scene& GetScene() {
  static const Scene scene;
  return scene;
}

void ExpectVerticesNear(const std::vector<Eigen::Vector3d>& expected,
                        const std::vector<Eigen::Vector3d>& actual,
                        double tolerance) {
  ASSERT_EQ(actual.size(), expected.size());
  double worst = 0.0;
  for (size_t v = 0; v < expected.size(); ++v) {
    worst = std::max(worst, (actual[v] - expected[v]).norm());
  }
  EXPECT_LE(worst, tolerance);
}

TEST(AvatarMesh, PretrainingGaveABodyShape) {
  const Scene& scene = GetScene();
  printf("near-surface SDF RMS %.1f mm, skinning L1 %.3f\n",
         1000 * scene.errors.near_surface_sdf_rms,
         scene.errors.skinning_l1);
  // Measured 8.0 mm and 0.057.
  EXPECT_LT(scene.errors.near_surface_sdf_rms, 0.02);
  EXPECT_LT(scene.errors.skinning_l1, 0.15);
}

TEST(AvatarMesh, CanonicalMiseMeshEqualsTheDenseMesh) {
  const Scene& scene = GetScene();
  int64_t evaluations = 0;
  const TriangleMesh mise = CanonicalAvatarMesh(scene.avatar,
                                                scene.avatar.canonical_pose,
                                                scene.box,
                                                scene.mise,
                                                &evaluations);
  const IsoSurfaceGrid grid = MiseGrid(scene.box, scene.mise);
  const TriangleMesh dense = ExtractCanonicalMesh(scene.avatar, grid);
  printf("%d vertices; MISE %lld of %lld evaluations\n",
         dense.num_vertices(),
         static_cast<long long>(evaluations),
         static_cast<long long>(grid.num_samples()));
  ASSERT_GT(dense.num_vertices(), 1000);
  EXPECT_LT(evaluations, grid.num_samples() / 2);
  ASSERT_EQ(mise.faces, dense.faces);
  ExpectVerticesNear(dense.vertices, mise.vertices, 1e-9);
}

TEST(AvatarMesh, PosedAtTheCanonicalPoseIsTheCanonicalMesh) {
  const Scene& scene = GetScene();
  const TriangleMesh canonical = CanonicalAvatarMesh(
      scene.avatar, scene.avatar.canonical_pose, scene.box, scene.mise);
  const TriangleMesh posed = PosedAvatarMesh(scene.avatar,
                                             scene.body,
                                             scene.avatar.canonical_pose,
                                             Eigen::Vector3d::Zero(),
                                             scene.mise);
  ASSERT_GT(canonical.num_vertices(), 1000);
  ASSERT_EQ(posed.faces, canonical.faces);
  ExpectVerticesNear(canonical.vertices, posed.vertices, 1e-9);
}

TEST(AvatarMesh, PosedVerticesAreTheLbsOfTheCanonicalVertices) {
  const Scene& scene = GetScene();
  const PoseSequence squat = MakeProceduralMotion("squat", 8, 60.0);
  const PoseVector& pose = squat.poses[3];
  const Eigen::Vector3d translation =
      squat.translations[3] + Eigen::Vector3d(0.1, -0.2, 0.3);
  // Pretraining leaves the pose-input weights at zero (the shape does not
  // depend on the pose yet): perturb every weight a little so that it does.
  Avatar avatar = scene.avatar;
  for (size_t i = 0; i < avatar.shape_parameters.size(); ++i) {
    avatar.shape_parameters[i] += 2e-3 * std::sin(1.7 * i);
  }
  const TriangleMesh posed =
      PosedAvatarMesh(avatar, scene.body, pose, translation, scene.mise);
  // The canonical mesh PosedAvatarMesh skins is conditioned on `pose`.
  const TriangleMesh canonical =
      CanonicalAvatarMesh(avatar, pose, scene.box, scene.mise);
  ASSERT_EQ(posed.faces, canonical.faces);
  // The pose-conditioned shape differs from the canonical pose's, so the
  // equality below also checks which conditioning PosedAvatarMesh used.
  const TriangleMesh at_canonical_pose =
      CanonicalAvatarMesh(avatar, avatar.canonical_pose, scene.box, scene.mise);
  EXPECT_TRUE(at_canonical_pose.num_vertices() != canonical.num_vertices() ||
              at_canonical_pose.vertices != canonical.vertices);

  const SkinningNetwork network(scene.avatar.skinning_options);
  Eigen::MatrixXd points(3, canonical.num_vertices());
  for (int v = 0; v < canonical.num_vertices(); ++v) {
    points.col(v) = canonical.vertices[v];
  }
  Eigen::MatrixXd weights;
  network.Weights(
      scene.avatar.skinning_parameters.data(), points, &weights, nullptr);
  const BoneTransforms<double> bones =
      CanonicalSkeleton(BodyPoser(scene.body, scene.avatar.betas),
                        scene.avatar.canonical_pose)
          .Bones(pose, translation);
  std::vector<Eigen::Vector3d> expected(canonical.num_vertices());
  double largest_motion = 0.0;
  for (int v = 0; v < canonical.num_vertices(); ++v) {
    Eigen::Vector3d x = Eigen::Vector3d::Zero();
    for (int i = 0; i < kNumJoints; ++i) {
      x += weights(i, v) *
           (bones[i].leftCols<3>() * canonical.vertices[v] + bones[i].col(3));
    }
    expected[v] = x;
    largest_motion =
        std::max(largest_motion, (x - canonical.vertices[v]).norm());
  }
  EXPECT_GT(largest_motion, 0.3);  // The pose moves the mesh.
  ExpectVerticesNear(expected, posed.vertices, 1e-9);

  // And it lands on the posed body: the networks learned the body's shape
  // and weights, so the skinned surface is near the body's posed surface.
  const TriangleMesh posed_body =
      BodyPoser(scene.body, scene.avatar.betas).PosedMesh(pose, translation);
  const MeshDistanceField distance(posed_body);
  std::vector<double> distances;
  distance.SignedDistances(posed.vertices, &distances);
  double sum = 0.0;
  for (double d : distances) sum += std::abs(d);
  const double mean = sum / distances.size();
  printf(
      "largest vertex motion %.2f m, mean |distance| to the posed body "
      "%.1f mm\n",
      largest_motion,
      1000 * mean);
  EXPECT_LT(mean, 0.02);  // Measured 8.9 mm.
}

}  // namespace
}  // namespace pina
