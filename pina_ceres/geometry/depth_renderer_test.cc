// Tests of the depth rasteriser through the full sensor round trip: render a
// mesh, quantise to a 16-bit depth image (1 mm units), back-project every valid
// pixel with the intrinsics and the inverse camera pose, and check that the
// points lie on the mesh within the quantisation error and that the silhouette
// matches the analytic projection.
//
// Error model of a back-projected pixel (u, v) (why the tolerances below are
// what they are):
//   - Quantisation: DepthToImage rounds z to the nearest millimetre, |z_q - z|
//   <= 0.5 mm.
//     Back-projection scales the point along its ray r = ((u - cx) / fx, (v -
//     cy) / fy, 1), so the point moves by (z_q - z) r. Its distance to the
//     plane of the visible face (unit normal n) changes by |z_q - z| |n . r|:
//     the "slope factor" |n . r| = |r| |cos(angle between ray and normal)| is 1
//     for a face parallel to the image plane, grows to |r|
//     (<= 1.32 in the image corners of this camera) for faces seen head-on
//     off-axis, and shrinks towards 0 at grazing angles. The distance to the
//     mesh is bounded by |z_q - z| |r| (the point moves by that much).
//   - Vertex snapping: the rasteriser snaps projected vertices to 1/256 pixel,
//   so the
//     rendered surface is the triangle whose corners are moved sideways by <=
//     sqrt(2) / 512 pixel, i.e. by <= sqrt(2) / 512 * z / f metres.
//   - Float depth buffer: relative rounding 2^-24 (< 0.2 um at 3 m); 1 um of
//   slack.
//   - Sphere only: the icosphere's faces lie inside its sphere by up to r -
//   r_in (r_in: the
//     smallest distance of a face plane to the centre).
#include "pina_ceres/geometry/depth_renderer.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <vector>

#include "pina_ceres/geometry/camera.h"
#include "pina_ceres/geometry/mesh_distance.h"
#include "pina_ceres/geometry/triangle_mesh.h"

