// Per-vertex colour fusion with visibility tests, diffusion to unseen
// vertices, and the closest-point colour lookup in canonical space.
#include "pina_ceres/fit/avatar_color.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>

#include "pina_ceres/fit/avatar_mesh.h"
#include "pina_ceres/geometry/depth_renderer.h"
#include "pina_ceres/geometry/mesh_distance.h"
#include "pina_ceres/geometry/triangle.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

struct ColorSample {
  Eigen::Vector3f color;
  float weight;
};

// Observed depth in metres at (x, y): 0 outside the image, without a
// reading, or outside the mask.
double ObservedDepth(const ColorFrame& frame, int x, int y) {
  if (x < 0 || y < 0 || x >= frame.depth.width || y >= frame.depth.height) {
    return 0;
  }
  if (!frame.mask.pixels.empty() && frame.mask.at(x, y) == 0) return 0;
  return frame.depth.at(x, y) * frame.depth_scale;
}

// Whether (x, y) is a person pixel: inside the image and the mask, or with a
// depth reading when there is no mask.
bool IsPerson(const ColorFrame& frame, int x, int y) {
  if (x < 0 || y < 0 || x >= frame.depth.width || y >= frame.depth.height) {
    return false;
  }
  if (!frame.mask.pixels.empty()) return frame.mask.at(x, y) != 0;
  return frame.depth.at(x, y) != 0;
}

// Bilinear RGB in [0, 1] at (u, v) (pixel centres at integers); false outside
// the image.
bool SampleColor(const Image<uint8_t>& image,
                 const Eigen::Vector2d& uv,
                 Eigen::Vector3f* color) {
  const double x0 = std::floor(uv.x()), y0 = std::floor(uv.y());
  if (!(x0 >= 0 && y0 >= 0 && x0 + 1 < image.width && y0 + 1 < image.height)) {
    return false;
  }
  const int x = static_cast<int>(x0), y = static_cast<int>(y0);
  const float fx = static_cast<float>(uv.x() - x0);
  const float fy = static_cast<float>(uv.y() - y0);
  for (int c = 0; c < 3; ++c) {
    const float top = (1 - fx) * image.at(x, y, c) + fx * image.at(x + 1, y, c);
    const float bottom =
        (1 - fx) * image.at(x, y + 1, c) + fx * image.at(x + 1, y + 1, c);
    (*color)[c] = ((1 - fy) * top + fy * bottom) / 255.0f;
  }
  return true;
}

// The robust mean of one vertex's samples (see the header).
Eigen::Vector3f RobustMean(std::vector<ColorSample> samples,
                           double outlier_distance) {
  Eigen::Vector3f median;
  for (int c = 0; c < 3; ++c) {
    const auto middle = samples.begin() + samples.size() / 2;
    std::nth_element(samples.begin(),
                     middle,
                     samples.end(),
                     [c](const ColorSample& a, const ColorSample& b) {
                       return a.color[c] < b.color[c];
                     });
    median[c] = middle->color[c];
  }
  Eigen::Vector3f sum = Eigen::Vector3f::Zero();
  float total = 0;
  for (const ColorSample& sample : samples) {
    if ((sample.color - median).norm() > outlier_distance) continue;
    sum += sample.weight * sample.color;
    total += sample.weight;
  }
  return total > 0 ? Eigen::Vector3f(sum / total) : median;
}

