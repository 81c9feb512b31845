// Tests of the shaded mesh previews: panel layout and widths, where each mesh
// lands in its panel, the lighting's direction, blank panels for empty meshes,
// scale invariance, determinism and the PNG output.
#include "pina_ceres/geometry/mesh_preview.h"

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "pina_ceres/geometry/triangle_mesh.h"
#include "pina_ceres/io/image_io.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

namespace pina {
namespace {

// Background is white; anti-aliased silhouette pixels are blends with it, so a
// pixel counts as covered when any channel is clearly below white.
bool IsCovered(const Image<uint8_t>& image, int x, int y) {
  for (int c = 0; c < 3; ++c) {
    if (image.at(x, y, c) < 250) return true;
  }
  return false;
}

// Bounding box of the covered pixels in columns [left, right).
struct CoveredBox {
  int min_x = 1 << 30, max_x = -1, min_y = 1 << 30, max_y = -1;
  int count = 0;
};

CoveredBox FindCovered(const Image<uint8_t>& image, int left, int right) {
  CoveredBox box;
  for (int y = 0; y < image.height; ++y) {
    for (int x = left; x < right; ++x) {
      if (!IsCovered(image, x, y)) continue;
      box.min_x = std::min(box.min_x, x);
      box.max_x = std::max(box.max_x, x);
      box.min_y = std::min(box.min_y, y);
      box.max_y = std::max(box.max_y, y);
      ++box.count;
    }
  }
  return box;
}

double Luminance(const Image<uint8_t>& image, int x, int y) {
  return 0.2126 * image.at(x, y, 0) + 0.7152 * image.at(x, y, 1) +
         0.0722 * image.at(x, y, 2);
}

// Expected on-screen diameter (pixels) of a sphere whose camera is
// `distance_over_radius` radii from its centre, in a panel of `panel_height`
// that the sphere limits: the front face of its bounding box (distance - radius
// from the eye) fills kFill = 92 % of the panel, and the silhouette's angular
// radius is asin(radius / distance).
double SphereDiameterPixels(double distance_over_radius, int panel_height) {
  const double k = distance_over_radius;
  return 0.92 * panel_height * (k - 1.0) * std::tan(std::asin(1.0 / k));
}

TriangleMesh UnitSphere() {
  return MakeIcosphere(Eigen::Vector3d(0.3, 1.0, -0.2), 1.0, 3);
}

TEST(MeshPreviewTest, FixedPanelWidthsGiveTheRequestedLayout) {
  MeshPreviewOptions options;
  options.panel_width = 90;
  options.panel_height = 60;
  const Image<uint8_t> preview = RenderMeshPreview(
      {UnitSphere(),
       MakeBoxMesh(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 2, 1)),
       UnitSphere()},
      options);
  EXPECT_EQ(preview.width, 3 * 90);
  EXPECT_EQ(preview.height, 60);
  EXPECT_EQ(preview.channels, 3);
  for (int panel = 0; panel < 3; ++panel) {
    EXPECT_GT(FindCovered(preview, 90 * panel, 90 * (panel + 1)).count, 0)
        << "panel " << panel;
  }
}

TEST(MeshPreviewTest, EachMeshFillsAndIsCentredInItsOwnPanel) {
  MeshPreviewOptions options;
  options.panel_width = 100;
  options.panel_height = 80;
  const TriangleMesh box = MakeBoxMesh(Eigen::Vector3d(-0.2, 0.0, -0.2),
                                       Eigen::Vector3d(0.2, 1.6, 0.2));
  const Image<uint8_t> preview =
      RenderMeshPreview({UnitSphere(), box}, options);
  ASSERT_EQ(preview.width, 200);

  // The sphere is limited by the panel height (body-sized: the camera is 6
  // units away) and centred in the panel.
  const CoveredBox sphere = FindCovered(preview, 0, 100);
  ASSERT_GT(sphere.count, 0);
  const double sphere_height = sphere.max_y - sphere.min_y + 1;
  EXPECT_NEAR(sphere_height, SphereDiameterPixels(6.0, 80), 2.0);
  EXPECT_NEAR(sphere.max_x - sphere.min_x + 1, sphere_height, 3.0);
  EXPECT_NEAR(0.5 * (sphere.min_x + sphere.max_x), 49.5, 1.5);
  EXPECT_NEAR(0.5 * (sphere.min_y + sphere.max_y), 39.5, 1.5);
  EXPECT_GT(sphere.min_x, 0);
  EXPECT_LT(sphere.max_x, 99);
  EXPECT_TRUE(IsCovered(preview, 50, 40));
  EXPECT_FALSE(IsCovered(preview, 2, 2));
  EXPECT_FALSE(IsCovered(preview, 97, 77));

  // The tall box stays inside the second panel, centred, narrower than tall.
  const CoveredBox tall = FindCovered(preview, 100, 200);
  ASSERT_GT(tall.count, 0);
  EXPECT_GT(tall.min_x, 100);
  EXPECT_LT(tall.max_x, 199);
  EXPECT_NEAR(0.5 * (tall.min_x + tall.max_x), 149.5, 1.5);
  EXPECT_NEAR(tall.max_y - tall.min_y + 1, 0.92 * 80, 3.0);
  EXPECT_LT(tall.max_x - tall.min_x + 1, 0.5 * (tall.max_y - tall.min_y + 1));

  // Panels are independent: the box's panel is what it renders alone.
  const Image<uint8_t> box_alone = RenderMeshPreview({box}, options);
  ASSERT_EQ(box_alone.width, 100);
  for (int y = 0; y < 80; ++y) {
    for (int x = 0; x < 100; ++x) {
      for (int c = 0; c < 3; ++c) {
        ASSERT_EQ(preview.at(100 + x, y, c), box_alone.at(x, y, c));
      }
    }
  }
}

TEST(MeshPreviewTest, KeyLightComesFromTheUpperLeft) {
  MeshPreviewOptions options;
  options.panel_width = 80;
  options.panel_height = 80;
  const Image<uint8_t> preview = RenderMeshPreview({UnitSphere()}, options);
  // Points at half the radius towards the upper left and the lower right.
  EXPECT_GT(Luminance(preview, 25, 25), Luminance(preview, 55, 55) + 20.0);
  // Clay, not grey: red above blue in the lit part.
  EXPECT_GT(preview.at(30, 30, 0), preview.at(30, 30, 2));
}

TEST(MeshPreviewTest, AutomaticWidthFollowsTheMeshAspect) {
  MeshPreviewOptions options;
  options.panel_height = 120;
  // A sphere is as wide as tall; the fill margin (8 % on either side) adds
  // 0.16 panel heights.
  const int sphere_width = MeshPreviewPanelWidth(UnitSphere(), 0.0, options);
  EXPECT_NEAR(sphere_width, 1.16 * 120, 4.0);

  // A flat board twice as wide as tall seen from the front, and edge-on.
  const TriangleMesh board =
      MakeBoxMesh(Eigen::Vector3d(-1, 0, -0.02), Eigen::Vector3d(1, 1, 0.02));
  const int front_width = MeshPreviewPanelWidth(board, 0.0, options);
  EXPECT_NEAR(front_width, 2.0 / 0.994 * 120 + 0.16 * 120, 4.0);
  EXPECT_EQ(MeshPreviewPanelWidth(board, 90.0, options), 120 / 3);

  const Image<uint8_t> preview =
      RenderMeshPreview({UnitSphere(), board}, options);
  EXPECT_EQ(preview.width, sphere_width + front_width);
  EXPECT_EQ(preview.height, 120);

  options.view_yaw_degrees = {0.0, 90.0};
  EXPECT_EQ(RenderMeshPreview({UnitSphere(), board}, options).width,
            sphere_width + 120 / 3);

  // A fixed width overrides the fit.
  options.panel_width = 50;
  EXPECT_EQ(MeshPreviewPanelWidth(board, 0.0, options), 50);
}

TEST(MeshPreviewTest, DefaultViewIsTheFront) {
  MeshPreviewOptions options;
  options.panel_width = 60;
  options.panel_height = 60;
  const TriangleMesh box =
      MakeBoxMesh(Eigen::Vector3d(-1, 0, -0.3), Eigen::Vector3d(0.5, 1, 0.1));
  const Image<uint8_t> front = RenderMeshPreview({box}, options);
  options.view_yaw_degrees = {0.0};
  EXPECT_EQ(RenderMeshPreview({box}, options).pixels, front.pixels);
  options.view_yaw_degrees = {40.0};
  EXPECT_NE(RenderMeshPreview({box}, options).pixels, front.pixels);
}

TEST(MeshPreviewTest, EmptyMeshGetsABlankPanel) {
  MeshPreviewOptions options;
  options.panel_height = 90;
  const TriangleMesh empty;
  TriangleMesh no_faces;
  no_faces.vertices = {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 1, 1)};
  EXPECT_EQ(MeshPreviewPanelWidth(empty, 0.0, options), 30);
  const Image<uint8_t> preview =
      RenderMeshPreview({empty, UnitSphere(), no_faces}, options);
  const int sphere_width = MeshPreviewPanelWidth(UnitSphere(), 0.0, options);
  ASSERT_EQ(preview.width, 30 + sphere_width + 30);
  EXPECT_EQ(FindCovered(preview, 0, 30).count, 0);
  EXPECT_GT(FindCovered(preview, 30, 30 + sphere_width).count, 0);
  EXPECT_EQ(FindCovered(preview, 30 + sphere_width, preview.width).count, 0);
  for (int y = 0; y < preview.height; ++y) {
    for (int c = 0; c < 3; ++c) {
      EXPECT_EQ(preview.at(0, y, c), 255);
      EXPECT_EQ(preview.at(preview.width - 1, y, c), 255);
    }
  }
  options.panel_width = 45;
  EXPECT_EQ(RenderMeshPreview({empty}, options).width, 45);
}