namespace pina {
namespace {

constexpr double kDepthScale = 0.001;  // Metres per depth unit.
constexpr double kQuantisation = 0.5 * kDepthScale;
constexpr double kSlack = 1e-6;

// Azure Kinect NFOV-like, with fx != fy so that the two axes are not
// interchangeable.
CameraIntrinsics TestCamera() {
  CameraIntrinsics camera;
  camera.width = 640;
  camera.height = 576;
  camera.fx = 504.0;
  camera.fy = 503.0;
  camera.cx = 319.5;
  camera.cy = 287.5;
  return camera;
}

Eigen::Vector3d Ray(const CameraIntrinsics& camera, int u, int v) {
  return Eigen::Vector3d(
      (u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, 1.0);
}

double SnapTolerance(const CameraIntrinsics& camera, double max_depth) {
  return std::sqrt(2.0) / 512.0 * max_depth / std::min(camera.fx, camera.fy);
}

// One back-projected pixel of the quantised image.
struct Sample {
  int u, v;
  int face;
  Eigen::Vector3d world;  // Back-projected and mapped to world coordinates.
  Eigen::Vector3d ray;
  double rendered_depth;  // The float depth before quantisation.
};

std::vector<Sample> BackProjectAll(const DepthRender& render,
                                   const CameraIntrinsics& camera,
                                   const Eigen::Isometry3d& cam_from_world) {
  const Image<uint16_t> image = DepthToImage(render, kDepthScale);
  EXPECT_EQ(image.width, camera.width);
  EXPECT_EQ(image.height, camera.height);
  const Eigen::Isometry3d world_from_cam = cam_from_world.inverse();
  std::vector<Sample> samples;
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const uint16_t units = image.at(u, v);
      // Valid pixels are exactly those with a visible face.
      EXPECT_EQ(units > 0, render.face_at(u, v) >= 0) << u << " " << v;
      if (units == 0) continue;
      Sample s;
      s.u = u;
      s.v = v;
      s.face = render.face_at(u, v);
      s.world = world_from_cam * camera.BackProject(u, v, units * kDepthScale);
      s.ray = Ray(camera, u, v);
      s.rendered_depth = render.depth_at(u, v);
      samples.push_back(s);
    }
  }
  return samples;
}

double MaxDepth(const DepthRender& render) {
  return *std::max_element(render.depth.begin(), render.depth.end());
}

// Checks every sample against the face it was rendered from and against the
// whole mesh. Returns the largest observed plane offset divided by its slope
// factor (the effective depth error), so that callers can check that
// quantisation actually happened.
double CheckOnSurface(const std::vector<Sample>& samples,
                      const TriangleMesh& mesh,
                      const CameraIntrinsics& camera,
                      const Eigen::Isometry3d& cam_from_world,
                      double max_depth) {
  const MeshDistanceField field(mesh);
  const double snap = SnapTolerance(camera, max_depth);
  double max_depth_error = 0;
  for (const Sample& s : samples) {
    if (s.face < 0 || s.face >= mesh.num_faces()) {
      ADD_FAILURE() << "pixel " << s.u << " " << s.v << " has face " << s.face;
      continue;
    }
    const Eigen::Vector3d normal_world = mesh.FaceNormal(s.face);
    const Eigen::Vector3d normal_camera =
        cam_from_world.linear() * normal_world;
    const double slope = std::abs(normal_camera.dot(s.ray));
    const double plane_offset = std::abs(
        normal_world.dot(s.world - mesh.vertices[mesh.faces[s.face][0]]));
    EXPECT_LE(plane_offset, kQuantisation * slope + snap + kSlack)
        << "pixel " << s.u << " " << s.v << " face " << s.face;
    const double distance = field.ClosestPoint(s.world).distance;
    EXPECT_LE(distance, kQuantisation * s.ray.norm() + snap + kSlack)
        << "pixel " << s.u << " " << s.v;
    if (slope > 0.5)
      max_depth_error = std::max(max_depth_error, plane_offset / slope);
  }
  return max_depth_error;
}

Eigen::Isometry3d Pose(const Eigen::Matrix3d& rotation,
                       const Eigen::Vector3d& translation) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = rotation;
  pose.translation() = translation;
  return pose;
}

// Smallest distance of a face plane to the centre of an icosphere.
double InscribedRadius(const TriangleMesh& mesh,
                       const Eigen::Vector3d& center) {
  double inscribed = std::numeric_limits<double>::infinity();
  for (int f = 0; f < mesh.num_faces(); ++f) {
    inscribed = std::min(inscribed,
                         std::abs(mesh.FaceNormal(f).dot(
                             mesh.vertices[mesh.faces[f][0]] - center)));
  }
  return inscribed;
}

