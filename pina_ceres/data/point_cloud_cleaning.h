// Point cloud cleaning with PCL: voxel-grid down-sampling and statistical
// outlier removal (flying pixels at depth edges, sensor speckle). PCL stays
// inside the .cc file: its headers are slow to compile.
#ifndef PINA_CERES_DATA_POINT_CLOUD_CLEANING_H_
#define PINA_CERES_DATA_POINT_CLOUD_CLEANING_H_

#include <Eigen/Core>
#include <vector>

namespace pina {

struct PointCloudCleaningOptions {
  // Voxel-grid leaf size in metres (one centroid per occupied voxel); 0
  // disables.
  double voxel_size = 0.0;
  // Statistical outlier removal: a point is dropped when its mean distance to
  // its outlier_mean_k nearest neighbours exceeds mean + outlier_stddev *
  // stddev of that quantity over the cloud. outlier_mean_k = 0 disables.
  int outlier_mean_k = 16;
  double outlier_stddev = 2.0;
};

// Voxel down-sampling, then outlier removal. Returns the kept points.
std::vector<Eigen::Vector3d> CleanPointCloud(
    const std::vector<Eigen::Vector3d>& points,
    const PointCloudCleaningOptions& options);

// Indices of the points kept by statistical outlier removal (sorted).
std::vector<int> StatisticalOutlierInliers(
    const std::vector<Eigen::Vector3d>& points,
    int mean_k,
    double stddev_multiplier);
// Voxel-grid centroids.
std::vector<Eigen::Vector3d> VoxelDownsample(
    const std::vector<Eigen::Vector3d>& points, double voxel_size);

}  // namespace pina

#endif  // PINA_CERES_DATA_POINT_CLOUD_CLEANING_H_
