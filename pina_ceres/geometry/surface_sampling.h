// Area-weighted uniform sampling of points on a triangle mesh (surface samples
// for losses, Chamfer distances and normal consistency).
#ifndef PINA_CERES_GEOMETRY_SURFACE_SAMPLING_H_
#define PINA_CERES_GEOMETRY_SURFACE_SAMPLING_H_

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "pina_ceres/geometry/triangle_mesh.h"

namespace pina {

struct SurfaceSamples {
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector3d>
      normals;             // Unit face normal of each sample's face.
  std::vector<int> faces;  // Face index of each sample.
  std::vector<Eigen::Vector3d>
      barycentrics;  // Weights of the face's corners 0, 1, 2.

  int size() const { return static_cast<int>(points.size()); }
};

// `num_samples` points distributed uniformly over the surface (faces chosen
// with probability proportional to their area, points uniform within the face).
// Deterministic for a given seed on every platform: the random numbers come
// from std::mt19937_64 and are mapped to [0, 1) by Uniform01 (util/random.h)
// rather than by std::uniform_real_distribution, whose output is implementation
// defined. Throws InputError for a mesh of zero surface area.
SurfaceSamples SampleSurface(const TriangleMesh& mesh,
                             int num_samples,
                             uint64_t seed);

}  // namespace pina

#endif  // PINA_CERES_GEOMETRY_SURFACE_SAMPLING_H_