TEST(MeshPreviewDeathTest, EmptyListAndMismatchedViewsAreProgrammerErrors) {
  MeshPreviewOptions options;
  EXPECT_DEATH(RenderMeshPreview({}, options), "at least one mesh");
  options.view_yaw_degrees = {0.0, 10.0};
  EXPECT_DEATH(RenderMeshPreview({UnitSphere()}, options), "view_yaw_degrees");
}

TEST(MeshPreviewTest, CameraDistanceScalesOutsideTheBodySizedRange) {
  MeshPreviewOptions options;
  options.panel_width = 80;
  options.panel_height = 80;
  // Largest extent (diameter) d: the camera is 6 units from the centre for d in
  // [0.5, 3], 6 * d / 0.5 below and 6 * d / 3 above; the near plane scales
  // alike, so a tiny mesh is not clipped away.
  struct Case {
    double radius;
    double distance_over_radius;
  };
  for (const Case& test_case :
       {Case{0.002, 24.0}, Case{1.0, 6.0}, Case{40.0, 4.0}}) {
    const double radius = test_case.radius;
    const TriangleMesh sphere =
        MakeIcosphere(Eigen::Vector3d(radius, 0, 0), radius, 3);
    const CoveredBox covered =
        FindCovered(RenderMeshPreview({sphere}, options), 0, 80);
    ASSERT_GT(covered.count, 0) << "radius " << radius;
    EXPECT_NEAR(covered.max_y - covered.min_y + 1,
                SphereDiameterPixels(test_case.distance_over_radius, 80),
                2.0)
        << "radius " << radius;
    EXPECT_NEAR(0.5 * (covered.min_x + covered.max_x), 39.5, 1.5);
  }
}

