// Canonical (MISE) and posed (forward-skinned) meshes of a learned avatar.
#include "pina_ceres/fit/avatar_mesh.h"

#include <glog/logging.h>

#include <algorithm>

#include "pina_ceres/deform/forward_skinning.h"
#include "pina_ceres/deform/network_skinning_field.h"
#include "pina_ceres/field/skinning_network.h"
#include "pina_ceres/fit/pretrain.h"
#include "pina_ceres/geometry/iso_surface.h"
#include "pina_ceres/util/parallel.h"

namespace pina {

Eigen::AlignedBox3d CanonicalAvatarBox(const Avatar& avatar,
                                       const BodyModel& body,
                                       double padding) {
  CHECK_GE(padding, 0.0);
  const TriangleMesh canonical_body =
      CanonicalBodyMesh(body, avatar.betas, avatar.canonical_pose);
  Eigen::Vector3d box_min, box_max;
  canonical_body.BoundingBox(&box_min, &box_max);
  const Eigen::Vector3d margin = Eigen::Vector3d::Constant(padding);
  return Eigen::AlignedBox3d(box_min - margin, box_max + margin);
}

TriangleMesh CanonicalAvatarMesh(const Avatar& avatar,
                                 const PoseVector& conditioning_pose,
                                 const Eigen::AlignedBox3d& box,
                                 const MiseOptions& options,
                                 int64_t* num_evaluations) {
  TriangleMesh mesh = ExtractIsoSurfaceMise(
      box,
      options,
      [&](const Eigen::Matrix3Xd& points, Eigen::VectorXd* values) {
        *values = EvaluateAvatarSdf(avatar, points, conditioning_pose);
      },
      num_evaluations);
  KeepLargestComponent(&mesh);
  return mesh;
}

TriangleMesh SkinCanonicalMesh(const Avatar& avatar,
                               const CanonicalSkeleton& skeleton,
                               const TriangleMesh& canonical,
                               const PoseVector& pose,
                               const Eigen::Vector3d& translation) {
  const SkinningNetwork network(avatar.skinning_options);
  CHECK_EQ(static_cast<int>(avatar.skinning_parameters.size()),
           network.num_parameters());
  const NetworkSkinningField field(network, avatar.skinning_parameters.data());
  const FieldSkinning skinning(field, skeleton.Bones(pose, translation));

  const int num_vertices = canonical.num_vertices();
  Eigen::Matrix3Xd canonical_points(3, num_vertices);
  for (int v = 0; v < num_vertices; ++v) {
    canonical_points.col(v) = canonical.vertices[v];
  }
  // Chunks, so that each network pass stays in cache and threads share work.
  constexpr int kChunk = 4096;
  const int num_chunks = (num_vertices + kChunk - 1) / kChunk;
  TriangleMesh posed;
  posed.faces = canonical.faces;
  posed.vertex_colors = canonical.vertex_colors;
  posed.vertices.resize(num_vertices);
  ParallelFor(0, num_chunks, [&](int64_t chunk) {
    const int begin = static_cast<int>(chunk) * kChunk;
    const int count = std::min(kChunk, num_vertices - begin);
    Eigen::Matrix3Xd deformed;
    skinning.Deform(
        canonical_points.middleCols(begin, count), &deformed, nullptr, nullptr);
    for (int n = 0; n < count; ++n) posed.vertices[begin + n] = deformed.col(n);
  });
  return posed;
}

TriangleMesh PosedAvatarMesh(const Avatar& avatar,
                             const BodyModel& body,
                             const PoseVector& pose,
                             const Eigen::Vector3d& translation,
                             const MiseOptions& options) {
  const CanonicalSkeleton skeleton(BodyPoser(body, avatar.betas),
                                   avatar.canonical_pose);
  const TriangleMesh canonical = CanonicalAvatarMesh(
      avatar, pose, CanonicalAvatarBox(avatar, body), options);
  return SkinCanonicalMesh(avatar, skeleton, canonical, pose, translation);
}

}  // namespace pina