TEST(DepthRenderer, IcosphereRoundTripAndSilhouette) {
  const CameraIntrinsics camera = TestCamera();
  const Eigen::Vector3d center(0.3, -0.2, 1.0);  // World coordinates.
  const double radius = 0.3;
  const double distance =
      2.0;  // Of the centre from the camera, on the optical axis.
  const TriangleMesh sphere = MakeIcosphere(center, radius, 5);
  const double inscribed = InscribedRadius(sphere, center);
  ASSERT_GT(inscribed, radius - 1e-4);
  // A generic rotation, and the centre mapped onto the optical axis.
  const Eigen::Matrix3d rotation =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized())
          .toRotationMatrix();
  const Eigen::Isometry3d cam_from_world =
      Pose(rotation, Eigen::Vector3d(0, 0, distance) - rotation * center);
  const DepthRender render = RenderDepth(sphere, camera, cam_from_world);
  const double max_depth = MaxDepth(render);
  EXPECT_LT(max_depth, distance);  // Only the near half is visible.

  const std::vector<Sample> samples =
      BackProjectAll(render, camera, cam_from_world);
  ASSERT_GT(samples.size(), 10000u);
  const double max_depth_error =
      CheckOnSurface(samples, sphere, camera, cam_from_world, max_depth);
  // Quantisation happened: the depth errors of ~18k pixels fill [0, 0.5 mm].
  EXPECT_GT(max_depth_error, 0.45 * kDepthScale);
  // Distance to the analytic sphere: quantisation along the ray plus
  // tessellation.
  const double snap = SnapTolerance(camera, max_depth);
  for (const Sample& s : samples) {
    EXPECT_LE(
        std::abs((s.world - center).norm() - radius),
        kQuantisation * s.ray.norm() + snap + (radius - inscribed) + kSlack);
  }

  // Silhouette. Seen from the camera the sphere fills a cone of half-angle
  // asin(r / d); centred on the optical axis it projects to the ellipse with
  // semi-axes f * tan(angle) around the principal point. The icosphere lies
  // between its inscribed and circumscribed spheres, so pixels inside the inner
  // ellipse must be covered (no holes along shared edges) and pixels outside
  // the outer one must be empty. The margin of 0.01 pixel covers vertex
  // snapping (< 0.003 pixel).
  auto tangent = [&](double r) {
    return r / std::sqrt(distance * distance - r * r);
  };
  const double inner = tangent(inscribed), outer = tangent(radius);
  const double margin = 0.01 / std::max(camera.fx, camera.fy);
  int covered = 0, inside_inner = 0, inside_outer = 0;
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const Eigen::Vector3d ray = Ray(camera, u, v);
      const double rho =
          std::hypot(ray.x(), ray.y());  // tan of the angle off the axis.
      const bool hit = render.face_at(u, v) >= 0;
      covered += hit;
      inside_inner += rho < inner - margin;
      inside_outer += rho <= outer + margin;
      if (rho < inner - margin) {
        EXPECT_TRUE(hit) << "hole at " << u << " " << v;
      }
      if (rho > outer + margin) {
        EXPECT_FALSE(hit) << "outside at " << u << " " << v;
      }
    }
  }
  EXPECT_GE(covered, inside_inner);
  EXPECT_LE(covered, inside_outer);
  EXPECT_LT(inside_outer - inside_inner,
            40);  // The band between the two is ~0.02 px wide.
  // And close to the analytic area pi * fx * fy * tan^2 (pixel-centre counting
  // of a disc of ~76 pixels radius deviates from its area by well under 0.5%).
  const double area =
      3.14159265358979323846 * camera.fx * camera.fy * outer * outer;
  EXPECT_NEAR(covered, area, 0.005 * area);
  EXPECT_EQ(static_cast<size_t>(covered), samples.size());

  // Back-face culling does not change the image of a closed convex mesh.
  DepthRenderOptions cull;
  cull.cull_back_faces = true;
  const DepthRender culled = RenderDepth(sphere, camera, cam_from_world, cull);
  EXPECT_EQ(culled.depth, render.depth);
  EXPECT_EQ(culled.face, render.face);
}

