// MISE against dense sampling on analytic SDFs: the same mesh, vertex for
// vertex, at the same final lattice, with far fewer evaluations; thin parts
// (a torus and a capsule thinner than a coarse cell) that the sign-change
// criterion alone loses are kept by the distance band. The tools' flag
// values are checked in one place.
#include "pina_ceres/geometry/mise.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>

#include "pina_ceres/geometry/iso_surface.h"
#include "tests/test_util.h"

namespace pina {
namespace {

using PointField = std::function<double(const Eigen::Vector3d&)>;

// Counts the evaluations it makes, so that tests can check MISE's count.
BatchedScalarField Batched(const PointField& field, int64_t* count) {
  return
      [field, count](const Eigen::Matrix3Xd& points, Eigen::VectorXd* values) {
        values->resize(points.cols());
        for (Eigen::Index n = 0; n < points.cols(); ++n) {
          (*values)[n] = field(points.col(n));
        }
        *count += points.cols();
      };
}

double SphereSdf(const Eigen::Vector3d& x) {
  return (x - Eigen::Vector3d(0.031, -0.017, 0.012)).norm() - 0.6;
}

// Tube radius 0.015 m around a circle of radius 0.5 in a tilted plane.
double ThinTorusSdf(const Eigen::Vector3d& x) {
  const Eigen::Vector3d p =
      Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 1, 0).normalized()) * x;
  const double ring = std::hypot(p.x(), p.y()) - 0.5;
  return std::hypot(ring, p.z()) - 0.015;
}

