// A learned avatar as a rigged glTF 2.0 binary (.glb): its canonical mesh
// skinned to the 24-joint skeleton with linear blend skinning, for game
// engines and DCC tools (pina_export).
//
// What the file holds:
//   mesh       the canonical mesh (POSITION with min/max, NORMAL, indices),
//              with JOINTS_0 / WEIGHTS_0: the 4 largest of the skinning
//              network's 24 weights at each vertex, renormalised to sum to 1;
//   skeleton   24 joint nodes named and parented as the body model's joints
//              (kJointNames, BodyModel::parents), in the bind pose: the
//              avatar's canonical pose (e.g. the Da-pose). A joint's local
//              transform is [Rodrigues(pose_i) | j_i - j_parent] (the root's
//              translation is j_0), so its global transform is the body
//              model's joint frame, and the inverse bind matrices are the
//              inverses of the canonical pose's global joint transforms;
//   skin       those joints, the skinned mesh on its own root node, and one
//              scene holding the mesh node and the root joint;
//   animation  optionally, a motion: every joint's rotation (quaternions) and
//              the root's translation, one keyframe per frame, LINEAR.
// glTF's skinning, v' = sum_j w_j Global_j(pose) IBM_j v, is then the
// library's forward skinning (CanonicalSkeleton: B_j = G_j(pose)
// G_j(canonical)^-1) with the 4 weights. What is lost: the shape network's
// pose-dependent detail (the mesh is extracted once, at the canonical pose)
// and the weights beyond the 4 largest.
//
// Coordinates are the body model's (metres, +y up, as glTF). The writer uses
// tinygltf, a private dependency of this module.
#ifndef PINA_CERES_FIT_GLTF_EXPORT_H_
#define PINA_CERES_FIT_GLTF_EXPORT_H_

#include <Eigen/Core>
#include <array>
#include <string>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/fit/avatar.h"
#include "pina_ceres/geometry/triangle_mesh.h"

namespace pina {

// glTF's JOINTS_0 / WEIGHTS_0 hold 4 influences per vertex.
inline constexpr int kGltfInfluences = 4;

struct VertexInfluences {
  std::array<int, kGltfInfluences> joints;      // Largest weight first.
  std::array<double, kGltfInfluences> weights;  // Sum to 1.
};

// The kGltfInfluences largest of `weights` (24 non-negative values, not all
// zero; ties go to the lower joint), renormalised to sum to 1.
VertexInfluences LargestInfluences(
    const Eigen::Ref<const Eigen::VectorXd>& weights);

struct GltfExportOptions {
  double frames_per_second = 30.0;  // Of the animation's keyframes.
  std::string animation_name = "motion";
};

// The .glb bytes of `avatar` (whose body model is `body`) with the canonical
// mesh `canonical` (e.g. CanonicalAvatarMesh at the canonical pose; its
// vertex normals are used when it has them, else area-weighted ones; its
// vertex colours, when it has one per vertex, become COLOR_0, linearised
// from sRGB) and,
// when `motion` is not null, its frames as an animation (translations and
// poses of `motion`; its betas are ignored). CHECKs a mesh with faces and a
// 24-bone skinning network (CheckAvatarMatchesBody checks user input).
std::string RiggedGltfBinary(const Avatar& avatar,
                             const BodyModel& body,
                             const TriangleMesh& canonical,
                             const PoseSequence* motion,
                             const GltfExportOptions& options = {});

// RiggedGltfBinary written to `path` atomically (util/file.h).
void WriteRiggedGltf(const std::string& path,
                     const Avatar& avatar,
                     const BodyModel& body,
                     const TriangleMesh& canonical,
                     const PoseSequence* motion,
                     const GltfExportOptions& options = {});

}  // namespace pina

#endif  // PINA_CERES_FIT_GLTF_EXPORT_H_