// Colours the vertices with known[v] == false from their neighbours, one ring
// of the seen region at a time; returns how many stayed unreached (given the
// mean colour of the known ones).
int DiffuseColors(const TriangleMesh& mesh,
                  std::vector<char> known,
                  std::vector<Eigen::Vector3f>* colors) {
  const int num_vertices = mesh.num_vertices();
  std::vector<std::vector<int>> neighbours(num_vertices);
  for (const Eigen::Vector3i& face : mesh.faces) {
    for (int k = 0; k < 3; ++k) {
      neighbours[face[k]].push_back(face[(k + 1) % 3]);
      neighbours[face[k]].push_back(face[(k + 2) % 3]);
    }
  }
  std::vector<int> front;
  for (int v = 0; v < num_vertices; ++v) {
    if (!known[v]) front.push_back(v);
  }
  while (!front.empty()) {
    std::vector<int> next;
    std::vector<std::pair<int, Eigen::Vector3f>> updates;
    for (int v : front) {
      Eigen::Vector3f sum = Eigen::Vector3f::Zero();
      int count = 0;
      for (int n : neighbours[v]) {
        if (!known[n]) continue;
        sum += (*colors)[n];
        ++count;
      }
      if (count > 0) {
        updates.emplace_back(v, sum / static_cast<float>(count));
      } else {
        next.push_back(v);
      }
    }
    if (updates.empty()) break;  // The rest is not connected to a seen vertex.
    for (const auto& [v, color] : updates) {
      (*colors)[v] = color;
      known[v] = 1;
    }
    front.swap(next);
  }
  Eigen::Vector3f mean = Eigen::Vector3f::Zero();
  int num_known = 0;
  for (int v = 0; v < num_vertices; ++v) {
    if (!known[v]) continue;
    mean += (*colors)[v];
    ++num_known;
  }
  mean = num_known > 0 ? Eigen::Vector3f(mean / static_cast<float>(num_known))
                       : Eigen::Vector3f::Constant(0.5f);
  for (int v : front) (*colors)[v] = mean;
  return static_cast<int>(front.size());
}

}  // namespace

ColorFusionResult FuseVertexColors(
    const TriangleMesh& mesh,
    const std::vector<std::vector<Eigen::Vector3d>>& posed_vertices,
    const std::vector<ColorFrame>& frames,
    const ColorRegistration& registration,
    const ColorFusionOptions& options) {
  CHECK_EQ(posed_vertices.size(), frames.size());
  const int num_vertices = mesh.num_vertices();
  const CameraIntrinsics& depth_camera = registration.depth_camera;
  const CameraIntrinsics& color_camera = registration.color_camera;
  std::vector<std::vector<ColorSample>> samples(num_vertices);
  for (size_t f = 0; f < frames.size(); ++f) {
    const ColorFrame& frame = frames[f];
    CHECK_EQ(static_cast<int>(posed_vertices[f].size()), num_vertices);
    CHECK(frame.color.width == color_camera.width &&
          frame.color.height == color_camera.height &&
          frame.color.channels == 3);
    CHECK(frame.depth.width == depth_camera.width &&
          frame.depth.height == depth_camera.height);
    CHECK(frame.mask.pixels.empty() ||
          (frame.mask.width == depth_camera.width &&
           frame.mask.height == depth_camera.height));
    TriangleMesh posed;
    posed.vertices = posed_vertices[f];
    posed.faces = mesh.faces;
    posed.ComputeVertexNormals();
    const DepthRender self =
        RenderDepth(posed, depth_camera, frame.cam_from_world);
    const int margin = options.edge_margin;
    std::vector<char> seen(num_vertices, 0);
    std::vector<ColorSample> frame_samples(num_vertices);
    ParallelFor(0, num_vertices, [&](int64_t v) {
      const Eigen::Vector3d point = frame.cam_from_world * posed.vertices[v];
      if (!(point.z() > 1e-3)) return;
      const Eigen::Vector3d normal =
          frame.cam_from_world.linear() * posed.vertex_normals[v];
      const double view_cosine = -normal.dot(point.normalized());
      if (!(view_cosine >= options.min_view_cosine)) return;
      const Eigen::Vector2d pixel = depth_camera.Project(point);
      const int x = static_cast<int>(std::lround(pixel.x()));
      const int y = static_cast<int>(std::lround(pixel.y()));
      if (x < 0 || y < 0 || x >= depth_camera.width ||
          y >= depth_camera.height) {
        return;
      }
      const double front = self.depth_at(x, y);
      if (!(front > 0 &&
            point.z() - front < options.self_occlusion_tolerance)) {
        return;
      }
      const double observed = ObservedDepth(frame, x, y);
      if (!(observed > 0 &&
            std::abs(observed - point.z()) < options.depth_tolerance)) {
        return;
      }
      // Distance (pixels, square rings) to the nearest background pixel or
      // depth discontinuity (either way); pixels without a reading inside
      // the mask (sensor dropout) say nothing.
      int edge_distance = margin + 1;
      for (int ring = 1; ring <= margin && edge_distance > margin; ++ring) {
        for (int dy = -ring; dy <= ring; ++dy) {
          for (int dx = -ring; dx <= ring; ++dx) {
            if (std::max(std::abs(dx), std::abs(dy)) != ring) continue;
            const double near = ObservedDepth(frame, x + dx, y + dy);
            if (!IsPerson(frame, x + dx, y + dy) ||
                (near > 0 && std::abs(near - observed) >= options.depth_jump)) {
              edge_distance = std::min(edge_distance, ring);
            }
          }
        }
      }
      if (edge_distance <= options.edge_rejection) return;
      const Eigen::Vector3d in_color = registration.color_from_depth * point;
      if (!(in_color.z() > 1e-3)) return;
      ColorSample sample;
      if (!SampleColor(
              frame.color, color_camera.Project(in_color), &sample.color)) {
        return;
      }
      sample.weight = static_cast<float>(
          view_cosine * (edge_distance - options.edge_rejection) /
          (margin + 1 - options.edge_rejection));
      frame_samples[v] = sample;
      seen[v] = 1;
    });
    for (int v = 0; v < num_vertices; ++v) {
      if (seen[v]) samples[v].push_back(frame_samples[v]);
    }
  }

  ColorFusionResult result;
  result.colors.assign(num_vertices, Eigen::Vector3f::Zero());
  result.num_samples.resize(num_vertices);
  std::vector<char> known(num_vertices, 0);
  ParallelFor(0, num_vertices, [&](int64_t v) {
    result.num_samples[v] = static_cast<int>(samples[v].size());
    if (samples[v].empty()) return;
    result.colors[v] = RobustMean(samples[v], options.outlier_distance);
    known[v] = 1;
  });
  result.num_unseen =
      static_cast<int>(std::count(known.begin(), known.end(), 0));
  result.num_unreached = DiffuseColors(mesh, known, &result.colors);
  return result;
}