// A box straddling the optical axis, axis-aligned in the camera frame: its
// silhouette is exactly the projection of its front face, a rectangle, so the
// covered pixels can be predicted one by one. The camera pose is a proper
// rotation that permutes the axes (world x, y, z become camera z, x, y) plus a
// translation, so the world box is axis-aligned too and the pose inversion is
// exercised.
TEST(DepthRenderer, AxisAlignedBoxHasExactRectangleSilhouette) {
  const CameraIntrinsics camera = TestCamera();
  // Camera-frame box; the front face at 1.6003 m quantises to 1.600 m (0.3 mm
  // error).
  const Eigen::Vector3d lo_camera(-0.4013, -0.2571, 1.6003),
      hi_camera(0.3517, 0.3129, 2.3);
  Eigen::Matrix3d rotation;  // camera = rotation * (world - offset).
  rotation << 0, 1, 0, 0, 0, 1, 1, 0, 0;
  ASSERT_NEAR(rotation.determinant(), 1.0, 1e-15);
  const Eigen::Vector3d offset(0.25, -1.5, 0.7);
  const Eigen::Isometry3d cam_from_world = Pose(rotation, -rotation * offset);
  const Eigen::Vector3d lo_world = rotation.transpose() * lo_camera + offset;
  const Eigen::Vector3d hi_world = rotation.transpose() * hi_camera + offset;
  const TriangleMesh box = MakeBoxMesh(lo_world, hi_world);
  const DepthRender render = RenderDepth(box, camera, cam_from_world);

  // Rectangle of the front face in pixels; its edges are kept away from pixel
  // centres so that vertex snapping cannot move a pixel in or out.
  const double u0 = camera.cx + camera.fx * lo_camera.x() / lo_camera.z();
  const double u1 = camera.cx + camera.fx * hi_camera.x() / lo_camera.z();
  const double v0 = camera.cy + camera.fy * lo_camera.y() / lo_camera.z();
  const double v1 = camera.cy + camera.fy * hi_camera.y() / lo_camera.z();
  for (const double edge : {u0, u1, v0, v1}) {
    ASSERT_GT(std::abs(edge - std::round(edge)), 0.01) << edge;
  }
  int covered = 0;
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const bool inside = u > u0 && u < u1 && v > v0 && v < v1;
      const bool hit = render.face_at(u, v) >= 0;
      EXPECT_EQ(hit, inside) << u << " " << v;
      covered += hit;
      if (inside) {
        // Every covered pixel sees the front face at its exact depth (float).
        EXPECT_NEAR(render.depth_at(u, v), lo_camera.z(), 2e-7);
      }
    }
  }
  const int expected =
      (static_cast<int>(std::floor(u1)) - static_cast<int>(std::ceil(u0)) + 1) *
      (static_cast<int>(std::floor(v1)) - static_cast<int>(std::ceil(v0)) + 1);
  EXPECT_EQ(covered, expected);
  EXPECT_NEAR(covered, (u1 - u0) * (v1 - v0), (u1 - u0) + (v1 - v0) + 1);

  const std::vector<Sample> samples =
      BackProjectAll(render, camera, cam_from_world);
  ASSERT_EQ(samples.size(), static_cast<size_t>(covered));
  CheckOnSurface(samples, box, camera, cam_from_world, MaxDepth(render));
  // The front face is parallel to the image plane (slope factor 1): every point
  // lies exactly 0.3 mm in front of it, along the ray.
  for (const Sample& s : samples) {
    const Eigen::Vector3d camera_point = cam_from_world * s.world;
    EXPECT_NEAR(camera_point.z(), 1.600, 1e-9);
    EXPECT_NEAR(lo_camera.z() - camera_point.z(), 3e-4, 1e-6);
  }

  const Image<uint8_t> mask = DepthMask(render);
  for (size_t i = 0; i < mask.pixels.size(); ++i) {
    EXPECT_EQ(mask.pixels[i], render.face[i] >= 0 ? 255 : 0);
  }
}

// 2D convex hull (Andrew's monotone chain), counter-clockwise.
std::vector<Eigen::Vector2d> ConvexHull(std::vector<Eigen::Vector2d> points) {
  std::sort(points.begin(),
            points.end(),
            [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
              return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y());
            });
  auto cross = [](const Eigen::Vector2d& o,
                  const Eigen::Vector2d& a,
                  const Eigen::Vector2d& b) {
    return (a.x() - o.x()) * (b.y() - o.y()) -
           (a.y() - o.y()) * (b.x() - o.x());
  };
  std::vector<Eigen::Vector2d> hull(2 * points.size());
  int k = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    while (k >= 2 && cross(hull[k - 2], hull[k - 1], points[i]) <= 0) --k;
    hull[k++] = points[i];
  }
  for (int i = static_cast<int>(points.size()) - 2, lower = k + 1; i >= 0;
       --i) {
    while (k >= lower && cross(hull[k - 2], hull[k - 1], points[i]) <= 0) --k;
    hull[k++] = points[i];
  }
  hull.resize(k - 1);
  return hull;
}

