// Depth rasteriser: fixed-point edge functions, band-parallel z-buffer.
#include "pina_ceres/geometry/depth_renderer.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "pina_ceres/geometry/triangle.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

constexpr int kSubpixelBits = 8;
constexpr int64_t kSubpixel = int64_t{1} << kSubpixelBits;
// Snapped coordinates stay below 2^29, so edge functions (two products of
// differences below 2^30) fit into int64 exactly.
constexpr double kGuardBand = double(int64_t{1} << 21);
constexpr int kBandRows = 8;

struct ScreenVertex {
  int64_t x = 0, y = 0;  // Subpixel fixed point.
  double inverse_depth = 0;
  bool valid = false;
};

struct SetupTriangle {
  int face;
  ScreenVertex v[3];  // Positively oriented: EdgeFunction(v0, v1, v2) > 0.
  int64_t area2;
  int x_begin, x_end, y_begin, y_end;  // Pixel bounds, half open.
};

inline int64_t EdgeFunction(
    int64_t ax, int64_t ay, int64_t bx, int64_t by, int64_t px, int64_t py) {
  return (bx - ax) * (py - ay) - (by - ay) * (px - ax);
}

// Antisymmetric tie rule: of the two (opposite) directions of a shared edge
// exactly one owns the pixels lying on it, so neighbours neither both skip nor
// both take them.
inline bool OwnsEdge(int64_t dx, int64_t dy) {
  return dy < 0 || (dy == 0 && dx > 0);
}

int64_t FloorDiv(int64_t a, int64_t b) {
  return a >= 0 ? a / b : -((-a + b - 1) / b);
}

}  // namespace

DepthRender RenderDepth(const TriangleMesh& mesh,
                        const CameraIntrinsics& camera,
                        const Eigen::Isometry3d& cam_from_world,
                        const DepthRenderOptions& options) {
  CHECK_GT(camera.width, 0);
  CHECK_GT(camera.height, 0);
  CHECK_GT(options.near_plane, 0);
  const int width = camera.width;
  const int height = camera.height;
  DepthRender render;
  render.width = width;
  render.height = height;
  render.depth.assign(static_cast<size_t>(width) * height,
                      std::numeric_limits<float>::infinity());
  render.face.assign(static_cast<size_t>(width) * height, -1);

  const int num_vertices = mesh.num_vertices();
  std::vector<ScreenVertex> screen(num_vertices);
  std::vector<Eigen::Vector3d> in_camera(num_vertices);
  ParallelFor(0, num_vertices, [&](int64_t i) {
    const Eigen::Vector3d p = cam_from_world * mesh.vertices[i];
    in_camera[i] = p;
    ScreenVertex& s = screen[i];
    if (!(p.z() >= options.near_plane)) return;
    const Eigen::Vector2d uv = camera.Project(p);
    if (!(std::abs(uv.x()) < kGuardBand && std::abs(uv.y()) < kGuardBand))
      return;
    s.x = std::llround(uv.x() * kSubpixel);
    s.y = std::llround(uv.y() * kSubpixel);
    s.inverse_depth = 1.0 / p.z();
    s.valid = true;
  });

  const int num_faces = mesh.num_faces();
  std::vector<SetupTriangle> triangles(num_faces);
  std::vector<char> keep(num_faces, 0);
  ParallelFor(0, num_faces, [&](int64_t f) {
    const Eigen::Vector3i& face = mesh.faces[f];
    SetupTriangle& t = triangles[f];
    t.face = static_cast<int>(f);
    for (int k = 0; k < 3; ++k) {
      CHECK(face[k] >= 0 && face[k] < num_vertices)
          << "face " << f << " out of range";
      t.v[k] = screen[face[k]];
      if (!t.v[k].valid) return;
    }
    if (options.cull_back_faces) {
      const Eigen::Vector3d& a = in_camera[face[0]];
      const Eigen::Vector3d normal =
          (in_camera[face[1]] - a).cross(in_camera[face[2]] - a);
      if (normal.dot(a) >= 0) return;
    }
    t.area2 = EdgeFunction(
        t.v[0].x, t.v[0].y, t.v[1].x, t.v[1].y, t.v[2].x, t.v[2].y);
    if (t.area2 == 0) return;
    if (t.area2 < 0) {
      std::swap(t.v[1], t.v[2]);
      t.area2 = -t.area2;
    }
    const int64_t min_x = std::min({t.v[0].x, t.v[1].x, t.v[2].x});
    const int64_t max_x = std::max({t.v[0].x, t.v[1].x, t.v[2].x});
    const int64_t min_y = std::min({t.v[0].y, t.v[1].y, t.v[2].y});
    const int64_t max_y = std::max({t.v[0].y, t.v[1].y, t.v[2].y});
    // Pixel centres x * kSubpixel inside [min_x, max_x].
    t.x_begin =
        static_cast<int>(std::max<int64_t>(0, -FloorDiv(-min_x, kSubpixel)));
    t.x_end = static_cast<int>(
        std::min<int64_t>(width, FloorDiv(max_x, kSubpixel) + 1));
    t.y_begin =
        static_cast<int>(std::max<int64_t>(0, -FloorDiv(-min_y, kSubpixel)));
    t.y_end = static_cast<int>(
        std::min<int64_t>(height, FloorDiv(max_y, kSubpixel) + 1));
    keep[f] = t.x_begin < t.x_end && t.y_begin < t.y_end;
  });

  // Bin triangles into bands of rows; each band is rasterised by one thread, in
  // face order, so the result does not depend on the thread count.
  const int num_bands = (height + kBandRows - 1) / kBandRows;
  std::vector<std::vector<int>> bands(num_bands);
  for (int f = 0; f < num_faces; ++f) {
    if (!keep[f]) continue;
    const SetupTriangle& t = triangles[f];
    for (int b = t.y_begin / kBandRows; b <= (t.y_end - 1) / kBandRows; ++b) {
      bands[b].push_back(f);
    }
  }

  ParallelFor(0, num_bands, [&](int64_t band) {
    const int band_begin = static_cast<int>(band) * kBandRows;
    const int band_end = std::min(height, band_begin + kBandRows);
    for (const int f : bands[band]) {
      const SetupTriangle& t = triangles[f];
      const ScreenVertex& a = t.v[0];
      const ScreenVertex& b = t.v[1];
      const ScreenVertex& c = t.v[2];
      // Edge k is opposite corner k; its function is that corner's unnormalised
      // weight.
      const int64_t bias0 = OwnsEdge(c.x - b.x, c.y - b.y) ? 0 : -1;
      const int64_t bias1 = OwnsEdge(a.x - c.x, a.y - c.y) ? 0 : -1;
      const int64_t bias2 = OwnsEdge(b.x - a.x, b.y - a.y) ? 0 : -1;
      const int64_t step0 = -(c.y - b.y) * kSubpixel;
      const int64_t step1 = -(a.y - c.y) * kSubpixel;
      const int64_t step2 = -(b.y - a.y) * kSubpixel;
      const double inverse_area = 1.0 / static_cast<double>(t.area2);
      const int y_begin = std::max(t.y_begin, band_begin);
      const int y_end = std::min(t.y_end, band_end);
      for (int y = y_begin; y < y_end; ++y) {
        const int64_t py = y * kSubpixel;
        const int64_t px = t.x_begin * kSubpixel;
        int64_t w0 = EdgeFunction(b.x, b.y, c.x, c.y, px, py);
        int64_t w1 = EdgeFunction(c.x, c.y, a.x, a.y, px, py);
        int64_t w2 = EdgeFunction(a.x, a.y, b.x, b.y, px, py);
        const size_t row = static_cast<size_t>(y) * width;
        for (int x = t.x_begin; x < t.x_end;
             ++x, w0 += step0, w1 += step1, w2 += step2) {
          if ((w0 + bias0) < 0 || (w1 + bias1) < 0 || (w2 + bias2) < 0)
            continue;
          const double inverse_depth =
              (static_cast<double>(w0) * a.inverse_depth +
               static_cast<double>(w1) * b.inverse_depth +
               static_cast<double>(w2) * c.inverse_depth) *
              inverse_area;
          const float depth = static_cast<float>(1.0 / inverse_depth);
          if (depth < render.depth[row + x]) {
            render.depth[row + x] = depth;
            render.face[row + x] = t.face;
          }
        }
      }
    }
  });

  for (float& depth : render.depth) {
    if (std::isinf(depth)) depth = 0;
  }
  return render;
}

