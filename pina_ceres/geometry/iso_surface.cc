// Marching tetrahedra on the Kuhn split of each grid cube, plus mesh clean-up
// helpers.
#include "pina_ceres/geometry/iso_surface.h"

#include <glog/logging.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>

#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

// Cube corner c (0..7) has offset (c & 1, (c >> 1) & 1, (c >> 2) & 1).
Eigen::Vector3i CornerOffset(int corner) {
  return Eigen::Vector3i(corner & 1, (corner >> 1) & 1, (corner >> 2) & 1);
}

// The 6 Kuhn tetrahedra: for each permutation (a, b, c) of the axes, the chain
// 0 -> e_a -> e_a + e_b -> (1, 1, 1). Every edge joins corners c0 <= c1
// componentwise, so it is identified by its lower corner and a direction in {0,
// 1}^3 \ {0}.
struct KuhnTetrahedra {
  std::array<std::array<int, 4>, 6> corners;
  KuhnTetrahedra() {
    std::array<int, 3> axes = {0, 1, 2};
    int t = 0;
    do {
      const int c1 = 1 << axes[0];
      const int c2 = c1 | (1 << axes[1]);
      corners[t++] = {0, c1, c2, 7};
    } while (std::next_permutation(axes.begin(), axes.end()));
  }
};

int Determinant(const Eigen::Vector3i& a,
                const Eigen::Vector3i& b,
                const Eigen::Vector3i& c) {
  return a.dot(b.cross(c));
}

// Tiny positive value that replaces exact zeros and caps boundary samples.
constexpr double kNudge = 1e-12;

