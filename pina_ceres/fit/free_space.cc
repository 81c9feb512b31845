// FreeSpaceMap: a coarse nearest-depth image of the observed points, dilated
// by one cell; SampleFreeSpace: rejection sampling around anchors.
#include "pina_ceres/fit/free_space.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>

namespace pina {

FreeSpaceMap::FreeSpaceMap(const Eigen::Matrix3Xd& world_points,
                           const FitCamera& camera,
                           double cell_size)
    : camera_(camera) {
  CHECK_GT(cell_size, 0.0);
  CHECK_GT(camera.intrinsics.width, 0);
  CHECK_GT(camera.intrinsics.height, 0);
  const Eigen::Matrix3Xd points = camera.cam_from_world * world_points;
  std::vector<double> depths;
  for (int i = 0; i < points.cols(); ++i) {
    if (points(2, i) > 0.0) depths.push_back(points(2, i));
  }
  if (!depths.empty()) {
    std::nth_element(
        depths.begin(), depths.begin() + depths.size() / 2, depths.end());
    const double median = depths[depths.size() / 2];
    cell_pixels_ = std::max(1,
                            static_cast<int>(std::lround(
                                cell_size * camera.intrinsics.fx / median)));
  }
  columns_ = (camera.intrinsics.width + cell_pixels_ - 1) / cell_pixels_;
  rows_ = (camera.intrinsics.height + cell_pixels_ - 1) / cell_pixels_;
  const float infinity = std::numeric_limits<float>::infinity();
  std::vector<float> cells(static_cast<size_t>(columns_) * rows_, infinity);
  for (int i = 0; i < points.cols(); ++i) {
    const Eigen::Vector3d p = points.col(i);
    if (!(p.z() > 0.0)) continue;
    const Eigen::Vector2d pixel = camera.intrinsics.Project(p);
    const int cx =
        static_cast<int>(std::floor((pixel.x() + 0.5) / cell_pixels_));
    const int cy =
        static_cast<int>(std::floor((pixel.y() + 0.5) / cell_pixels_));
    if (cx < 0 || cy < 0 || cx >= columns_ || cy >= rows_) continue;
    float& cell = cells[static_cast<size_t>(cy) * columns_ + cx];
    cell = std::min(cell, static_cast<float>(p.z()));
  }
  nearest_depth_.assign(cells.size(), infinity);
  for (int y = 0; y < rows_; ++y) {
    for (int x = 0; x < columns_; ++x) {
      float nearest = infinity;
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const int nx = x + dx, ny = y + dy;
          if (nx < 0 || ny < 0 || nx >= columns_ || ny >= rows_) continue;
          nearest =
              std::min(nearest, cells[static_cast<size_t>(ny) * columns_ + nx]);
        }
      }
      nearest_depth_[static_cast<size_t>(y) * columns_ + x] = nearest;
    }
  }
}

bool FreeSpaceMap::IsFree(const Eigen::Vector3d& world_point,
                          double depth_margin) const {
  const Eigen::Vector3d p = camera_.cam_from_world * world_point;
  if (!(p.z() > 0.0)) return false;
  const Eigen::Vector2d pixel = camera_.intrinsics.Project(p);
  // Outside the image the camera saw nothing, free or not.
  if (!(pixel.x() >= -0.5 && pixel.y() >= -0.5 &&
        pixel.x() < camera_.intrinsics.width - 0.5 &&
        pixel.y() < camera_.intrinsics.height - 0.5)) {
    return false;
  }
  const int cx = std::min(columns_ - 1,
                          static_cast<int>((pixel.x() + 0.5) / cell_pixels_));
  const int cy =
      std::min(rows_ - 1, static_cast<int>((pixel.y() + 0.5) / cell_pixels_));
  return p.z() + depth_margin <
         nearest_depth_[static_cast<size_t>(cy) * columns_ + cx];
}

Eigen::Matrix3Xd SampleFreeSpace(
    const FreeSpaceMap& map,
    const Eigen::Matrix3Xd& anchors,
    int count,
    double sigma,
    double depth_margin,
    const std::function<bool(const Eigen::Vector3d&)>& keep,
    std::mt19937_64* random) {
  std::vector<Eigen::Vector3d> kept;
  if (anchors.cols() == 0 || count <= 0) return Eigen::Matrix3Xd(3, 0);
  std::uniform_int_distribution<int> pick(0,
                                          static_cast<int>(anchors.cols()) - 1);
  std::normal_distribution<double> offset(0.0, sigma);
  // Most candidates near a person are occluded or too near it: a bounded
  // number of tries, so that a frame seen from behind everything ends early.
  const int max_tries = 20 * count;
  for (int t = 0; t < max_tries && static_cast<int>(kept.size()) < count; ++t) {
    const Eigen::Vector3d candidate =
        anchors.col(pick(*random)) +
        Eigen::Vector3d(offset(*random), offset(*random), offset(*random));
    if (map.IsFree(candidate, depth_margin) && (!keep || keep(candidate))) {
      kept.push_back(candidate);
    }
  }
  Eigen::Matrix3Xd points(3, kept.size());
  for (size_t i = 0; i < kept.size(); ++i) points.col(i) = kept[i];
  return points;
}

}  // namespace pina
