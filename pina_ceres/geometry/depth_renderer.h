// Z-buffer rasterisation of a TriangleMesh into a depth image (synthetic depth
// frames, visibility, and depth-based tests of the fitting code), and the
// colour image of a render from the mesh's vertex colours (synthetic colour
// frames, coloured avatars).
#ifndef PINA_CERES_GEOMETRY_DEPTH_RENDERER_H_
#define PINA_CERES_GEOMETRY_DEPTH_RENDERER_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "pina_ceres/geometry/camera.h"
#include "pina_ceres/geometry/triangle_mesh.h"
#include "pina_ceres/io/image_io.h"

namespace pina {

struct DepthRenderOptions {
  // Triangles with a corner closer than this (metres, camera z) are skipped
  // rather than clipped, so meshes must lie beyond the near plane to render
  // completely.
  double near_plane = 0.05;
  // Skip triangles facing away from the camera (counter-clockwise from outside
  // meshes).
  bool cull_back_faces = false;
};

struct DepthRender {
  int width = 0;
  int height = 0;
  std::vector<float>
      depth;  // Row-major camera z in metres; 0 where no triangle is hit.
  std::vector<int>
      face;  // Visible face per pixel; -1 where no triangle is hit.

  float depth_at(int x, int y) const {
    return depth[static_cast<size_t>(y) * width + x];
  }
  int face_at(int x, int y) const {
    return face[static_cast<size_t>(y) * width + x];
  }
};

// Renders `mesh` for a pinhole camera (pixel centres at integer coordinates).
// Coverage is decided exactly on vertices snapped to 1/256 pixel with a
// tie-breaking rule, so the triangles of a closed or
// watertight-with-shared-edges mesh leave neither holes nor double hits along
// shared edges. Depth is perspective correct (1/z interpolated in screen
// space). Triangles with a corner beyond 2^21 pixels from the image origin are
// skipped (they can only occur right at the near plane). Parallel over bands of
// image rows.
DepthRender RenderDepth(
    const TriangleMesh& mesh,
    const CameraIntrinsics& camera,
    const Eigen::Isometry3d& cam_from_world,
    const DepthRenderOptions& options = DepthRenderOptions());

// 16-bit depth image: round(depth / depth_scale) (depth_scale in metres per
// unit, 1 mm by default); depths beyond the 16-bit range become 0 (no
// measurement).
Image<uint16_t> DepthToImage(const DepthRender& render,
                             double depth_scale = 0.001);
// 255 where a triangle is hit, 0 elsewhere.
Image<uint8_t> DepthMask(const DepthRender& render);

// 8-bit RGB image of `render` (made by RenderDepth from `mesh`, `camera` and
// `cam_from_world`): at every hit pixel the mesh's vertex_colors ([0, 1],
// written as round(255 c)) interpolated with the barycentric coordinates of the
// visible point (perspective correct: the point is the pixel's ray at the
// rendered depth), pure colour without shading; `background` where no triangle
// is hit. CHECK-fails unless the mesh has one colour per vertex.
Image<uint8_t> RenderVertexColors(const DepthRender& render,
                                  const TriangleMesh& mesh,
                                  const CameraIntrinsics& camera,
                                  const Eigen::Isometry3d& cam_from_world,
                                  const Eigen::Vector3f& background);

}  // namespace pina

#endif  // PINA_CERES_GEOMETRY_DEPTH_RENDERER_H_