// Radius 0.012 m around a slanted segment.
double ThinCapsuleSdf(const Eigen::Vector3d& x) {
  const Eigen::Vector3d a(-0.5, -0.3, -0.05), b(0.4, 0.5, 0.1);
  const double t =
      std::clamp((x - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
  return (x - (a + t * (b - a))).norm() - 0.012;
}

struct Comparison {
  TriangleMesh dense, mise;
  int64_t dense_evaluations = 0, mise_evaluations = 0;
  MiseResult sampled;
};

Comparison Compare(const PointField& field,
                   const Eigen::AlignedBox3d& box,
                   const MiseOptions& options) {
  Comparison comparison;
  const IsoSurfaceGrid grid = MiseGrid(box, options);
  comparison.dense_evaluations = grid.num_samples();
  comparison.dense = ExtractIsoSurface(SampleGrid(field, grid), grid);
  comparison.sampled = SampleGridMise(
      box, options, Batched(field, &comparison.mise_evaluations));
  comparison.mise =
      ExtractIsoSurface(comparison.sampled.values, comparison.sampled.grid);
  printf("dense %lld evaluations, MISE %lld (%.1f%%), %d vertices\n",
         static_cast<long long>(comparison.dense_evaluations),
         static_cast<long long>(comparison.mise_evaluations),
         100.0 * comparison.mise_evaluations / comparison.dense_evaluations,
         comparison.dense.num_vertices());
  return comparison;
}

void ExpectSameMesh(const TriangleMesh& expected, const TriangleMesh& actual) {
  ASSERT_EQ(actual.num_vertices(), expected.num_vertices());
  ASSERT_EQ(actual.num_faces(), expected.num_faces());
  for (int v = 0; v < expected.num_vertices(); ++v) {
    ASSERT_EQ(actual.vertices[v], expected.vertices[v]) << "vertex " << v;
  }
  for (int f = 0; f < expected.num_faces(); ++f) {
    ASSERT_EQ(actual.faces[f], expected.faces[f]) << "face " << f;
  }
}

const Eigen::AlignedBox3d kCube(Eigen::Vector3d::Constant(-1.0),
                                Eigen::Vector3d::Constant(1.0));

TEST(MiseGrid, CoversTheBoxWithWholeCoarseCells) {
  MiseOptions options;
  options.base_resolution = 10;
  options.num_upsampling_steps = 3;
  const Eigen::AlignedBox3d box(Eigen::Vector3d(-0.3, 0.1, 2.0),
                                Eigen::Vector3d(0.7, 0.35, 2.05));
  const IsoSurfaceGrid grid = MiseGrid(box, options);
  EXPECT_EQ(grid.min_corner, box.min());
  EXPECT_DOUBLE_EQ(grid.voxel_size, 1.0 / 80);
  // 10 coarse cells along x; ceil(2.5) = 3 along y; ceil(0.5) = 1 along z.
  EXPECT_EQ(grid.resolution, Eigen::Vector3i(81, 25, 9));
  for (int axis = 0; axis < 3; ++axis) {
    EXPECT_GE(
        grid.min_corner[axis] + grid.voxel_size * (grid.resolution[axis] - 1),
        box.max()[axis] - 1e-12);
  }
}

TEST(Mise, SphereMeshEqualsDenseWithFewerEvaluations) {
  MiseOptions options;
  options.base_resolution = 16;
  options.num_upsampling_steps = 3;  // 128 cells.
  const Comparison c = Compare(SphereSdf, kCube, options);
  ASSERT_GT(c.dense.num_vertices(), 10000);
  ExpectSameMesh(c.dense, c.mise);
  EXPECT_EQ(c.mise_evaluations, c.sampled.num_evaluations);
  EXPECT_EQ(c.dense_evaluations, 129 * 129 * 129);
  // Measured 247,278 (11.5% of 2,146,689).
  EXPECT_LT(c.mise_evaluations, c.dense_evaluations / 7);
  int64_t sum = 0;
  for (int64_t n : c.sampled.evaluations_per_level) sum += n;
  EXPECT_EQ(sum, c.sampled.num_evaluations);
  EXPECT_EQ(c.sampled.evaluations_per_level.front(), 17 * 17 * 17);
}

TEST(Mise, EvaluationCountsAreDeterministic) {
  MiseOptions options;
  options.base_resolution = 12;
  options.num_upsampling_steps = 2;
  int64_t first_count = 0, second_count = 0;
  const MiseResult first =
      SampleGridMise(kCube, options, Batched(SphereSdf, &first_count));
  const MiseResult second =
      SampleGridMise(kCube, options, Batched(SphereSdf, &second_count));
  EXPECT_EQ(first_count, second_count);
  EXPECT_EQ(first.evaluations_per_level, second.evaluations_per_level);
  EXPECT_EQ(first.values, second.values);
}

// Interpolated samples lie in cells ruled surface-free: their sign is the
// field's, and evaluated samples hold the field's value.
TEST(Mise, EverySampleHasTheFieldsSign) {
  MiseOptions options;
  options.base_resolution = 8;
  options.num_upsampling_steps = 3;
  int64_t count = 0;
  const MiseResult sampled =
      SampleGridMise(kCube, options, Batched(ThinTorusSdf, &count));
  const IsoSurfaceGrid& grid = sampled.grid;
  int64_t exact = 0;
  for (int k = 0; k < grid.resolution.z(); ++k) {
    for (int j = 0; j < grid.resolution.y(); ++j) {
      for (int i = 0; i < grid.resolution.x(); ++i) {
        const double truth = ThinTorusSdf(grid.SamplePosition(i, j, k));
        const double value =
            sampled.values[i + grid.resolution.x() *
                                   (j + grid.resolution.y() *
                                            static_cast<int64_t>(k))];
        ASSERT_EQ(value < 0.0, truth < 0.0) << i << " " << j << " " << k;
        exact += value == truth;
      }
    }
  }
  EXPECT_GE(exact, count);  // Evaluated samples (and a few coincidences).
}

TEST(Mise, ThinTorusIsKeptAndEqualsDense) {
  MiseOptions options;
  options.base_resolution = 16;  // Coarse cells 0.125 m; tube 0.03 m thick.
  options.num_upsampling_steps = 3;
  const Comparison c = Compare(ThinTorusSdf, kCube, options);
  ASSERT_GT(c.dense.num_vertices(), 4000);
  ExpectSameMesh(c.dense, c.mise);
  // Measured 41,983 (2.0%).
  EXPECT_LT(c.mise_evaluations, c.dense_evaluations / 25);

  // Sign changes alone (Occupancy Networks' criterion) miss most of the tube.
  MiseOptions sign_only = options;
  sign_only.band_factor = 0.0;
  int64_t count = 0;
  const TriangleMesh lossy =
      ExtractIsoSurfaceMise(kCube, sign_only, Batched(ThinTorusSdf, &count));
  printf("sign changes only: %d vertices\n", lossy.num_vertices());
  EXPECT_LT(lossy.num_vertices(), c.dense.num_vertices() / 2);
}

TEST(Mise, ThinCapsuleIsKeptAndEqualsDense) {
  MiseOptions options;
  options.base_resolution = 16;
  options.num_upsampling_steps = 3;
  const Comparison c = Compare(ThinCapsuleSdf, kCube, options);
  ASSERT_GT(c.dense.num_vertices(), 1000);
  ExpectSameMesh(c.dense, c.mise);
  // Measured 21,252 (1.0%).
  EXPECT_LT(c.mise_evaluations, c.dense_evaluations / 50);
}

// A field negative on the grid boundary: ExtractIsoSurface closes the mesh
// there, and MISE refines the boundary cells it cuts.
TEST(Mise, SurfaceClosedAtTheGridBoundaryEqualsDense) {
  MiseOptions options;
  options.base_resolution = 8;
  options.num_upsampling_steps = 3;
  const PointField big_sphere = [](const Eigen::Vector3d& x) {
    return x.norm() - 1.2;
  };
  const Comparison c = Compare(big_sphere, kCube, options);
  ASSERT_GT(c.dense.num_vertices(), 1000);
  ExpectSameMesh(c.dense, c.mise);
}

TEST(Mise, NoUpsamplingIsTheDenseGrid) {
  MiseOptions options;
  options.base_resolution = 20;
  options.num_upsampling_steps = 0;
  const Comparison c = Compare(SphereSdf, kCube, options);
  EXPECT_EQ(c.mise_evaluations, c.dense_evaluations);
  ExpectSameMesh(c.dense, c.mise);
}

TEST(MiseOptionsFromFlagValues, AcceptsTheToolRangeAndNamesTheBadFlag) {
  const MiseOptions options = MiseOptionsFromFlagValues(16, 3);
  EXPECT_EQ(options.base_resolution, 16);
  EXPECT_EQ(options.num_upsampling_steps, 3);
  EXPECT_EQ(options.band_factor, MiseOptions().band_factor);
  EXPECT_EQ(MiseOptionsFromFlagValues(1024, 0).base_resolution, 1024);
  EXPECT_EQ(MiseOptionsFromFlagValues(4, 6).num_upsampling_steps, 6);
  EXPECT_EQ(InputErrorMessage([] { MiseOptionsFromFlagValues(3, 2); }),
            "--mise_base_resolution must be in 4..1024, got 3");
  EXPECT_EQ(InputErrorMessage([] { MiseOptionsFromFlagValues(32, -1); }),
            "--mise_upsampling_steps must be in 0..6, got -1");
  EXPECT_EQ(InputErrorMessage([] { MiseOptionsFromFlagValues(32, 7); }),
            "--mise_upsampling_steps must be in 0..6, got 7");
  EXPECT_NE(InputErrorMessage([] {
              MiseOptionsFromFlagValues(32, 6);
            }).find("the final cells) must be at most 1024, got 32 x 2^6"),
            std::string::npos);
}

}  // namespace
}  // namespace pina
