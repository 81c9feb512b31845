// Surface normals of a camera-frame point cloud by principal component analysis of each
// point's k nearest neighbours (PINA Sec. 3.3: "normals from the raw point cloud using PCA
// of points in a local neighbourhood"), oriented towards the camera.
#ifndef PINA_CERES_DATA_NORMALS_H_
#define PINA_CERES_DATA_NORMALS_H_

#include <vector>

#include <Eigen/Core>

namespace pina {

struct NormalEstimationOptions {
  // Neighbours per point, the point itself included. 16-20 smooths sensor noise at a few
  // millimetres without rounding off limbs.
  int num_neighbors = 16;
  // Normals point towards this viewpoint (the camera centre in camera coordinates).
  Eigen::Vector3d viewpoint = Eigen::Vector3d::Zero();
  // k-d tree leaf size; 10-16 measured fastest for 100k-400k points.
  int leaf_size = 12;
  // Query points per batched k-NN search; bounds the neighbour buffer memory.
  int batch_size = 32768;
};

// Normals and planarity confidence for every point.
//   normal: eigenvector of the smallest eigenvalue of the neighbourhood covariance,
//           flipped so that dot(normal, viewpoint - point) >= 0.
//   confidence: 1 - lambda0 / lambda1 in [0, 1] (eigenvalues lambda0 <= lambda1 <= lambda2):
//           1 on a plane, 0 when the smallest two spreads are equal, i.e. when the normal
//           direction is not determined by the neighbourhood (isotropic noise, a thin line).
//           0 as well for points with fewer than 3 distinct neighbours.
// The k-NN search (FLANN, exact single k-d tree) and the eigen-decompositions run on
// NumThreads() threads (serially inside an enclosing parallel region).
void EstimateNormals(const std::vector<Eigen::Vector3d>& points,
                     const NormalEstimationOptions& options,
                     std::vector<Eigen::Vector3d>* normals,
                     std::vector<float>* confidence);

// The PCA normal and confidence of one neighbourhood (as above, unoriented). Exposed for
// tests and for callers with their own neighbour search.
void NormalFromNeighborhood(const std::vector<Eigen::Vector3d>& neighborhood,
                            Eigen::Vector3d* normal,
                            float* confidence);

}  // namespace pina

#endif  // PINA_CERES_DATA_NORMALS_H_
