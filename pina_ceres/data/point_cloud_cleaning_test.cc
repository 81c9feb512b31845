#include "pina_ceres/data/point_cloud_cleaning.h"

#include <gtest/gtest.h>

#include <random>
#include <set>
#include <vector>

namespace pina {
namespace {

TEST(PointCloudCleaning, StatisticalOutlierRemovalDropsInjectedOutliers) {
  // A 1 m x 1 m grid at 5 mm spacing, plus 50 points scattered 5-30 cm off the
  // plane.
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 200; ++i) {
    for (int j = 0; j < 200; ++j)
      points.emplace_back(0.005 * i, 0.005 * j, 2.0);
  }
  const int num_inliers = static_cast<int>(points.size());
  std::mt19937 random(1);
  std::uniform_real_distribution<double> coordinate(0.0, 1.0);
  std::uniform_real_distribution<double> offset(0.05, 0.3);
  for (int k = 0; k < 50; ++k) {
    points.emplace_back(
        coordinate(random), coordinate(random), 2.0 - offset(random));
  }
  const std::vector<int> kept = StatisticalOutlierInliers(points, 16, 2.0);
  int kept_outliers = 0;
  for (const int index : kept) kept_outliers += index >= num_inliers;
  EXPECT_EQ(kept_outliers, 0);
  // Nearly all plane points survive (grid corners have larger neighbour
  // distances).
  EXPECT_GT(static_cast<int>(kept.size()), num_inliers * 99 / 100);

  PointCloudCleaningOptions options;
  const std::vector<Eigen::Vector3d> cleaned = CleanPointCloud(points, options);
  EXPECT_EQ(cleaned.size(), kept.size());
  for (const Eigen::Vector3d& p : cleaned) EXPECT_NEAR(p.z(), 2.0, 1e-6);
}

TEST(PointCloudCleaning, VoxelGridKeepsOneCentroidPerVoxel) {
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 100; ++i) {
    for (int j = 0; j < 100; ++j)
      points.emplace_back(0.001 * i + 0.0005, 0.001 * j + 0.0005, 1.0);
  }
  // 10 cm x 10 cm at 1 mm spacing into 1 cm voxels: 10 x 10 centroids.
  const std::vector<Eigen::Vector3d> down = VoxelDownsample(points, 0.01);
  EXPECT_EQ(down.size(), 100u);
  std::set<std::pair<int, int>> cells;
  for (const Eigen::Vector3d& p : down) {
    cells.emplace(static_cast<int>(p.x() / 0.01),
                  static_cast<int>(p.y() / 0.01));
    EXPECT_NEAR(p.z(), 1.0, 1e-6);
  }
  EXPECT_EQ(cells.size(), 100u);

  PointCloudCleaningOptions options;
  options.voxel_size = 0.01;
  options.outlier_mean_k = 0;
  EXPECT_EQ(CleanPointCloud(points, options).size(), 100u);
  options.voxel_size = 0;
  EXPECT_EQ(CleanPointCloud(points, options).size(), points.size());
}

}  // namespace
}  // namespace pina