Image<uint16_t> DepthToImage(const DepthRender& render, double depth_scale) {
  CHECK_GT(depth_scale, 0);
  Image<uint16_t> image(render.width, render.height);
  for (size_t i = 0; i < render.depth.size(); ++i) {
    const double units =
        std::round(static_cast<double>(render.depth[i]) / depth_scale);
    image.pixels[i] =
        units > 0 && units <= 65535 ? static_cast<uint16_t>(units) : 0;
  }
  return image;
}

Image<uint8_t> DepthMask(const DepthRender& render) {
  Image<uint8_t> mask(render.width, render.height);
  for (size_t i = 0; i < render.face.size(); ++i)
    mask.pixels[i] = render.face[i] >= 0 ? 255 : 0;
  return mask;
}

Image<uint8_t> RenderVertexColors(const DepthRender& render,
                                  const TriangleMesh& mesh,
                                  const CameraIntrinsics& camera,
                                  const Eigen::Isometry3d& cam_from_world,
                                  const Eigen::Vector3f& background) {
  CHECK_EQ(mesh.vertex_colors.size(), mesh.vertices.size())
      << "RenderVertexColors needs one colour per vertex";
  CHECK(render.width == camera.width && render.height == camera.height);
  const auto to_byte = [](float value) {
    return static_cast<uint8_t>(
        std::lround(255.0f * std::clamp(value, 0.0f, 1.0f)));
  };
  Image<uint8_t> image(render.width, render.height, 3);
  ParallelFor(0, render.height, [&](int64_t y) {
    for (int x = 0; x < render.width; ++x) {
      const int face = render.face_at(x, static_cast<int>(y));
      Eigen::Vector3f color = background;
      if (face >= 0) {
        const Eigen::Vector3i& corners = mesh.faces[face];
        const Eigen::Vector3d point = camera.BackProject(
            x, static_cast<double>(y), render.depth_at(x, y));
        const Eigen::Vector3d weights =
            BarycentricCoordinates(point,
                                   cam_from_world * mesh.vertices[corners[0]],
                                   cam_from_world * mesh.vertices[corners[1]],
                                   cam_from_world * mesh.vertices[corners[2]]);
        color = Eigen::Vector3f::Zero();
        for (int c = 0; c < 3; ++c) {
          color +=
              static_cast<float>(weights[c]) * mesh.vertex_colors[corners[c]];
        }
      }
      for (int c = 0; c < 3; ++c)
        image.at(x, static_cast<int>(y), c) = to_byte(color[c]);
    }
  });
  return image;
}

}  // namespace pina