// Vertex colours replace the clay: a sphere whose left half is blue and right
// half red (seen from the front) shows blue on the left and red on the right.
TEST(MeshPreviewTest, VertexColoursAreShaded) {
  TriangleMesh sphere = MakeIcosphere(Eigen::Vector3d::Zero(), 0.5, 3);
  for (const Eigen::Vector3d& p : sphere.vertices) {
    sphere.vertex_colors.push_back(p.x() < 0
                                       ? Eigen::Vector3f(0.1f, 0.2f, 0.9f)
                                       : Eigen::Vector3f(0.9f, 0.1f, 0.1f));
  }
  MeshPreviewOptions options;
  options.panel_width = 100;
  options.panel_height = 100;
  const Image<uint8_t> image = RenderMeshPreview({sphere}, options);
  const int y = 50;
  EXPECT_GT(image.at(35, y, 2), image.at(35, y, 0) + 60);  // Blue on the left.
  EXPECT_GT(image.at(65, y, 0), image.at(65, y, 2) + 60);  // Red on the right.
}

TEST(MeshPreviewTest, RenderingIsDeterministicAndWritesThePng) {
  MeshPreviewOptions options;
  options.panel_height = 64;
  options.view_yaw_degrees = {25.0, -30.0};
  const std::vector<TriangleMesh> meshes = {
      UnitSphere(),
      MakeBoxMesh(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0.5, 0.7))};
  const Image<uint8_t> first = RenderMeshPreview(meshes, options);
  EXPECT_EQ(RenderMeshPreview(meshes, options).pixels, first.pixels);

  const std::string path = JoinPath(MakeTestDir(), "preview.png");
  WriteMeshPreview(path, meshes, options);
  const Image<uint8_t> read = ReadColorImage(path);
  EXPECT_EQ(read.width, first.width);
  EXPECT_EQ(read.height, first.height);
  EXPECT_EQ(read.pixels, first.pixels);
}

}  // namespace
}  // namespace pina