template <typename T>
TriangleMesh ExtractImpl(const std::vector<T>& values,
                         const IsoSurfaceGrid& grid) {
  const int nx = grid.resolution.x();
  const int ny = grid.resolution.y();
  const int nz = grid.resolution.z();
  CHECK_GE(nx, 2);
  CHECK_GE(ny, 2);
  CHECK_GE(nz, 2);
  CHECK_GT(grid.voxel_size, 0.0);
  CHECK_EQ(static_cast<int64_t>(values.size()), grid.num_samples());

  auto value = [&](int i, int j, int k) {
    double v =
        static_cast<double>(values[i + static_cast<int64_t>(nx) *
                                           (j + static_cast<int64_t>(ny) * k)]);
    if (!std::isfinite(v)) v = 1.0;  // Unknown is outside.
    if (i == 0 || j == 0 || k == 0 || i == nx - 1 || j == ny - 1 ||
        k == nz - 1) {
      v = std::max(v, kNudge);
    } else if (v == 0.0) {
      v = kNudge;
    }
    return v;
  };

  static const KuhnTetrahedra kTets;
  std::array<Eigen::Vector3i, 8> offsets;
  for (int c = 0; c < 8; ++c) offsets[c] = CornerOffset(c);

  TriangleMesh mesh;
  // Vertex ids of crossed edges whose lower sample lies in the slab's lower (z
  // = k) or upper (z = k + 1) layer; 7 directions per sample. Rolling the two
  // layers keeps memory at O(nx * ny) for any grid depth.
  const int64_t layer_size = static_cast<int64_t>(nx) * ny * 7;
  std::vector<int> lower_layer(layer_size, -1);
  std::vector<int> upper_layer(layer_size, -1);
  std::vector<double> lower_values(static_cast<size_t>(nx) * ny);
  std::vector<double> upper_values(static_cast<size_t>(nx) * ny);
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) lower_values[i + nx * j] = value(i, j, 0);
  }

  for (int k = 0; k + 1 < nz; ++k) {
    for (int j = 0; j < ny; ++j) {
      for (int i = 0; i < nx; ++i)
        upper_values[i + nx * j] = value(i, j, k + 1);
    }
    auto sample_value = [&](int i, int j, int dz) {
      return dz == 0 ? lower_values[i + nx * j] : upper_values[i + nx * j];
    };
    // Vertex on the edge from cube corner c0 to c1 (c0 <= c1) of cube (i, j,
    // k).
    auto edge_vertex = [&](int i,
                           int j,
                           int c0,
                           int c1,
                           const std::array<double, 8>& f) {
      const Eigen::Vector3i& base = offsets[c0];
      const int direction =
          (c1 - c0) - 1;  // Bits of c1 - c0 are the direction, 1..7.
      const int bi = i + base.x();
      const int bj = j + base.y();
      std::vector<int>& layer = base.z() == 0 ? lower_layer : upper_layer;
      int& id =
          layer[(static_cast<int64_t>(bi) + static_cast<int64_t>(nx) * bj) * 7 +
                direction];
      if (id < 0) {
        const double t = f[c0] / (f[c0] - f[c1]);
        const Eigen::Vector3d p0(bi, bj, k + base.z());
        const Eigen::Vector3d step = (offsets[c1] - offsets[c0]).cast<double>();
        id = static_cast<int>(mesh.vertices.size());
        mesh.vertices.push_back(grid.min_corner +
                                grid.voxel_size * (p0 + t * step));
      }
      return id;
    };

    for (int j = 0; j + 1 < ny; ++j) {
      for (int i = 0; i + 1 < nx; ++i) {
        std::array<double, 8> f;
        int num_inside = 0;
        for (int c = 0; c < 8; ++c) {
          f[c] = sample_value(
              i + offsets[c].x(), j + offsets[c].y(), offsets[c].z());
          num_inside += f[c] < 0.0;
        }
        if (num_inside == 0 || num_inside == 8) continue;

        for (const auto& tet : kTets.corners) {
          std::array<int, 4> inside, outside;
          int n_in = 0, n_out = 0;
          for (int c : tet) {
            if (f[c] < 0.0) {
              inside[n_in++] = c;
            } else {
              outside[n_out++] = c;
            }
          }
          if (n_in == 0 || n_in == 4) continue;
          // Corners along each tetrahedron are increasing, so (min, max) is the
          // edge order.
          auto vertex = [&](int a, int b) {
            return edge_vertex(i, j, std::min(a, b), std::max(a, b), f);
          };
          auto det = [&](int o, int a, int b, int c) {
            return Determinant(offsets[a] - offsets[o],
                               offsets[b] - offsets[o],
                               offsets[c] - offsets[o]);
          };
          if (n_in == 1 || n_in == 3) {
            // One corner `s` separated from the other three (a, b, c). The
            // triangle on edges (sa, sb, sc) faces away from s when det(a - s,
            // b - s, c - s) > 0.
            const int s = n_in == 1 ? inside[0] : outside[0];
            const std::array<int, 4>& others = n_in == 1 ? outside : inside;
            int a = others[0], b = others[1], c = others[2];
            const bool away_from_s = det(s, a, b, c) > 0;
            // Outward = away from the inside corner(s).
            if (away_from_s != (n_in == 1)) std::swap(b, c);
            mesh.faces.emplace_back(vertex(s, a), vertex(s, b), vertex(s, c));
          } else {
            // Inside (p, q), outside (r, s): the quad (pr, ps, qs, qr) faces
            // from {p, q} to {r, s} when det(q - p, r - p, s - p) > 0.
            const int p = inside[0], q = inside[1];
            int r = outside[0], s = outside[1];
            if (det(p, q, r, s) < 0) std::swap(r, s);
            const int pr = vertex(p, r), ps = vertex(p, s), qs = vertex(q, s),
                      qr = vertex(q, r);
            // Split along the shorter diagonal for better shaped triangles.
            const double d1 =
                (mesh.vertices[pr] - mesh.vertices[qs]).squaredNorm();
            const double d2 =
                (mesh.vertices[ps] - mesh.vertices[qr]).squaredNorm();
            if (d1 <= d2) {
              mesh.faces.emplace_back(pr, ps, qs);
              mesh.faces.emplace_back(pr, qs, qr);
            } else {
              mesh.faces.emplace_back(pr, ps, qr);
              mesh.faces.emplace_back(ps, qs, qr);
            }
          }
        }
      }
    }
    std::swap(lower_layer, upper_layer);
    std::fill(upper_layer.begin(), upper_layer.end(), -1);
    std::swap(lower_values, upper_values);
  }
  return mesh;
}

}  // namespace

TriangleMesh ExtractIsoSurface(const std::vector<double>& values,
                               const IsoSurfaceGrid& grid) {
  return ExtractImpl(values, grid);
}

TriangleMesh ExtractIsoSurface(const std::vector<float>& values,
                               const IsoSurfaceGrid& grid) {
  return ExtractImpl(values, grid);
}