ColorFusionResult FuseAvatarColors(
    const Avatar& avatar,
    const CanonicalSkeleton& skeleton,
    const TriangleMesh& canonical,
    const std::vector<PoseVector>& poses,
    const std::vector<Eigen::Vector3d>& translations,
    const std::vector<ColorFrame>& frames,
    const ColorRegistration& registration,
    const ColorFusionOptions& options) {
  CHECK_EQ(poses.size(), frames.size());
  CHECK_EQ(translations.size(), frames.size());
  std::vector<std::vector<Eigen::Vector3d>> posed(frames.size());
  for (size_t f = 0; f < frames.size(); ++f) {
    posed[f] = SkinCanonicalMesh(
                   avatar, skeleton, canonical, poses[f], translations[f])
                   .vertices;
  }
  return FuseVertexColors(canonical, posed, frames, registration, options);
}

CanonicalColorField::CanonicalColorField(const TriangleMesh& colored)
    : colored_(colored) {
  CHECK_EQ(colored_.vertex_colors.size(), colored_.vertices.size());
  CHECK_GT(colored_.num_faces(), 0);
  distance_ = std::make_unique<MeshDistanceField>(colored_);
}

CanonicalColorField::~CanonicalColorField() = default;

Eigen::Vector3f CanonicalColorField::ColorAt(
    const Eigen::Vector3d& canonical_point) const {
  const MeshDistanceField::Closest closest =
      distance_->ClosestPoint(canonical_point);
  const Eigen::Vector3i& corners = colored_.faces[closest.face];
  const Eigen::Vector3d weights =
      BarycentricCoordinates(closest.point,
                             colored_.vertices[corners[0]],
                             colored_.vertices[corners[1]],
                             colored_.vertices[corners[2]]);
  Eigen::Vector3f color = Eigen::Vector3f::Zero();
  for (int c = 0; c < 3; ++c) {
    color +=
        static_cast<float>(weights[c]) * colored_.vertex_colors[corners[c]];
  }
  return color;
}

void CanonicalColorField::ColorMesh(TriangleMesh* mesh) const {
  mesh->vertex_colors.resize(mesh->vertices.size());
  ParallelFor(0, mesh->num_vertices(), [&](int64_t v) {
    mesh->vertex_colors[v] = ColorAt(mesh->vertices[v]);
  });
}

}  // namespace pina
