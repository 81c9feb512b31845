// Meshes of a learned avatar: the zero level set of its shape network in
// canonical space, extracted by MISE (geometry/mise.h) at a given pose's
// conditioning, and the posed mesh, that canonical mesh forward-skinned with
// the avatar's skinning network,
//   x_d = sum_i w_i(x_c) B_i(pose, translation) [x_c; 1],
// with the bones of CanonicalSkeleton (canonical space -> posed space). This
// is how an avatar is animated with new motions (pina_animate).
#ifndef PINA_CERES_FIT_AVATAR_MESH_H_
#define PINA_CERES_FIT_AVATAR_MESH_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/skeleton.h"
#include "pina_ceres/deform/canonical_skeleton.h"
#include "pina_ceres/fit/avatar.h"
#include "pina_ceres/geometry/mise.h"
#include "pina_ceres/geometry/triangle_mesh.h"

namespace pina {

// The canonical region meshes are extracted from: the bounding box of the
// avatar's body (betas) in its canonical pose, padded by `padding` metres on
// every side (0.1 m: PretrainOptions::box_padding, the region the shape
// network was supervised in).
Eigen::AlignedBox3d CanonicalAvatarBox(const Avatar& avatar,
                                       const BodyModel& body,
                                       double padding = 0.1);

// The zero level set of the shape network conditioned on `conditioning_pose`
// (its body-pose values; ignored without pose conditioning) inside `box`, by
// MISE with EvaluateAvatarSdf (batched, multithreaded), largest component
// kept. `num_evaluations`, when not null, receives the SDF evaluations.
TriangleMesh CanonicalAvatarMesh(const Avatar& avatar,
                                 const PoseVector& conditioning_pose,
                                 const Eigen::AlignedBox3d& box,
                                 const MiseOptions& options,
                                 int64_t* num_evaluations = nullptr);

// `canonical` (a canonical-space mesh of the avatar) forward-skinned to
// (pose, translation) with the skinning network's weights at its vertices;
// faces and vertex colours are kept, normals are dropped. `skeleton` must be
// the avatar's: CanonicalSkeleton(BodyPoser(body, avatar.betas),
// avatar.canonical_pose). Multithreaded.
TriangleMesh SkinCanonicalMesh(const Avatar& avatar,
                               const CanonicalSkeleton& skeleton,
                               const TriangleMesh& canonical,
                               const PoseVector& pose,
                               const Eigen::Vector3d& translation);

// The avatar at (pose, translation): CanonicalAvatarMesh conditioned on
// `pose` in CanonicalAvatarBox(avatar, body), skinned by SkinCanonicalMesh.
// `body` is the body model the avatar was learned on.
TriangleMesh PosedAvatarMesh(const Avatar& avatar,
                             const BodyModel& body,
                             const PoseVector& pose,
                             const Eigen::Vector3d& translation,
                             const MiseOptions& options);

}  // namespace pina

#endif  // PINA_CERES_FIT_AVATAR_MESH_H_