// Signed distance of p to a counter-clockwise convex polygon (positive inside).
double InsideDistance(const std::vector<Eigen::Vector2d>& hull,
                      const Eigen::Vector2d& p) {
  double inside = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < hull.size(); ++i) {
    const Eigen::Vector2d& a = hull[i];
    const Eigen::Vector2d& b = hull[(i + 1) % hull.size()];
    const Eigen::Vector2d edge = (b - a).normalized();
    inside = std::min(inside,
                      edge.x() * (p.y() - a.y()) - edge.y() * (p.x() - a.x()));
  }
  return inside;
}

// A box in a generic orientation: pinhole projection maps the convex box to the
// convex hull of its projected corners, which the covered pixels must fill
// exactly (up to a 0.01 pixel band around the outline).
TEST(DepthRenderer, RotatedBoxRoundTripAndSilhouette) {
  const CameraIntrinsics camera = TestCamera();
  const Eigen::Vector3d lo(-0.3, -0.2, -0.25), hi(0.35, 0.3, 0.2);
  const TriangleMesh box = MakeBoxMesh(lo, hi);
  const Eigen::Matrix3d rotation =
      Eigen::AngleAxisd(0.9, Eigen::Vector3d(-0.4, 1.0, 0.3).normalized())
          .toRotationMatrix();
  const Eigen::Isometry3d cam_from_world =
      Pose(rotation, Eigen::Vector3d(0.15, -0.1, 2.2));
  const DepthRender render = RenderDepth(box, camera, cam_from_world);

  std::vector<Eigen::Vector2d> corners;
  for (const Eigen::Vector3d& vertex : box.vertices) {
    corners.push_back(camera.Project(cam_from_world * vertex));
  }
  const std::vector<Eigen::Vector2d> hull = ConvexHull(corners);
  ASSERT_GE(hull.size(), 4u);
  double hull_area = 0;
  for (size_t i = 0; i < hull.size(); ++i) {
    const Eigen::Vector2d& a = hull[i];
    const Eigen::Vector2d& b = hull[(i + 1) % hull.size()];
    hull_area += 0.5 * (a.x() * b.y() - b.x() * a.y());
  }
  int covered = 0, strictly_inside = 0, not_outside = 0;
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const double inside = InsideDistance(hull, Eigen::Vector2d(u, v));
      const bool hit = render.face_at(u, v) >= 0;
      covered += hit;
      strictly_inside += inside > 0.01;
      not_outside += inside > -0.01;
      if (inside > 0.01) {
        EXPECT_TRUE(hit) << "hole at " << u << " " << v;
      }
      if (inside < -0.01) {
        EXPECT_FALSE(hit) << "outside at " << u << " " << v;
      }
    }
  }
  EXPECT_GE(covered, strictly_inside);
  EXPECT_LE(covered, not_outside);
  double perimeter = 0;
  for (size_t i = 0; i < hull.size(); ++i)
    perimeter += (hull[(i + 1) % hull.size()] - hull[i]).norm();
  EXPECT_NEAR(covered, hull_area, 0.5 * perimeter);
  EXPECT_GT(covered, 20000);

  const std::vector<Sample> samples =
      BackProjectAll(render, camera, cam_from_world);
  const double max_depth_error =
      CheckOnSurface(samples, box, camera, cam_from_world, MaxDepth(render));
  EXPECT_GT(max_depth_error, 0.45 * kDepthScale);
  // At most three faces of a box are visible, and every visible one faces the
  // camera.
  std::vector<int> faces_seen;
  for (const Sample& s : samples) {
    const Eigen::Vector3d normal =
        cam_from_world.linear() * box.FaceNormal(s.face);
    EXPECT_LT(normal.dot(s.ray), 0.0);
    faces_seen.push_back(s.face / 2);  // MakeBoxMesh: two triangles per side.
  }
  std::sort(faces_seen.begin(), faces_seen.end());
  faces_seen.erase(std::unique(faces_seen.begin(), faces_seen.end()),
                   faces_seen.end());
  EXPECT_LE(faces_seen.size(), 3u);
  EXPECT_GE(faces_seen.size(), 2u);
}

