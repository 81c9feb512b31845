// Zero level set extraction of a scalar field sampled on a regular grid
// (marching tetrahedra), and the clean-up steps extracted surfaces need:
// keeping the largest connected component and Taubin smoothing.
//
// Why marching tetrahedra and not marching cubes: every cube of the grid is
// split into the same 6 tetrahedra around its main diagonal (Kuhn/Freudenthal
// split). That split is consistent across neighbouring cubes (every face
// diagonal runs from the face's lowest to its highest corner), so the zero set
// of the piecewise linear interpolant is watertight and a 2-manifold whenever
// no sample is exactly zero, with no ambiguous cases and no case table. Exact
// zeros are nudged to a tiny positive value (treated as outside).
#ifndef PINA_CERES_GEOMETRY_ISO_SURFACE_H_
#define PINA_CERES_GEOMETRY_ISO_SURFACE_H_

#include <Eigen/Core>
#include <functional>
#include <vector>

#include "pina_ceres/geometry/triangle_mesh.h"

namespace pina {

// The sample lattice: sample (i, j, k) sits at min_corner + voxel_size * (i, j,
// k), with 0 <= i < resolution.x() etc. Grid values are stored x fastest: index
// = i + resolution.x() * (j + resolution.y() * k).
struct IsoSurfaceGrid {
  Eigen::Vector3d min_corner = Eigen::Vector3d::Zero();
  double voxel_size = 1.0;
  Eigen::Vector3i resolution =
      Eigen::Vector3i::Constant(2);  // Samples per axis (>= 2).

  int64_t num_samples() const {
    return static_cast<int64_t>(resolution.x()) * resolution.y() *
           resolution.z();
  }
  Eigen::Vector3d SamplePosition(int i, int j, int k) const {
    return min_corner + voxel_size * Eigen::Vector3d(i, j, k);
  }
};

// Extracts the surface {f = 0} of grid values (negative = inside) as a closed,
// manifold mesh with welded vertices (one vertex per crossed lattice edge) and
// triangles counter-clockwise seen from outside (outward normals). Samples on
// the grid boundary are treated as outside (at least +tiny), so the result is
// closed even when the surface touches the grid boundary. `values` must have
// grid.num_samples() entries.
TriangleMesh ExtractIsoSurface(const std::vector<double>& values,
                               const IsoSurfaceGrid& grid);
TriangleMesh ExtractIsoSurface(const std::vector<float>& values,
                               const IsoSurfaceGrid& grid);

// Samples `field` (e.g. a signed distance function; negative = inside) on the
// grid in parallel (ParallelFor; `field` must be thread safe), then extracts
// its zero level set.
TriangleMesh ExtractIsoSurface(
    const std::function<double(const Eigen::Vector3d&)>& field,
    const IsoSurfaceGrid& grid);

// Samples `field` on the grid in parallel (the values ExtractIsoSurface
// consumes).
std::vector<double> SampleGrid(
    const std::function<double(const Eigen::Vector3d&)>& field,
    const IsoSurfaceGrid& grid);

// Keeps the connected component (through shared vertices) with the most faces;
// drops unreferenced vertices and per-vertex data. Returns the number of
// components found.
int KeepLargestComponent(TriangleMesh* mesh);

// Taubin lambda/mu smoothing with uniform (umbrella) weights: low-pass
// filtering that, unlike plain Laplacian smoothing, hardly shrinks the surface.
// Connectivity is unchanged.
void TaubinSmooth(int iterations,
                  TriangleMesh* mesh,
                  double lambda = 0.5,
                  double mu = -0.53);

// Vertex neighbours (sorted, unique) from the faces.
std::vector<std::vector<int>> VertexNeighbours(const TriangleMesh& mesh);

}  // namespace pina

#endif  // PINA_CERES_GEOMETRY_ISO_SURFACE_H_
