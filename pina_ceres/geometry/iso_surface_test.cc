// Tests of marching-tetrahedra iso-surface extraction and the mesh clean-up
// helpers.
#include "pina_ceres/geometry/iso_surface.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <map>
#include <utility>

namespace pina {
namespace {

// Checks that every undirected edge is used exactly twice, once in each
// direction (closed, edge-manifold, consistently oriented), and returns V - E +
// F.
int CheckClosedManifoldAndEuler(const TriangleMesh& mesh) {
  std::map<std::pair<int, int>, int> directed;
  for (const Eigen::Vector3i& face : mesh.faces) {
    EXPECT_NE(face[0], face[1]);
    EXPECT_NE(face[1], face[2]);
    EXPECT_NE(face[0], face[2]);
    for (int c = 0; c < 3; ++c) ++directed[{face[c], face[(c + 1) % 3]}];
  }
  int num_bad = 0;
  for (const auto& [edge, count] : directed) {
    const auto reverse = directed.find({edge.second, edge.first});
    if (count != 1 || reverse == directed.end() || reverse->second != 1)
      ++num_bad;
  }
  EXPECT_EQ(num_bad, 0);
  // Vertex manifoldness: the faces around each vertex form one fan (one cycle
  // of edges).
  std::vector<std::map<int, int>> next_around(mesh.num_vertices());
  for (const Eigen::Vector3i& face : mesh.faces) {
    for (int c = 0; c < 3; ++c)
      next_around[face[c]][face[(c + 1) % 3]] = face[(c + 2) % 3];
  }
  int num_non_manifold_vertices = 0;
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    const auto& ring = next_around[v];
    if (ring.empty()) continue;
    int start = ring.begin()->first, current = start, steps = 0;
    do {
      const auto it = ring.find(current);
      if (it == ring.end()) break;
      current = it->second;
      ++steps;
    } while (current != start && steps <= static_cast<int>(ring.size()));
    if (current != start || steps != static_cast<int>(ring.size()))
      ++num_non_manifold_vertices;
  }
  EXPECT_EQ(num_non_manifold_vertices, 0);
  const int num_edges = static_cast<int>(directed.size()) / 2;
  return mesh.num_vertices() - num_edges + mesh.num_faces();
}

// Enclosed volume by the divergence theorem (positive for outward-facing
// triangles).
double EnclosedVolume(const TriangleMesh& mesh) {
  double volume = 0.0;
  for (const Eigen::Vector3i& f : mesh.faces) {
    volume += mesh.vertices[f[0]].dot(
                  mesh.vertices[f[1]].cross(mesh.vertices[f[2]])) /
              6.0;
  }
  return volume;
}

IsoSurfaceGrid CubeGrid(double half_extent, double voxel_size) {
  IsoSurfaceGrid grid;
  const int n = static_cast<int>(std::ceil(2.0 * half_extent / voxel_size)) + 1;
  grid.resolution = Eigen::Vector3i::Constant(n);
  grid.voxel_size = voxel_size;
  grid.min_corner = Eigen::Vector3d::Constant(-half_extent);
  return grid;
}

TEST(IsoSurface, SphereIsClosedManifoldAccurateAndOutward) {
  const double radius = 0.5;
  const Eigen::Vector3d center(0.013, -0.021, 0.007);  // Off-lattice.
  for (const double voxel_size : {0.05, 0.02}) {
    const IsoSurfaceGrid grid = CubeGrid(0.7, voxel_size);
    const TriangleMesh mesh = ExtractIsoSurface(
        [&](const Eigen::Vector3d& p) { return (p - center).norm() - radius; },
        grid);
    ASSERT_GT(mesh.num_faces(), 100);
    EXPECT_EQ(CheckClosedManifoldAndEuler(mesh), 2) << "voxel " << voxel_size;
    double max_error = 0.0;
    for (const Eigen::Vector3d& v : mesh.vertices) {
      max_error = std::max(max_error, std::abs((v - center).norm() - radius));
    }
    // Vertices interpolate an exact distance linearly along lattice edges: the
    // error is second order in the voxel size.
    EXPECT_LT(max_error, 0.4 * voxel_size * voxel_size / radius + 1e-9)
        << voxel_size;
    const double exact_volume = 4.0 / 3.0 * M_PI * radius * radius * radius;
    const double volume = EnclosedVolume(mesh);
    EXPECT_GT(volume, 0.0);  // Outward orientation.
    EXPECT_NEAR(volume / exact_volume, 1.0, 0.02) << voxel_size;
  }
}

TEST(IsoSurface, FaceNormalsPointAwayFromCenter) {
  const IsoSurfaceGrid grid = CubeGrid(1.0, 0.08);
  const TriangleMesh mesh = ExtractIsoSurface(
      [](const Eigen::Vector3d& p) { return p.norm() - 0.6; }, grid);
  int num_inward = 0;
  for (const Eigen::Vector3i& f : mesh.faces) {
    const Eigen::Vector3d normal =
        (mesh.vertices[f[1]] - mesh.vertices[f[0]])
            .cross(mesh.vertices[f[2]] - mesh.vertices[f[0]]);
    const Eigen::Vector3d centroid =
        (mesh.vertices[f[0]] + mesh.vertices[f[1]] + mesh.vertices[f[2]]) / 3.0;
    num_inward += normal.dot(centroid) <= 0.0;
  }
  EXPECT_EQ(num_inward, 0);
}

TEST(IsoSurface, GridValuesTorusHasGenusOne) {
  // Float grid values of a torus (Euler characteristic 0), x-fastest layout.
  IsoSurfaceGrid grid;
  grid.voxel_size = 0.05;
  grid.resolution = Eigen::Vector3i(41, 41, 17);
  grid.min_corner = Eigen::Vector3d(-1.0, -1.0, -0.4);
  std::vector<float> values(grid.num_samples());
  for (int k = 0; k < grid.resolution.z(); ++k) {
    for (int j = 0; j < grid.resolution.y(); ++j) {
      for (int i = 0; i < grid.resolution.x(); ++i) {
        const Eigen::Vector3d p = grid.SamplePosition(i, j, k);
        const double ring = std::hypot(p.x(), p.y()) - 0.6;
        values[i + grid.resolution.x() * (j + grid.resolution.y() * k)] =
            static_cast<float>(std::hypot(ring, p.z()) - 0.25);
      }
    }
  }
  const TriangleMesh mesh = ExtractIsoSurface(values, grid);
  EXPECT_EQ(CheckClosedManifoldAndEuler(mesh), 0);
  const double exact_volume = 2.0 * M_PI * M_PI * 0.6 * 0.25 * 0.25;
  EXPECT_NEAR(EnclosedVolume(mesh) / exact_volume, 1.0, 0.03);
}

TEST(IsoSurface, ExactZerosAndBoundaryContactStayClosed) {
  // A box whose faces lie exactly on lattice planes (many exact zeros), and
  // that sticks out of the grid on +x (the boundary samples are treated as
  // outside).
  IsoSurfaceGrid grid;
  grid.voxel_size = 0.1;
  grid.resolution = Eigen::Vector3i(11, 11, 11);
  grid.min_corner = Eigen::Vector3d::Constant(-0.5);
  const TriangleMesh mesh = ExtractIsoSurface(
      [](const Eigen::Vector3d& p) {
        const Eigen::Vector3d q = p.cwiseAbs() - Eigen::Vector3d(1.0, 0.3, 0.3);
        return std::round(q.maxCoeff() * 1e6) / 1e6;  // Exactly 0 on the faces.
      },
      grid);
  ASSERT_GT(mesh.num_faces(), 0);
  EXPECT_EQ(CheckClosedManifoldAndEuler(mesh), 2);
  EXPECT_GT(EnclosedVolume(mesh), 0.0);
}

TEST(IsoSurface, EmptyAndFullFieldsGiveEmptyMeshes) {
  const IsoSurfaceGrid grid = CubeGrid(1.0, 0.25);
  EXPECT_EQ(ExtractIsoSurface([](const Eigen::Vector3d&) { return 1.0; }, grid)
                .num_faces(),
            0);
  // All inside: the boundary layer is forced outside, so one closed surface
  // just inside the boundary appears.
  const TriangleMesh full =
      ExtractIsoSurface([](const Eigen::Vector3d&) { return -1.0; }, grid);
  EXPECT_EQ(CheckClosedManifoldAndEuler(full), 2);
}

TEST(IsoSurface, KeepLargestComponentAndTaubin) {
  const IsoSurfaceGrid grid = CubeGrid(1.0, 0.05);
  TriangleMesh mesh = ExtractIsoSurface(
      [](const Eigen::Vector3d& p) {
        const double big = (p - Eigen::Vector3d(-0.3, 0, 0)).norm() - 0.5;
        const double small = (p - Eigen::Vector3d(0.6, 0, 0)).norm() - 0.2;
        return std::min(big, small);
      },
      grid);
  const int before = mesh.num_vertices();
  EXPECT_EQ(KeepLargestComponent(&mesh), 2);
  EXPECT_LT(mesh.num_vertices(), before);
  EXPECT_EQ(CheckClosedManifoldAndEuler(mesh), 2);
  for (const Eigen::Vector3d& v : mesh.vertices) EXPECT_LT(v.x(), 0.25);
  EXPECT_EQ(KeepLargestComponent(&mesh), 1);

  // Taubin smoothing keeps the volume (little shrinkage) and makes the radius
  // more uniform.
  auto radius_spread = [](const TriangleMesh& m) {
    double lo = 1e9, hi = -1e9;
    for (const Eigen::Vector3d& v : m.vertices) {
      const double r = (v - Eigen::Vector3d(-0.3, 0, 0)).norm();
      lo = std::min(lo, r);
      hi = std::max(hi, r);
    }
    return hi - lo;
  };
  // Radial noise of +-1 cm (deterministic pattern) that smoothing must remove.
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    const Eigen::Vector3d radial =
        (mesh.vertices[v] - Eigen::Vector3d(-0.3, 0, 0)).normalized();
    mesh.vertices[v] += 0.01 * std::sin(12.9898 * v) * radial;
  }
  const double volume = EnclosedVolume(mesh);
  const double spread = radius_spread(mesh);
  TaubinSmooth(10, &mesh);
  EXPECT_NEAR(EnclosedVolume(mesh) / volume, 1.0, 0.02);
  EXPECT_LT(radius_spread(mesh), spread);
  EXPECT_EQ(CheckClosedManifoldAndEuler(mesh), 2);
}

}  // namespace
}  // namespace pina
