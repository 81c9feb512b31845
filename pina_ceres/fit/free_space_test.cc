// FreeSpaceMap and SampleFreeSpace on a known scene: a square patch of
// observed points 2 m in front of a camera.
#include "pina_ceres/fit/free_space.h"

#include <gtest/gtest.h>

#include <random>

namespace pina {
namespace {

// A camera at (0, 0, -2) looking along +z (world = camera frame shifted);
// observed points on the square |x|, |y| <= 0.3 at world z = 0, 5 mm apart.
struct PatchScene {
  PatchScene() {
    camera.intrinsics.width = 320;
    camera.intrinsics.height = 240;
    camera.intrinsics.fx = camera.intrinsics.fy = 250.0;
    camera.intrinsics.cx = 159.5;
    camera.intrinsics.cy = 119.5;
    camera.cam_from_world =
        Eigen::Isometry3d(Eigen::Translation3d(0.0, 0.0, 2.0));
    const int n = 121;
    points.resize(3, n * n);
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < n; ++j) {
        points.col(i * n + j) =
            Eigen::Vector3d(-0.3 + 0.005 * i, -0.3 + 0.005 * j, 0.0);
      }
    }
  }
  FitCamera camera;
  Eigen::Matrix3Xd points;
};

TEST(FreeSpaceMap, InFrontOfTheSurfaceAndBesideItIsFree) {
  const PatchScene scene;
  const FreeSpaceMap map(scene.points, scene.camera, 0.015);
  // 1.5 cm at 2 m with fx 250: 2 pixels per cell.
  EXPECT_EQ(map.cell_pixels(), 2);
  const double margin = 0.02;
  // In front of the patch, by more than the margin.
  EXPECT_TRUE(map.IsFree(Eigen::Vector3d(0.1, -0.1, -0.5), margin));
  EXPECT_TRUE(map.IsFree(Eigen::Vector3d(0.0, 0.0, -0.03), margin));
  // Within the margin, and behind it (occluded).
  EXPECT_FALSE(map.IsFree(Eigen::Vector3d(0.0, 0.0, -0.01), margin));
  EXPECT_FALSE(map.IsFree(Eigen::Vector3d(0.1, 0.1, 0.2), margin));
  // Beside the patch (a ray that met nothing), at any depth.
  EXPECT_TRUE(map.IsFree(Eigen::Vector3d(0.5, 0.0, 0.5), margin));
  // Behind the patch's plane, projecting 1 pixel beyond its edge (at 37.5
  // pixels from the centre): the cell neighbourhood still holds the patch.
  // 7 pixels beyond, it does not.
  EXPECT_FALSE(map.IsFree(Eigen::Vector3d(38.5 * 2.1 / 250, 0.0, 0.1), margin));
  EXPECT_TRUE(map.IsFree(Eigen::Vector3d(44.5 * 2.1 / 250, 0.0, 0.1), margin));
  // Outside the image and behind the camera: not seen.
  EXPECT_FALSE(map.IsFree(Eigen::Vector3d(3.0, 0.0, 0.0), margin));
  EXPECT_FALSE(map.IsFree(Eigen::Vector3d(0.0, 0.0, -2.5), margin));
}

TEST(SampleFreeSpace, KeepsOnlyFreePointsThatPassTheFilter) {
  const PatchScene scene;
  const FreeSpaceMap map(scene.points, scene.camera, 0.015);
  std::mt19937_64 random(3);
  const Eigen::Matrix3Xd anchors = scene.points.leftCols(2000);
  const auto far_from_patch = [](const Eigen::Vector3d& p) {
    return std::abs(p.z()) > 0.03;
  };
  const Eigen::Matrix3Xd samples =
      SampleFreeSpace(map, anchors, 300, 0.05, 0.02, far_from_patch, &random);
  ASSERT_EQ(samples.cols(), 300);
  int in_front = 0;
  for (int i = 0; i < samples.cols(); ++i) {
    EXPECT_TRUE(map.IsFree(samples.col(i), 0.02));
    EXPECT_TRUE(far_from_patch(samples.col(i)));
    // In front of the patch, or beside it.
    const bool over_patch =
        std::abs(samples(0, i)) < 0.29 && std::abs(samples(1, i)) < 0.29;
    if (over_patch) {
      EXPECT_LT(samples(2, i), -0.02);
      ++in_front;
    }
  }
  EXPECT_GT(in_front, 50);
  // No anchors: nothing.
  EXPECT_EQ(
      SampleFreeSpace(map, Eigen::Matrix3Xd(3, 0), 10, 0.05, 0.02, {}, &random)
          .cols(),
      0);
}

}  // namespace
}  // namespace pina
