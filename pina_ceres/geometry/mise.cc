// MISE: coarse-to-fine sampling of a signed distance field on nested lattices
// (see mise.h for the refinement criterion and why it is safe).
#include "pina_ceres/geometry/mise.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "pina_ceres/util/error.h"

namespace pina {
namespace {

// ExtractIsoSurface's reading of a sample (iso_surface.cc): unknown is
// outside, samples on the grid boundary are at least +tiny (the mesh is closed
// there), exact zeros are +tiny. The criterion must see the values the
// extraction sees, so that a cell the extraction would cut (e.g. at the grid
// boundary of a field that is negative there) is refined.
constexpr double kNudge = 1e-12;

double ExtractedValue(double v, bool on_boundary) {
  if (!std::isfinite(v)) return 1.0;
  if (on_boundary) return std::max(v, kNudge);
  return v == 0.0 ? kNudge : v;
}

// Lattice points of the final grid addressed at a coarser level: level point
// (i, j, k) is final sample (i, j, k) * stride.
class LevelIndexer {
 public:
  LevelIndexer(const IsoSurfaceGrid& grid, int stride)
      : resolution_(grid.resolution), stride_(stride) {}

  int64_t operator()(int i, int j, int k) const {
    return static_cast<int64_t>(i) * stride_ +
           static_cast<int64_t>(resolution_.x()) *
               (static_cast<int64_t>(j) * stride_ +
                static_cast<int64_t>(resolution_.y()) *
                    (static_cast<int64_t>(k) * stride_));
  }
  bool OnBoundary(int i, int j, int k) const {
    return i == 0 || j == 0 || k == 0 ||
           static_cast<int64_t>(i) * stride_ == resolution_.x() - 1 ||
           static_cast<int64_t>(j) * stride_ == resolution_.y() - 1 ||
           static_cast<int64_t>(k) * stride_ == resolution_.z() - 1;
  }

