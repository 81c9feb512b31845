// Area-weighted surface sampling.
#include "pina_ceres/geometry/surface_sampling.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "pina_ceres/util/error.h"
#include "pina_ceres/util/random.h"

namespace pina {
SurfaceSamples SampleSurface(const TriangleMesh& mesh,
                             int num_samples,
                             uint64_t seed) {
  CHECK_GE(num_samples, 0);
  const int num_faces = mesh.num_faces();
  // Cumulative areas; a face is chosen by binary search of a uniform value in
  // [0, total).
  std::vector<double> cumulative(num_faces);
  double total = 0;
  for (int f = 0; f < num_faces; ++f) {
    total += mesh.FaceArea(f);
    cumulative[f] = total;
  }
  PINA_INPUT_CHECK(total > 0 && std::isfinite(total),
                   "cannot sample a mesh with surface area ",
                   total,
                   " (",
                   num_faces,
                   " faces)");
  SurfaceSamples samples;
  samples.points.resize(num_samples);
  samples.normals.resize(num_samples);
  samples.faces.resize(num_samples);
  samples.barycentrics.resize(num_samples);
  std::mt19937_64 rng(seed);
  for (int i = 0; i < num_samples; ++i) {
    const double target = Uniform01(&rng) * total;
    int f = static_cast<int>(
        std::upper_bound(cumulative.begin(), cumulative.end(), target) -
        cumulative.begin());
    f = std::min(f, num_faces - 1);  // Guards target == total after rounding.
    // Uniform point in a triangle: sqrt warps the first variable so that the
    // density is constant over the area.
    const double r1 = std::sqrt(Uniform01(&rng));
    const double r2 = Uniform01(&rng);
    const Eigen::Vector3d weights(1.0 - r1, r1 * (1.0 - r2), r1 * r2);
    const Eigen::Vector3i& face = mesh.faces[f];
    samples.points[i] = weights[0] * mesh.vertices[face[0]] +
                        weights[1] * mesh.vertices[face[1]] +
                        weights[2] * mesh.vertices[face[2]];
    samples.normals[i] = mesh.FaceNormal(f);
    samples.faces[i] = f;
    samples.barycentrics[i] = weights;
  }
  return samples;
}

}  // namespace pina
