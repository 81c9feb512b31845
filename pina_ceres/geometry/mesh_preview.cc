// Shaded mesh previews: per panel, a depth render (visible face and depth per
// sample) shaded with interpolated vertex normals under a fixed set of lights,
// supersampled and gamma-encoded.
#include "pina_ceres/geometry/mesh_preview.h"

#include <glog/logging.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "pina_ceres/geometry/camera.h"
#include "pina_ceres/geometry/depth_renderer.h"
#include "pina_ceres/geometry/triangle.h"

namespace pina {
namespace {

// The preview camera is slightly above the mesh (radians of downward pitch),
// so that depth reads in every body pose.
constexpr double kViewPitch = -0.12;
// Fraction of the panel the mesh's bounding box fills along its limiting axis.
constexpr double kFill = 0.92;
// Each panel is rendered at this many samples per pixel and axis, then
// box-filtered (anti-aliased silhouettes).
constexpr int kSupersample = 3;
// Camera distance from the box centre for meshes whose largest extent lies in
// [kMinNominalExtent, kMaxNominalExtent] (bodies in metres): far enough for
// little perspective. Outside that range the distance (and the near plane)
// scale with the mesh, so that any mesh is seen with at most that perspective
// and stays in front of the near plane.
constexpr double kCameraDistance = 6.0;
constexpr double kMinNominalExtent = 0.5;
constexpr double kMaxNominalExtent = 3.0;
constexpr double kNearPlane = 0.05;
// Automatic panels are at least this fraction of the panel height wide (narrow
// meshes keep some room) and at most this multiple of it (a flat horizontal
// mesh would otherwise ask for an unbounded width).
constexpr int kMinWidthDivisor = 3;
constexpr double kMaxWidthFactor = 8.0;

Eigen::Matrix3d WorldFromView(double yaw_degrees) {
  return Eigen::AngleAxisd(yaw_degrees * M_PI / 180.0, Eigen::Vector3d::UnitY())
             .toRotationMatrix() *
         Eigen::AngleAxisd(kViewPitch, Eigen::Vector3d::UnitX())
             .toRotationMatrix();
}

// The mesh's bounding box in the view frame (x right, y up, z towards the
// camera).
void ViewBox(const TriangleMesh& mesh,
             const Eigen::Matrix3d& world_from_view,
             Eigen::Vector3d* min_corner,
             Eigen::Vector3d* max_corner) {
  *min_corner = Eigen::Vector3d::Constant(1e300);
  *max_corner = -*min_corner;
  for (const Eigen::Vector3d& v : mesh.vertices) {
    const Eigen::Vector3d in_view = world_from_view.transpose() * v;
    *min_corner = min_corner->cwiseMin(in_view);
    *max_corner = max_corner->cwiseMax(in_view);
  }
}

// False for meshes that would leave their panel blank anyway (no faces, or a
// box of zero (or non-finite) size on screen), which the camera fit cannot
// handle.
bool HasScreenExtent(const TriangleMesh& mesh,
                     const Eigen::Vector3d& min_corner,
                     const Eigen::Vector3d& max_corner) {
  if (mesh.faces.empty()) return false;
  const Eigen::Vector3d extent = max_corner - min_corner;
  if (!extent.allFinite()) return false;
  return extent.x() > 0.0 || extent.y() > 0.0;
}

double ViewYaw(const MeshPreviewOptions& options, size_t mesh_index) {
  return options.view_yaw_degrees.empty()
             ? 0.0
             : options.view_yaw_degrees[mesh_index];
}

// Area-weighted vertex normals (for smooth shading: faceted triangles, e.g.
// from marching tetrahedra, would otherwise show).
std::vector<Eigen::Vector3d> VertexNormals(const TriangleMesh& mesh) {
  std::vector<Eigen::Vector3d> normals(mesh.num_vertices(),
                                       Eigen::Vector3d::Zero());
  for (const Eigen::Vector3i& face : mesh.faces) {
    const Eigen::Vector3d area_normal =
        (mesh.vertices[face[1]] - mesh.vertices[face[0]])
            .cross(mesh.vertices[face[2]] - mesh.vertices[face[0]]);
    for (int c = 0; c < 3; ++c) normals[face[c]] += area_normal;
  }
  for (Eigen::Vector3d& normal : normals) normal.normalize();
  return normals;
}

void FillBlankPanel(int left,
                    int panel_width,
                    int panel_height,
                    Image<uint8_t>* image) {
  for (int y = 0; y < panel_height; ++y) {
    for (int x = 0; x < panel_width; ++x) {
      for (int c = 0; c < 3; ++c) image->at(left + x, y, c) = 255;
    }
  }
}

// Renders `mesh`, scaled to fill the panel, into image columns [left, left +
// panel_width).
void RenderPanel(const TriangleMesh& mesh,
                 double yaw_degrees,
                 int left,
                 int panel_width,
                 int panel_height,
                 Image<uint8_t>* image) {
  const Eigen::Matrix3d world_from_view = WorldFromView(yaw_degrees);
  Eigen::Vector3d min_corner, max_corner;
  ViewBox(mesh, world_from_view, &min_corner, &max_corner);
  if (!HasScreenExtent(mesh, min_corner, max_corner)) {
    FillBlankPanel(left, panel_width, panel_height, image);
    return;
  }
  const Eigen::Vector3d center =
      world_from_view * (0.5 * (min_corner + max_corner));
  const double largest_extent = (max_corner - min_corner).maxCoeff();
  const double distance_scale =
      largest_extent < kMinNominalExtent   ? largest_extent / kMinNominalExtent
      : largest_extent > kMaxNominalExtent ? largest_extent / kMaxNominalExtent
                                           : 1.0;
  const double camera_distance = kCameraDistance * distance_scale;
  // Fit the box's front face (nearest the camera, hence largest on screen).
  const double fit_distance =
      camera_distance - 0.5 * (max_corner.z() - min_corner.z());
  const double extent_x = max_corner.x() - min_corner.x();
  const double extent_y = max_corner.y() - min_corner.y();
  const int width = kSupersample * panel_width,
            height = kSupersample * panel_height;
  CameraIntrinsics camera;
  camera.width = width;
  camera.height = height;
  camera.fx = camera.fy = std::min(kFill * width * fit_distance / extent_x,
                                   kFill * height * fit_distance / extent_y);
  camera.cx = 0.5 * (width - 1);
  camera.cy = 0.5 * (height - 1);
  // Camera frame x right, y down, z forward: view (x, y, z) -> camera (x, -y,
  // -z), from an eye camera_distance in front of the centre.
  Eigen::Isometry3d cam_from_world = Eigen::Isometry3d::Identity();
  cam_from_world.linear() =
      Eigen::Vector3d(1, -1, -1).asDiagonal() * world_from_view.transpose();
  const Eigen::Vector3d eye =
      center + world_from_view * Eigen::Vector3d(0, 0, camera_distance);
  cam_from_world.translation() = -(cam_from_world.linear() * eye);
  const Eigen::Isometry3d world_from_cam = cam_from_world.inverse();
  DepthRenderOptions render_options;
  render_options.near_plane = kNearPlane * distance_scale;
  const DepthRender render =
      RenderDepth(mesh, camera, cam_from_world, render_options);
  const std::vector<Eigen::Vector3d> normals = VertexNormals(mesh);

  // Lights in the view frame: a warm key light from the upper left, a cool fill
  // from the right, a sky term from above and a rim light from behind that
  // separates the silhouette from the white background.
  const Eigen::Vector3d key =
      world_from_view * Eigen::Vector3d(-0.6, 0.6, 0.55).normalized();
  const Eigen::Vector3d fill =
      world_from_view * Eigen::Vector3d(0.85, 0.05, 0.5).normalized();
  const Eigen::Vector3d rim =
      world_from_view * Eigen::Vector3d(0.4, 0.3, -1.0).normalized();
  const Eigen::Vector3d key_color(1.0, 0.94, 0.85), fill_color(0.6, 0.68, 0.85);
  const Eigen::Vector3d kClay(0.8, 0.66, 0.56);
  const bool colored = !mesh.vertex_colors.empty();
  CHECK(!colored || mesh.vertex_colors.size() == mesh.vertices.size());
  auto shade = [&](int x, int y) -> Eigen::Vector3d {
    const int face = render.face_at(x, y);
    if (face < 0) return Eigen::Vector3d::Ones();  // White background (linear).
    const Eigen::Vector3i& corners = mesh.faces[face];
    const Eigen::Vector3d point =
        world_from_cam * camera.BackProject(x, y, render.depth_at(x, y));
    const Eigen::Vector3d weights =
        BarycentricCoordinates(point,
                               mesh.vertices[corners[0]],
                               mesh.vertices[corners[1]],
                               mesh.vertices[corners[2]]);
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();
    for (int c = 0; c < 3; ++c) normal += weights[c] * normals[corners[c]];
    Eigen::Vector3d albedo = kClay;
    if (colored) {
      // Vertex colours are display values: to linear for the shading.
      Eigen::Vector3d display = Eigen::Vector3d::Zero();
      for (int c = 0; c < 3; ++c) {
        display += weights[c] * mesh.vertex_colors[corners[c]].cast<double>();
      }
      for (int c = 0; c < 3; ++c) {
        albedo[c] = std::pow(std::clamp(display[c], 0.0, 1.0), 2.2);
      }
    }
    normal.normalize();
    const Eigen::Vector3d to_eye = (eye - point).normalized();
    if (normal.dot(to_eye) < 0.0) normal = mesh.FaceNormal(face);
    const double sky = 0.5 + 0.5 * normal.y();
    const Eigen::Vector3d diffuse =
        0.03 * Eigen::Vector3d::Ones() +
        0.16 * sky * Eigen::Vector3d(0.85, 0.9, 1.0) +
        1.0 * std::max(0.0, normal.dot(key)) * key_color +
        0.28 * std::max(0.0, normal.dot(fill)) * fill_color;
    const Eigen::Vector3d half = (key + to_eye).normalized();
    const double specular =
        0.1 * std::pow(std::max(0.0, normal.dot(half)), 30.0);
    const double rim_light =
        0.3 * std::pow(1.0 - std::max(0.0, normal.dot(to_eye)), 3.0) *
        std::max(0.0, 0.3 + normal.dot(rim));
    return albedo.cwiseProduct(diffuse) +
           Eigen::Vector3d::Constant(specular + rim_light);
  };
  for (int y = 0; y < panel_height; ++y) {
    for (int x = 0; x < panel_width; ++x) {
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      for (int sy = 0; sy < kSupersample; ++sy) {
        for (int sx = 0; sx < kSupersample; ++sx) {
          sum += shade(kSupersample * x + sx, kSupersample * y + sy);
        }
      }
      const Eigen::Vector3d linear = sum / (kSupersample * kSupersample);
      for (int c = 0; c < 3; ++c) {
        // Linear to display (gamma 2.2).
        const double display =
            std::pow(std::clamp(linear[c], 0.0, 1.0), 1.0 / 2.2);
        image->at(left + x, y, c) =
            static_cast<uint8_t>(std::lround(255.0 * display));
      }
    }
  }
}

}  // namespace

int MeshPreviewPanelWidth(const TriangleMesh& mesh,
                          double view_yaw_degrees,
                          const MeshPreviewOptions& options) {
  CHECK_GE(options.panel_width, 0);
  CHECK_GE(options.panel_height, 1);
  if (options.panel_width > 0) return options.panel_width;
  const int min_width = std::max(1, options.panel_height / kMinWidthDivisor);
  Eigen::Vector3d min_corner, max_corner;
  ViewBox(mesh, WorldFromView(view_yaw_degrees), &min_corner, &max_corner);
  if (!HasScreenExtent(mesh, min_corner, max_corner)) return min_width;
  const Eigen::Vector3d extent = max_corner - min_corner;
  const double height = options.panel_height;
  const double width =
      std::min(kMaxWidthFactor * height,
               height * extent.x() / extent.y() + 2.0 * (1.0 - kFill) * height);
  return std::max(min_width, static_cast<int>(std::ceil(width)));
}

Image<uint8_t> RenderMeshPreview(const std::vector<TriangleMesh>& meshes,
                                 const MeshPreviewOptions& options) {
  CHECK(!meshes.empty()) << "RenderMeshPreview needs at least one mesh";
  CHECK(options.view_yaw_degrees.empty() ||
        options.view_yaw_degrees.size() == meshes.size())
      << "view_yaw_degrees: " << options.view_yaw_degrees.size()
      << " entries for " << meshes.size() << " meshes";
  std::vector<int> panel_widths;
  int total_width = 0;
  for (size_t i = 0; i < meshes.size(); ++i) {
    panel_widths.push_back(
        MeshPreviewPanelWidth(meshes[i], ViewYaw(options, i), options));
    total_width += panel_widths.back();
  }
  Image<uint8_t> preview(total_width, options.panel_height, 3);
  for (size_t i = 0, left = 0; i < meshes.size();
       left += panel_widths[i], ++i) {
    RenderPanel(meshes[i],
                ViewYaw(options, i),
                static_cast<int>(left),
                panel_widths[i],
                options.panel_height,
                &preview);
  }
  return preview;
}

void WriteMeshPreview(const std::string& path,
                      const std::vector<TriangleMesh>& meshes,
                      const MeshPreviewOptions& options) {
  WritePng(path, RenderMeshPreview(meshes, options));
}

}  // namespace pina
