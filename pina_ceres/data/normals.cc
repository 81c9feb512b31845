// PCA normals: batched exact k-NN search with FLANN's single k-d tree (float coordinates),
// then one 3x3 eigen-decomposition per point (closed form, Eigen's computeDirect).
#include "pina_ceres/data/normals.h"

#include <algorithm>
#include <cmath>

#include <flann/flann.hpp>
#include <glog/logging.h>
#include <Eigen/Eigenvalues>

#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

// Accumulates a neighbourhood relative to its first point (the query), so the covariance
// does not lose precision to large camera-frame coordinates.
class CovarianceAccumulator {
 public:
  explicit CovarianceAccumulator(const Eigen::Vector3d& origin) : origin_(origin) {}
  void Add(const Eigen::Vector3d& point) {
    const Eigen::Vector3d d = point - origin_;
    sum_ += d;
    sum_outer_.noalias() += d * d.transpose();
    ++count_;
  }
  int count() const { return count_; }
  // Normal (smallest eigenvector) and 1 - lambda0 / lambda1.
  void Solve(Eigen::Vector3d* normal, float* confidence) const {
    if (count_ < 3) {
      *normal = Eigen::Vector3d::UnitZ();
      *confidence = 0.0f;
      return;
    }
    const Eigen::Vector3d mean = sum_ / count_;
    const Eigen::Matrix3d covariance = sum_outer_ / count_ - mean * mean.transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver;
    solver.computeDirect(covariance);
    const Eigen::Vector3d& lambda = solver.eigenvalues();  // Increasing.
    *normal = solver.eigenvectors().col(0);
    const double lambda0 = std::max(lambda[0], 0.0);
    const double lambda1 = lambda[1];
    // lambda1 ~ 0: the points are (nearly) on a line or coincide; no plane is defined.
    if (!(lambda1 > 1e-12 * std::max(lambda[2], 1e-300)) || !normal->allFinite()) {
      *confidence = 0.0f;
      if (!normal->allFinite()) *normal = Eigen::Vector3d::UnitZ();
      return;
    }
    *confidence = static_cast<float>(std::clamp(1.0 - lambda0 / lambda1, 0.0, 1.0));
  }

 private:
  Eigen::Vector3d origin_;
  Eigen::Vector3d sum_ = Eigen::Vector3d::Zero();
  Eigen::Matrix3d sum_outer_ = Eigen::Matrix3d::Zero();
  int count_ = 0;
};

}  // namespace

void NormalFromNeighborhood(const std::vector<Eigen::Vector3d>& neighborhood,
                            Eigen::Vector3d* normal,
                            float* confidence) {
  CHECK(normal != nullptr);
  CHECK(confidence != nullptr);
  CovarianceAccumulator accumulator(neighborhood.empty() ? Eigen::Vector3d::Zero()
                                                         : neighborhood.front());
  for (const Eigen::Vector3d& point : neighborhood) accumulator.Add(point);
  accumulator.Solve(normal, confidence);
}

void EstimateNormals(const std::vector<Eigen::Vector3d>& points,
                     const NormalEstimationOptions& options,
                     std::vector<Eigen::Vector3d>* normals,
                     std::vector<float>* confidence) {
  CHECK(normals != nullptr);
  CHECK(confidence != nullptr);
  CHECK_GE(options.num_neighbors, 3);
  CHECK_GE(options.leaf_size, 1);
  CHECK_GE(options.batch_size, 1);
  const int64_t num_points = static_cast<int64_t>(points.size());
  normals->assign(points.size(), Eigen::Vector3d::UnitZ());
  confidence->assign(points.size(), 0.0f);
  if (num_points == 0) return;

  // FLANN works on a contiguous row-major float array.
  std::vector<float> coordinates(3 * points.size());
  ParallelFor(0, num_points, [&](int64_t i) {
    coordinates[3 * i + 0] = static_cast<float>(points[i].x());
    coordinates[3 * i + 1] = static_cast<float>(points[i].y());
    coordinates[3 * i + 2] = static_cast<float>(points[i].z());
  });
  const flann::Matrix<float> dataset(coordinates.data(), points.size(), 3);
  flann::Index<flann::L2_Simple<float>> index(
      dataset, flann::KDTreeSingleIndexParams(options.leaf_size, /*reorder=*/true));
  index.buildIndex();

  const int k = static_cast<int>(std::min<int64_t>(options.num_neighbors, num_points));
  flann::SearchParams search_params;
  search_params.checks = flann::FLANN_CHECKS_UNLIMITED;
  search_params.eps = 0.0f;
  search_params.sorted = false;  // Covariances do not depend on the order.
  search_params.cores = NumThreads();

  const int64_t batch_size = std::min<int64_t>(options.batch_size, num_points);
  std::vector<size_t> neighbor_buffer(static_cast<size_t>(batch_size) * k);
  std::vector<float> distance_buffer(static_cast<size_t>(batch_size) * k);
  for (int64_t begin = 0; begin < num_points; begin += batch_size) {
    const int64_t count = std::min(batch_size, num_points - begin);
    const flann::Matrix<float> queries(coordinates.data() + 3 * begin, count, 3);
    flann::Matrix<size_t> neighbors(neighbor_buffer.data(), count, k);
    flann::Matrix<float> distances(distance_buffer.data(), count, k);
    index.knnSearch(queries, neighbors, distances, k, search_params);

    ParallelFor(0, count, [&](int64_t q) {
      const int64_t i = begin + q;
      CovarianceAccumulator accumulator(points[i]);
      const size_t* row = neighbors[q];
      for (int j = 0; j < k; ++j) accumulator.Add(points[row[j]]);
      Eigen::Vector3d normal;
      accumulator.Solve(&normal, &(*confidence)[i]);
      if (normal.dot(options.viewpoint - points[i]) < 0.0) normal = -normal;
      (*normals)[i] = normal;
    });
  }
}

}  // namespace pina