 private:
  Eigen::Vector3i resolution_;
  int stride_;
};

// Evaluates `field` at the final-grid samples `indices` into `values`.
void EvaluateSamples(const IsoSurfaceGrid& grid,
                     const std::vector<int64_t>& indices,
                     const BatchedScalarField& field,
                     std::vector<double>* values) {
  if (indices.empty()) return;
  const int64_t nx = grid.resolution.x();
  const int64_t ny = grid.resolution.y();
  Eigen::Matrix3Xd points(3, static_cast<Eigen::Index>(indices.size()));
  for (size_t n = 0; n < indices.size(); ++n) {
    const int64_t index = indices[n];
    points.col(n) = grid.SamplePosition(static_cast<int>(index % nx),
                                        static_cast<int>((index / nx) % ny),
                                        static_cast<int>(index / (nx * ny)));
  }
  Eigen::VectorXd sampled;
  field(points, &sampled);
  CHECK_EQ(sampled.size(), points.cols()) << "the field returned a wrong size";
  for (size_t n = 0; n < indices.size(); ++n) {
    (*values)[indices[n]] = sampled[n];
  }
}

}  // namespace

MiseOptions MiseOptionsFromFlagValues(int base_resolution,
                                      int num_upsampling_steps) {
  constexpr int kMaxCells = 1024;
  PINA_INPUT_CHECK(base_resolution >= 4 && base_resolution <= kMaxCells,
                   "--mise_base_resolution must be in 4..",
                   kMaxCells,
                   ", got ",
                   base_resolution);
  PINA_INPUT_CHECK(num_upsampling_steps >= 0 && num_upsampling_steps <= 6,
                   "--mise_upsampling_steps must be in 0..6, got ",
                   num_upsampling_steps);
  PINA_INPUT_CHECK(
      (static_cast<int64_t>(base_resolution) << num_upsampling_steps) <=
          kMaxCells,
      "--mise_base_resolution x 2^--mise_upsampling_steps (the final cells) "
      "must be at most ",
      kMaxCells,
      ", got ",
      base_resolution,
      " x 2^",
      num_upsampling_steps);
  MiseOptions options;
  options.base_resolution = base_resolution;
  options.num_upsampling_steps = num_upsampling_steps;
  return options;
}

IsoSurfaceGrid MiseGrid(const Eigen::AlignedBox3d& box,
                        const MiseOptions& options) {
  CHECK_GE(options.base_resolution, 1);
  CHECK_GE(options.num_upsampling_steps, 0);
  CHECK_LE(options.num_upsampling_steps, 12);
  CHECK_GE(options.band_factor, 0.0);
  CHECK(!box.isEmpty());
  const Eigen::Vector3d extent = box.sizes();
  CHECK_GT(extent.maxCoeff(), 0.0);
  const int scale = 1 << options.num_upsampling_steps;
  IsoSurfaceGrid grid;
  grid.min_corner = box.min();
  grid.voxel_size = extent.maxCoeff() /
                    (static_cast<double>(options.base_resolution) * scale);
  // Powers of two: exact, so coarse lattice points are final samples exactly.
  const double coarse_voxel = grid.voxel_size * scale;
  for (int axis = 0; axis < 3; ++axis) {
    // The small margin keeps the longest side at base_resolution cells when
    // its extent / coarse_voxel rounds up by an ulp.
    const int cells = std::max(
        1, static_cast<int>(std::ceil(extent[axis] / coarse_voxel - 1e-9)));
    grid.resolution[axis] = cells * scale + 1;
  }
  return grid;
}

MiseResult SampleGridMise(const Eigen::AlignedBox3d& box,
                          const MiseOptions& options,
                          const BatchedScalarField& field) {
  CHECK(field);
  MiseResult result;
  result.grid = MiseGrid(box, options);
  const IsoSurfaceGrid& grid = result.grid;
  const int num_steps = options.num_upsampling_steps;
  const Eigen::Vector3i base_cells =
      (grid.resolution.array() - 1) / (1 << num_steps);
  result.values.assign(grid.num_samples(), 0.0);
  std::vector<uint8_t> evaluated(grid.num_samples(), 0);

  // Cells to subdivide at the previous level (x fastest), none before level 0.
  std::vector<uint8_t> refine;
  Eigen::Vector3i previous_cells = Eigen::Vector3i::Zero();
  for (int level = 0; level <= num_steps; ++level) {
    const int stride = 1 << (num_steps - level);
    const LevelIndexer index(grid, stride);
    const Eigen::Vector3i cells = base_cells * (1 << level);

    // New points: the whole lattice at level 0, then the 3 x 3 x 3 points of
    // each subdivided cell that were not evaluated before.
    std::vector<int64_t> batch;
    if (level == 0) {
      for (int k = 0; k <= cells.z(); ++k) {
        for (int j = 0; j <= cells.y(); ++j) {
          for (int i = 0; i <= cells.x(); ++i) {
            batch.push_back(index(i, j, k));
            evaluated[batch.back()] = 1;
          }
        }
      }
    } else {
      for (int ck = 0; ck < previous_cells.z(); ++ck) {
        for (int cj = 0; cj < previous_cells.y(); ++cj) {
          for (int ci = 0; ci < previous_cells.x(); ++ci) {
            if (!refine[ci +
                        static_cast<int64_t>(previous_cells.x()) *
                            (cj +
                             static_cast<int64_t>(previous_cells.y()) * ck)]) {
              continue;
            }
            for (int c = 0; c < 3; ++c) {
              for (int b = 0; b < 3; ++b) {
                for (int a = 0; a < 3; ++a) {
                  const int64_t sample =
                      index(2 * ci + a, 2 * cj + b, 2 * ck + c);
                  if (!evaluated[sample]) batch.push_back(sample);
                  evaluated[sample] = 1;
                }
              }
            }
          }
        }
      }
    }
    EvaluateSamples(grid, batch, field, &result.values);
    result.evaluations_per_level.push_back(static_cast<int64_t>(batch.size()));
    result.num_evaluations += static_cast<int64_t>(batch.size());

    // The level's other new points lie in cells ruled surface-free: the
    // coarser level's trilinear interpolation, which at a midpoint of the
    // coarser lattice is the mean of its 2, 4 or 8 coarser neighbours.
    if (level > 0) {
      for (int k = 0; k <= cells.z(); ++k) {
        for (int j = 0; j <= cells.y(); ++j) {
          for (int i = 0; i <= cells.x(); ++i) {
            if (((i | j | k) & 1) == 0) continue;  // A coarser point.
            const int64_t sample = index(i, j, k);
            if (evaluated[sample]) continue;
            double sum = 0.0;
            int count = 0;
            for (int dk = (k & 1) ? -1 : 0; dk <= ((k & 1) ? 1 : 0); dk += 2) {
              for (int dj = (j & 1) ? -1 : 0; dj <= ((j & 1) ? 1 : 0);
                   dj += 2) {
                for (int di = (i & 1) ? -1 : 0; di <= ((i & 1) ? 1 : 0);
                     di += 2) {
                  sum += result.values[index(i + di, j + dj, k + dk)];
                  ++count;
                }
              }
            }
            result.values[sample] = sum / count;
          }
        }
      }
    }
    if (level == num_steps) break;

    // Cells of this level to subdivide: those inside subdivided cells (the
    // only ones whose corners were all evaluated) that pass the criterion.
    const double threshold =
        options.band_factor * std::sqrt(3.0) * grid.voxel_size * stride;
    std::vector<uint8_t> next(
        static_cast<size_t>(cells.x()) * cells.y() * cells.z(), 0);
    for (int k = 0; k < cells.z(); ++k) {
      for (int j = 0; j < cells.y(); ++j) {
        for (int i = 0; i < cells.x(); ++i) {
          if (level > 0 &&
              !refine[i / 2 +
                      static_cast<int64_t>(previous_cells.x()) *
                          (j / 2 + static_cast<int64_t>(previous_cells.y()) *
                                       (k / 2))]) {
            continue;
          }
          int num_inside = 0;
          double min_abs = std::numeric_limits<double>::infinity();
          for (int c = 0; c < 8; ++c) {
            const int ci = i + (c & 1), cj = j + ((c >> 1) & 1),
                      ck = k + (c >> 2);
            const double v = ExtractedValue(result.values[index(ci, cj, ck)],
                                            index.OnBoundary(ci, cj, ck));
            num_inside += v < 0.0;
            min_abs = std::min(min_abs, std::abs(v));
          }
          if ((num_inside > 0 && num_inside < 8) || min_abs < threshold) {
            next[i + static_cast<int64_t>(cells.x()) *
                         (j + static_cast<int64_t>(cells.y()) * k)] = 1;
          }
        }
      }
    }
    refine = std::move(next);
    previous_cells = cells;
  }
  return result;
}

TriangleMesh ExtractIsoSurfaceMise(const Eigen::AlignedBox3d& box,
                                   const MiseOptions& options,
                                   const BatchedScalarField& field,
                                   int64_t* num_evaluations) {
  const MiseResult sampled = SampleGridMise(box, options, field);
  if (num_evaluations != nullptr) *num_evaluations = sampled.num_evaluations;
  return ExtractIsoSurface(sampled.values, sampled.grid);
}

}  // namespace pina
