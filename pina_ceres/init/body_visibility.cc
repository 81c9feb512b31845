#include "pina_ceres/init/body_visibility.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>

#include "pina_ceres/geometry/depth_renderer.h"

namespace pina {

VisibleVertices FindVisibleVertices(const TriangleMesh& mesh,
                                    const CameraIntrinsics& camera,
                                    const Eigen::Isometry3d& cam_from_world,
                                    int render_width,
                                    double occlusion_tolerance) {
  CHECK_EQ(mesh.vertex_normals.size(), mesh.vertices.size());
  const double scale =
      std::min(1.0, static_cast<double>(render_width) / camera.width);
  CameraIntrinsics small = camera;
  small.width = std::max(2, static_cast<int>(std::round(camera.width * scale)));
  small.height =
      std::max(2, static_cast<int>(std::round(camera.height * scale)));
  small.fx *= scale;
  small.fy *= scale;
  small.cx = (camera.cx + 0.5) * scale - 0.5;
  small.cy = (camera.cy + 0.5) * scale - 0.5;
  const DepthRender render = RenderDepth(mesh, small, cam_from_world);
  const Eigen::Vector3d camera_center = cam_from_world.inverse().translation();
  VisibleVertices result;
  double depth_sum = 0;
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    const Eigen::Vector3d& x = mesh.vertices[v];
    if (mesh.vertex_normals[v].dot(camera_center - x) <= 0) continue;
    const Eigen::Vector3d in_camera = cam_from_world * x;
    if (in_camera.z() <= 0) continue;
    const Eigen::Vector2d pixel = small.Project(in_camera);
    const int px = static_cast<int>(std::round(pixel.x()));
    const int py = static_cast<int>(std::round(pixel.y()));
    if (px < 0 || py < 0 || px >= small.width || py >= small.height) continue;
    const float rendered = render.depth_at(px, py);
    if (rendered <= 0 || in_camera.z() > rendered + occlusion_tolerance) {
      continue;
    }
    result.vertices.push_back(v);
    depth_sum += in_camera.z();
  }
  if (!result.vertices.empty()) {
    result.mean_depth = depth_sum / result.vertices.size();
  }
  return result;
}

ObservedDepthMap::ObservedDepthMap(const FrameObservation& frame,
                                   const CameraIntrinsics& camera,
                                   const Eigen::Isometry3d& cam_from_world) {
  CHECK_GT(camera.width, 0);
  CHECK_GT(camera.height, 0);
  // Cells of about two sample spacings: the points are a uniform draw from
  // the person's pixels (the mask's area).
  int area = 0;
  if (frame.mask_distance != nullptr) {
    for (int y = 0; y < frame.mask_distance->height(); ++y) {
      for (int x = 0; x < frame.mask_distance->width(); ++x) {
        area += frame.mask_distance->At(x, y) <= 0;
      }
    }
  }
  if (area == 0) area = camera.width * camera.height / 8;
  const double spacing = std::sqrt(static_cast<double>(area) /
                                   std::max<size_t>(1, frame.points.size()));
  cell_ = std::clamp(2.0 * spacing, 2.0, 64.0);
  columns_ = static_cast<int>(std::ceil(camera.width / cell_));
  rows_ = static_cast<int>(std::ceil(camera.height / cell_));
  depth_.assign(static_cast<size_t>(columns_) * rows_, 0.0f);
  for (const Eigen::Vector3d& point : frame.points) {
    const Eigen::Vector3d in_camera = cam_from_world * point;
    if (in_camera.z() <= 0) continue;
    const Eigen::Vector2d pixel = camera.Project(in_camera);
    const int column = static_cast<int>(std::floor((pixel.x() + 0.5) / cell_));
    const int row = static_cast<int>(std::floor((pixel.y() + 0.5) / cell_));
    if (column < 0 || row < 0 || column >= columns_ || row >= rows_) continue;
    float& cell = depth_[static_cast<size_t>(row) * columns_ + column];
    if (cell == 0 || in_camera.z() < cell) {
      cell = static_cast<float>(in_camera.z());
    }
  }
}