TEST(DepthRenderer, DepthImageRangeAndNearPlane) {
  const CameraIntrinsics camera = TestCamera();
  const TriangleMesh sphere = MakeIcosphere(Eigen::Vector3d(0, 0, 2.0), 0.3, 2);
  const DepthRender render =
      RenderDepth(sphere, camera, Eigen::Isometry3d::Identity());
  // 1.7-2.0 m in units of 10 um exceed 65535: no measurement.
  const Image<uint16_t> fine = DepthToImage(render, 1e-5);
  const Image<uint16_t> coarse = DepthToImage(render, 1e-3);
  int valid = 0;
  for (size_t i = 0; i < fine.pixels.size(); ++i) {
    EXPECT_EQ(fine.pixels[i], 0);
    if (render.face[i] >= 0) {
      ++valid;
      EXPECT_GE(coarse.pixels[i], 1700);
      EXPECT_LE(coarse.pixels[i], 2000);
    }
  }
  EXPECT_GT(valid, 1000);
  // A mesh behind the camera, or with every triangle crossing the near plane,
  // renders nothing.
  const DepthRender behind =
      RenderDepth(MakeIcosphere(Eigen::Vector3d(0, 0, -2.0), 0.3, 2),
                  camera,
                  Eigen::Isometry3d::Identity());
  EXPECT_TRUE(std::all_of(
      behind.face.begin(), behind.face.end(), [](int f) { return f < 0; }));
  EXPECT_TRUE(std::all_of(behind.depth.begin(),
                          behind.depth.end(),
                          [](float d) { return d == 0; }));
  DepthRenderOptions far_near_plane;
  far_near_plane.near_plane = 2.5;
  const DepthRender clipped = RenderDepth(
      sphere, camera, Eigen::Isometry3d::Identity(), far_near_plane);
  EXPECT_TRUE(std::all_of(
      clipped.face.begin(), clipped.face.end(), [](int f) { return f < 0; }));
}

// Vertex colours that are an affine function of the position are interpolated
// exactly by barycentric weights, so every pixel shows that function of its
// visible point (to the 8-bit rounding); missed pixels show the background.
TEST(DepthRenderer, VertexColorsInterpolateAtTheVisiblePoint) {
  const CameraIntrinsics camera = TestCamera();
  const Eigen::Isometry3d cam_from_world =
      Pose(Eigen::AngleAxisd(0.5, Eigen::Vector3d(0.3, 1, 0.2).normalized())
               .toRotationMatrix(),
           Eigen::Vector3d(0.05, -0.1, 2.0));
  TriangleMesh sphere = MakeIcosphere(Eigen::Vector3d::Zero(), 0.5, 3);
  const auto color_at = [](const Eigen::Vector3d& p) {
    return Eigen::Vector3f(
        0.5 + 0.8 * p.x(), 0.5 + 0.6 * p.y(), 0.3 + 0.5 * p.z());
  };
  for (const Eigen::Vector3d& vertex : sphere.vertices) {
    sphere.vertex_colors.push_back(color_at(vertex));
  }
  const DepthRender render = RenderDepth(sphere, camera, cam_from_world);
  const Eigen::Vector3f background(0.1f, 0.2f, 0.3f);
  const Image<uint8_t> image =
      RenderVertexColors(render, sphere, camera, cam_from_world, background);
  ASSERT_EQ(image.channels, 3);
  ASSERT_EQ(image.width, camera.width);
  const Eigen::Isometry3d world_from_cam = cam_from_world.inverse();
  int hits = 0;
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      Eigen::Vector3f expected = background;
      if (render.face_at(u, v) >= 0) {
        ++hits;
        expected = color_at(world_from_cam *
                            camera.BackProject(u, v, render.depth_at(u, v)));
      }
      for (int c = 0; c < 3; ++c) {
        ASSERT_NEAR(image.at(u, v, c), 255.0f * expected[c], 0.51f)
            << u << " " << v << " " << c;
      }
    }
  }
  EXPECT_GT(hits, 1000);
}

}  // namespace
}  // namespace pina
