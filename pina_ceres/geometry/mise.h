// Multiresolution iso-surface extraction (MISE; Mescheder et al. 2019,
// Occupancy Networks, used by SNARF and PINA) for signed distance fields:
// the field is sampled on a coarse lattice, and only the cells that may hold
// the surface are subdivided (twice finer per step) and sampled at their new
// lattice points. The result is the dense grid of the final resolution, in
// the layout ExtractIsoSurface consumes, with far fewer field evaluations.
//
// Refinement criterion (SDF-specific, chosen so that thin parts are kept): a
// cell of diagonal d is subdivided when its corner values change sign OR the
// smallest |f| over its 8 corners is below band_factor * d. Why this is safe:
// if f is L-Lipschitz with L <= band_factor (a true SDF has L = 1), every
// point of the cell is within d of each corner, so a cell whose corners all
// have |f| >= band_factor * d has the sign of its corners everywhere and no
// surface inside, however thin the part that passes nearby; a part thinner
// than the cell, which the corner signs alone miss (Occupancy Networks' test,
// band_factor = 0), brings the corners within d of the surface and is refined.
// Taking the smallest |f| over the corners, rather than the largest (one
// corner would already suffice for a 1-Lipschitz field), adds a margin for
// learned SDFs, whose slope is only approximately 1.
//
// Unevaluated lattice points, all inside cells ruled surface-free, get the
// trilinear interpolation of the coarser level (a convex combination of
// corner values of one sign, so the sign is kept). Consequence: when the
// Lipschitz bound holds, every lattice edge the surface crosses has both ends
// evaluated exactly, and ExtractIsoSurface of the MISE grid is the mesh of the
// dense grid, vertex for vertex.
#ifndef PINA_CERES_GEOMETRY_MISE_H_
#define PINA_CERES_GEOMETRY_MISE_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <vector>

#include "pina_ceres/geometry/iso_surface.h"
#include "pina_ceres/geometry/triangle_mesh.h"

namespace pina {

struct MiseOptions {
  // Cells along the box's longest side at the coarsest level.
  int base_resolution = 32;
  // Each step halves the cells: final cells = base_resolution *
  // 2^num_upsampling_steps along the longest side (32, 2 -> 128).
  int num_upsampling_steps = 2;
  // Cells whose corners all have |f| >= band_factor * cell diagonal are not
  // subdivided (see the file comment); must be >= 0. 0 = sign changes only
  // (misses parts thinner than a coarse cell).
  double band_factor = 1.0;
};

// The tools' MISE flags (--mise_base_resolution, --mise_upsampling_steps of
// pina_fit and pina_animate) as options, checked once for all of them: throws
// InputError naming the flag unless the base resolution is in 4..1024, the
// steps in 0..6 and the final cells (base * 2^steps) at most 1024 along the
// longest side (the final grid is held densely: 1024 cells along a standing
// body's box are about 2 GB of samples).
MiseOptions MiseOptionsFromFlagValues(int base_resolution,
                                      int num_upsampling_steps);

// Fills `values` (resized to points.cols()) with the field (signed distance,
// negative inside) at the columns of `points`. Called once per level with
// all of the level's new points, so it may batch and parallelise.
using BatchedScalarField = std::function<void(const Eigen::Matrix3Xd& points,
                                              Eigen::VectorXd* values)>;

// The final lattice MISE samples for `box` (non-empty): voxel = longest
// side / (base_resolution * 2^steps), min_corner = box.min(), and per axis
// a whole number of coarse cells (ceil), so that the box is covered.
IsoSurfaceGrid MiseGrid(const Eigen::AlignedBox3d& box,
                        const MiseOptions& options);

struct MiseResult {
  IsoSurfaceGrid grid;          // MiseGrid(box, options).
  std::vector<double> values;   // grid.num_samples(), ExtractIsoSurface order.
  int64_t num_evaluations = 0;  // Points passed to the field.
  std::vector<int64_t> evaluations_per_level;  // Coarsest first.
};

// Samples `field` by MISE (deterministic: the points and their order depend
// only on the field's values). CHECKs the options (programmer error).
MiseResult SampleGridMise(const Eigen::AlignedBox3d& box,
                          const MiseOptions& options,
                          const BatchedScalarField& field);

// ExtractIsoSurface of SampleGridMise's grid (no component selection).
// `num_evaluations`, when not null, receives the field evaluations.
TriangleMesh ExtractIsoSurfaceMise(const Eigen::AlignedBox3d& box,
                                   const MiseOptions& options,
                                   const BatchedScalarField& field,
                                   int64_t* num_evaluations = nullptr);

}  // namespace pina

#endif  // PINA_CERES_GEOMETRY_MISE_H_
