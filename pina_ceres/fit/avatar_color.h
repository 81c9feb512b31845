// Appearance of a learned avatar from the colour frames registered to the
// depth (issue 13, item 1): a texture fused per vertex of the canonical mesh
// through the avatar's own correspondences, and its lookup for any mesh
// extracted in canonical space later (pina_animate re-extracts meshes).
//
// Fusion, for every vertex of the canonical mesh and every frame: the vertex
// is forward-skinned to the frame's pose (the learned skinning network), moved
// into the depth camera and kept only when it is visible there:
//   - its posed normal faces the camera (cosine of the view angle at least
//     min_view_cosine);
//   - it is the front surface of the posed avatar itself (a z-buffer of the
//     posed mesh at its pixel within self_occlusion_tolerance);
//   - the observed depth at its pixel agrees with it (within depth_tolerance):
//     something in front that the avatar does not model (an occluder, a
//     misfit limb) rejects it;
//   - it is not at a silhouette edge: every pixel within edge_margin of its
//     pixel is a person pixel with a depth within depth_jump of its own, so
//     neither the background nor a depth discontinuity can bleed into it
//     through a small misregistration.
// A kept vertex samples the colour image (bilinear) where it projects in the
// colour camera (ColorRegistration: its intrinsics and the rigid transform
// from the depth camera; the identity and the depth intrinsics for aligned
// images). Its colour is a robust mean over the frames: the per-channel
// median of its samples, then the mean of the samples within outlier_distance
// of it, weighted by the view cosine. Vertices no frame saw get the mean of
// their coloured mesh neighbours, layer by layer from the seen ones
// (diffusion over the mesh); a part of the mesh no frame saw at all gets the
// mean colour of the seen vertices.
//
// What it is not: one colour per vertex, no view-dependent effects (the
// frames' shading is averaged in), no pose-dependent detail (a wrinkle's
// shading is the mean over poses), and the resolution is that of the mesh.
#ifndef PINA_CERES_FIT_AVATAR_COLOR_H_
#define PINA_CERES_FIT_AVATAR_COLOR_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <vector>

#include "pina_ceres/body/skeleton.h"
#include "pina_ceres/deform/canonical_skeleton.h"
#include "pina_ceres/fit/avatar.h"
#include "pina_ceres/geometry/camera.h"
#include "pina_ceres/geometry/triangle_mesh.h"
#include "pina_ceres/io/image_io.h"

namespace pina {

class MeshDistanceField;

// Where the colour camera is relative to the depth camera.
struct ColorRegistration {
  CameraIntrinsics depth_camera;
  CameraIntrinsics color_camera;  // The colour images' size and intrinsics.
  // Depth camera frame -> colour camera frame.
  Eigen::Isometry3d color_from_depth = Eigen::Isometry3d::Identity();

  // Colour images aligned with the depth: the same camera, no transform.
  static ColorRegistration Aligned(const CameraIntrinsics& camera) {
    ColorRegistration registration;
    registration.depth_camera = camera;
    registration.color_camera = camera;
    return registration;
  }
};

// One frame: the colour image and the observation it is checked against.
struct ColorFrame {
  Image<uint8_t> color;        // RGB, registration.color_camera's size.
  Image<uint16_t> depth;       // The depth image (depth camera's size).
  double depth_scale = 0.001;  // Metres per depth unit.
  Image<uint8_t> mask;         // Person mask; empty: every pixel with depth.
  // World -> depth camera (the world of the poses).
  Eigen::Isometry3d cam_from_world = Eigen::Isometry3d::Identity();
};

struct ColorFusionOptions {
  double min_view_cosine = 0.3;            // About 72 degrees.
  double self_occlusion_tolerance = 0.02;  // Metres.
  double depth_tolerance = 0.03;           // Metres.
  // Silhouette edges: a sample whose pixel is within edge_rejection pixels
  // of an edge is rejected, and one within edge_margin pixels weighs less
  // (linearly, full weight beyond edge_margin).
  int edge_rejection = 1;    // Pixels.
  int edge_margin = 3;       // Pixels.
  double depth_jump = 0.05;  // Metres.
  // Colour distance ([0, 1] RGB, Euclidean) from the median beyond which a
  // sample is an outlier.
  double outlier_distance = 0.15;
};

struct ColorFusionResult {
  std::vector<Eigen::Vector3f> colors;  // Per vertex, [0, 1].
  std::vector<int> num_samples;         // Frames that saw each vertex.
  int num_unseen = 0;                   // Vertices coloured from neighbours.
  int num_unreached = 0;  // Of those, vertices given the mean colour.
};

// Fuses the colours of `mesh`'s vertices, whose positions in frame f (world
// coordinates) are posed_vertices[f] (the same vertex order; faces from
// `mesh`), from frames[f]. CHECK-fails when the counts of frames and posed
// vertices disagree or an image's size is not `registration`'s (tools
// validate their images first). Multithreaded.
ColorFusionResult FuseVertexColors(
    const TriangleMesh& mesh,
    const std::vector<std::vector<Eigen::Vector3d>>& posed_vertices,
    const std::vector<ColorFrame>& frames,
    const ColorRegistration& registration,
    const ColorFusionOptions& options = ColorFusionOptions());

// FuseVertexColors for an avatar's canonical mesh: posed in frame f by
// SkinCanonicalMesh at poses[f] and translations[f].
ColorFusionResult FuseAvatarColors(
    const Avatar& avatar,
    const CanonicalSkeleton& skeleton,
    const TriangleMesh& canonical,
    const std::vector<PoseVector>& poses,
    const std::vector<Eigen::Vector3d>& translations,
    const std::vector<ColorFrame>& frames,
    const ColorRegistration& registration,
    const ColorFusionOptions& options = ColorFusionOptions());

// A colour for every point of canonical space: the colour at the closest point
// of a coloured canonical mesh (its corners' colours, barycentric). Colours
// meshes extracted later at another pose's conditioning or resolution.
class CanonicalColorField {
 public:
  // `colored` needs one colour per vertex and at least one face.
  explicit CanonicalColorField(const TriangleMesh& colored);
  ~CanonicalColorField();

  Eigen::Vector3f ColorAt(const Eigen::Vector3d& canonical_point) const;
  // Sets mesh->vertex_colors from its (canonical) vertices. Multithreaded.
  void ColorMesh(TriangleMesh* mesh) const;

 private:
  TriangleMesh colored_;
  std::unique_ptr<MeshDistanceField> distance_;
};

}  // namespace pina

#endif  // PINA_CERES_FIT_AVATAR_COLOR_H_