ObservedDepthMap::Depths ObservedDepthMap::DepthAt(
    const Eigen::Vector2d& pixel) const {
  const int column = static_cast<int>(std::floor((pixel.x() + 0.5) / cell_));
  const int row = static_cast<int>(std::floor((pixel.y() + 0.5) / cell_));
  const auto at = [&](int c, int r) -> double {
    if (c < 0 || r < 0 || c >= columns_ || r >= rows_) return 0;
    return depth_[static_cast<size_t>(r) * columns_ + c];
  };
  Depths depths;
  depths.nearest = at(column, row);
  for (int dr = -1; dr <= 1; ++dr) {
    for (int dc = -1; dc <= 1; ++dc) {
      const double depth = at(column + dc, row + dr);
      if (depth > 0 &&
          (depths.nearest_around == 0 || depth < depths.nearest_around)) {
        depths.nearest_around = depth;
      }
    }
  }
  return depths;
}

std::vector<VertexEvidence> ClassifyVisibleVertices(
    const TriangleMesh& mesh,
    const std::vector<int>& visible,
    const FrameObservation& frame,
    const ObservedDepthMap& observed,
    const CameraIntrinsics& camera,
    const Eigen::Isometry3d& cam_from_world,
    const EvidenceOptions& options,
    std::vector<double>* in_front_depth) {
  std::vector<VertexEvidence> evidence(visible.size(),
                                       VertexEvidence::kUnknown);
  if (in_front_depth != nullptr) in_front_depth->assign(visible.size(), 0.0);
  const Eigen::Vector3d camera_center = cam_from_world.inverse().translation();
  const bool have_normals = mesh.vertex_normals.size() == mesh.vertices.size();
  for (size_t i = 0; i < visible.size(); ++i) {
    const Eigen::Vector3d& x = mesh.vertices[visible[i]];
    if (have_normals && options.min_facing_cosine > 0 &&
        mesh.vertex_normals[visible[i]].dot((camera_center - x).normalized()) <
            options.min_facing_cosine) {
      continue;  // Grazing: unknown.
    }
    const Eigen::Vector3d in_camera = cam_from_world * x;
    const Eigen::Vector2d pixel = camera.Project(in_camera);
    if (frame.mask_distance != nullptr &&
        frame.mask_distance->Sample(pixel.x(), pixel.y()) >
            options.mask_tolerance) {
      evidence[i] = VertexEvidence::kInFront;
      continue;
    }
    const ObservedDepthMap::Depths depths = observed.DepthAt(pixel);
    if (depths.nearest_around <= 0) continue;
    if (in_camera.z() < depths.nearest_around - options.depth_tolerance) {
      evidence[i] = VertexEvidence::kInFront;
      if (in_front_depth != nullptr) {
        (*in_front_depth)[i] = depths.nearest_around;
      }
    } else if (depths.nearest > 0 &&
               in_camera.z() > depths.nearest + options.depth_tolerance) {
      evidence[i] = VertexEvidence::kHidden;
    } else {
      evidence[i] = VertexEvidence::kExplained;
    }
  }
  return evidence;
}

MeshEvidence FindMeshEvidence(const TriangleMesh& mesh,
                              const FrameObservation& frame,
                              const CameraIntrinsics& camera,
                              const Eigen::Isometry3d& cam_from_world,
                              int render_width,
                              double occlusion_tolerance,
                              const EvidenceOptions& options) {
  MeshEvidence result;
  result.visible = FindVisibleVertices(
      mesh, camera, cam_from_world, render_width, occlusion_tolerance);
  const ObservedDepthMap observed(frame, camera, cam_from_world);
  result.evidence = ClassifyVisibleVertices(mesh,
                                            result.visible.vertices,
                                            frame,
                                            observed,
                                            camera,
                                            cam_from_world,
                                            options,
                                            &result.in_front_depth);
  return result;
}

BodyEvidence CountEvidence(const std::vector<VertexEvidence>& evidence) {
  BodyEvidence counts;
  counts.visible = static_cast<int>(evidence.size());
  for (const VertexEvidence e : evidence) {
    switch (e) {
      case VertexEvidence::kExplained:
        ++counts.explained;
        break;
      case VertexEvidence::kHidden:
        ++counts.hidden;
        break;
      case VertexEvidence::kInFront:
        ++counts.in_front;
        break;
      case VertexEvidence::kUnknown:
        ++counts.unknown;
        break;
    }
  }
  return counts;
}

}  // namespace pina
