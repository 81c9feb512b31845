// Shaded previews of triangle meshes: side-by-side panels, one per mesh, each
// scaled to fill its panel, smooth-shaded clay on a white background (what
// pina_body's preview.png shows; usable for fitted avatars and animations);
// a mesh with vertex colours is shaded with those instead of clay.
#ifndef PINA_CERES_GEOMETRY_MESH_PREVIEW_H_
#define PINA_CERES_GEOMETRY_MESH_PREVIEW_H_

#include <cstdint>
#include <string>
#include <vector>

#include "pina_ceres/geometry/triangle_mesh.h"
#include "pina_ceres/io/image_io.h"

namespace pina {

struct MeshPreviewOptions {
  // Width of every panel in pixels; 0: each panel as wide as its mesh needs to
  // fill the panel height (at least panel_height / 3).
  int panel_width = 0;
  int panel_height = 420;
  // Camera direction per panel, degrees about the world's vertical (y) axis:
  // 0 looks from the front (from +z along -z, y up), positive values move the
  // camera towards +x (a body's left in SMPL axes). Empty: every panel from the
  // front; otherwise one entry per mesh. The camera always looks slightly down
  // (0.12 rad), so that depth reads.
  std::vector<double> view_yaw_degrees;
};

// Width RenderMeshPreview gives the panel of `mesh` seen from
// `view_yaw_degrees` (options.panel_width when it is positive).
int MeshPreviewPanelWidth(const TriangleMesh& mesh,
                          double view_yaw_degrees,
                          const MeshPreviewOptions& options);

// Side-by-side shaded renders, left to right in the order of `meshes`, RGB
// (3 channels), options.panel_height tall. A mesh without faces (or of zero
// size on screen) gets a blank white panel (options.panel_width wide, or
// panel_height / 3 when that is 0). Deterministic. CHECK-fails on an empty
// `meshes`, panel_height < 1, panel_width < 0 or a view_yaw_degrees that is
// neither empty nor one per mesh (tools validate their flags first).
Image<uint8_t> RenderMeshPreview(const std::vector<TriangleMesh>& meshes,
                                 const MeshPreviewOptions& options);

// RenderMeshPreview written as a PNG (atomically).
void WriteMeshPreview(const std::string& path,
                      const std::vector<TriangleMesh>& meshes,
                      const MeshPreviewOptions& options);

}  // namespace pina

#endif  // PINA_CERES_GEOMETRY_MESH_PREVIEW_H_