std::vector<double> SampleGrid(
    const std::function<double(const Eigen::Vector3d&)>& field,
    const IsoSurfaceGrid& grid) {
  const int nx = grid.resolution.x();
  const int ny = grid.resolution.y();
  const int nz = grid.resolution.z();
  std::vector<double> values(grid.num_samples());
  // One task per (j, k) row keeps the scheduling overhead negligible.
  ParallelFor(0, static_cast<int64_t>(ny) * nz, [&](int64_t row) {
    const int j = static_cast<int>(row % ny);
    const int k = static_cast<int>(row / ny);
    double* out = values.data() + row * nx;
    for (int i = 0; i < nx; ++i) out[i] = field(grid.SamplePosition(i, j, k));
  });
  return values;
}

TriangleMesh ExtractIsoSurface(
    const std::function<double(const Eigen::Vector3d&)>& field,
    const IsoSurfaceGrid& grid) {
  return ExtractImpl(SampleGrid(field, grid), grid);
}

int KeepLargestComponent(TriangleMesh* mesh) {
  const int num_vertices = mesh->num_vertices();
  std::vector<int> root(num_vertices);
  std::iota(root.begin(), root.end(), 0);
  auto find = [&](int v) {
    while (root[v] != v) v = root[v] = root[root[v]];
    return v;
  };
  for (const Eigen::Vector3i& face : mesh->faces) {
    for (int c = 1; c < 3; ++c) {
      const int a = find(face[0]), b = find(face[c]);
      if (a != b) root[std::max(a, b)] = std::min(a, b);
    }
  }
  std::vector<int> faces_per_root(num_vertices, 0);
  for (const Eigen::Vector3i& face : mesh->faces)
    ++faces_per_root[find(face[0])];
  int num_components = 0;
  for (int v = 0; v < num_vertices; ++v)
    num_components += faces_per_root[v] > 0;
  if (num_components <= 1) return num_components;
  const int largest = static_cast<int>(
      std::max_element(faces_per_root.begin(), faces_per_root.end()) -
      faces_per_root.begin());

  std::vector<int> new_index(num_vertices, -1);
  TriangleMesh kept;
  for (const Eigen::Vector3i& face : mesh->faces) {
    if (find(face[0]) != largest) continue;
    Eigen::Vector3i new_face;
    for (int c = 0; c < 3; ++c) {
      int& index = new_index[face[c]];
      if (index < 0) {
        index = kept.num_vertices();
        kept.vertices.push_back(mesh->vertices[face[c]]);
      }
      new_face[c] = index;
    }
    kept.faces.push_back(new_face);
  }
  *mesh = std::move(kept);
  return num_components;
}

std::vector<std::vector<int>> VertexNeighbours(const TriangleMesh& mesh) {
  std::vector<std::vector<int>> neighbours(mesh.num_vertices());
  for (const Eigen::Vector3i& face : mesh.faces) {
    for (int c = 0; c < 3; ++c) {
      neighbours[face[c]].push_back(face[(c + 1) % 3]);
      neighbours[face[c]].push_back(face[(c + 2) % 3]);
    }
  }
  for (std::vector<int>& list : neighbours) {
    std::sort(list.begin(), list.end());
    list.erase(std::unique(list.begin(), list.end()), list.end());
  }
  return neighbours;
}

void TaubinSmooth(int iterations,
                  TriangleMesh* mesh,
                  double lambda,
                  double mu) {
  const std::vector<std::vector<int>> neighbours = VertexNeighbours(*mesh);
  const int num_vertices = mesh->num_vertices();
  std::vector<Eigen::Vector3d> next(num_vertices);
  auto step = [&](double factor) {
    ParallelFor(0, num_vertices, [&](int64_t v) {
      const std::vector<int>& list = neighbours[v];
      if (list.empty()) {
        next[v] = mesh->vertices[v];
        return;
      }
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      for (int n : list) mean += mesh->vertices[n];
      mean /= static_cast<double>(list.size());
      next[v] = mesh->vertices[v] + factor * (mean - mesh->vertices[v]);
    });
    mesh->vertices.swap(next);
  };
  for (int it = 0; it < iterations; ++it) {
    step(lambda);
    step(mu);
  }
  if (!mesh->vertex_normals.empty()) mesh->vertex_normals.clear();
}

}  // namespace pina
