// PCL filters behind plain Eigen vectors (see point_cloud_cleaning.h).
#include "pina_ceres/data/point_cloud_cleaning.h"

#include <glog/logging.h>
#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <algorithm>

namespace pina {
namespace {

pcl::PointCloud<pcl::PointXYZ>::Ptr ToPcl(
    const std::vector<Eigen::Vector3d>& points) {
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->resize(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    (*cloud)[i].getVector3fMap() = points[i].cast<float>();
  }
  cloud->width = static_cast<uint32_t>(points.size());
  cloud->height = 1;
  cloud->is_dense = true;
  return cloud;
}

}  // namespace

std::vector<int> StatisticalOutlierInliers(
    const std::vector<Eigen::Vector3d>& points,
    int mean_k,
    double stddev_multiplier) {
  CHECK_GT(mean_k, 0);
  CHECK_GE(stddev_multiplier, 0.0);
  std::vector<int> inliers;
  if (static_cast<int>(points.size()) <= mean_k) {
    // Too few points for neighbour statistics: keep all.
    inliers.resize(points.size());
    for (size_t i = 0; i < points.size(); ++i) inliers[i] = static_cast<int>(i);
    return inliers;
  }
  pcl::StatisticalOutlierRemoval<pcl::PointXYZ> filter;
  filter.setInputCloud(ToPcl(points));
  filter.setMeanK(mean_k);
  filter.setStddevMulThresh(stddev_multiplier);
  pcl::Indices kept;
  filter.filter(kept);
  inliers.assign(kept.begin(), kept.end());
  std::sort(inliers.begin(), inliers.end());
  return inliers;
}

std::vector<Eigen::Vector3d> VoxelDownsample(
    const std::vector<Eigen::Vector3d>& points, double voxel_size) {
  CHECK_GT(voxel_size, 0.0);
  if (points.empty()) return {};
  pcl::VoxelGrid<pcl::PointXYZ> filter;
  filter.setInputCloud(ToPcl(points));
  const float leaf = static_cast<float>(voxel_size);
  filter.setLeafSize(leaf, leaf, leaf);
  pcl::PointCloud<pcl::PointXYZ> filtered;
  filter.filter(filtered);
  std::vector<Eigen::Vector3d> result(filtered.size());
  for (size_t i = 0; i < filtered.size(); ++i) {
    result[i] = filtered[i].getVector3fMap().cast<double>();
  }
  return result;
}

std::vector<Eigen::Vector3d> CleanPointCloud(
    const std::vector<Eigen::Vector3d>& points,
    const PointCloudCleaningOptions& options) {
  CHECK_GE(options.voxel_size, 0.0);
  CHECK_GE(options.outlier_mean_k, 0);
  std::vector<Eigen::Vector3d> cleaned =
      options.voxel_size > 0.0 ? VoxelDownsample(points, options.voxel_size)
                               : points;
  if (options.outlier_mean_k > 0) {
    const std::vector<int> inliers = StatisticalOutlierInliers(
        cleaned, options.outlier_mean_k, options.outlier_stddev);
    std::vector<Eigen::Vector3d> kept;
    kept.reserve(inliers.size());
    for (const int i : inliers) kept.push_back(cleaned[i]);
    cleaned.swap(kept);
  }
  return cleaned;
}

}  // namespace pina
