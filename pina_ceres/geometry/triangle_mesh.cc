// TriangleMesh's per-face geometry and the closed test shapes (the file
// formats are in mesh_io.cc).
#include "pina_ceres/geometry/triangle_mesh.h"

#include <glog/logging.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

namespace pina {

void TriangleMesh::ComputeVertexNormals() {
  vertex_normals.assign(vertices.size(), Eigen::Vector3d::Zero());
  for (const Eigen::Vector3i& face : faces) {
    const Eigen::Vector3d& a = vertices[face[0]];
    // The cross product's length is twice the area: area weighting for free.
    const Eigen::Vector3d n =
        (vertices[face[1]] - a).cross(vertices[face[2]] - a);
    for (int k = 0; k < 3; ++k) vertex_normals[face[k]] += n;
  }
  for (Eigen::Vector3d& n : vertex_normals) {
    const double norm = n.norm();
    if (norm > 0) n /= norm;
  }
}

Eigen::Vector3d TriangleMesh::FaceNormal(int f) const {
  const Eigen::Vector3i& face = faces[f];
  const Eigen::Vector3d& a = vertices[face[0]];
  const Eigen::Vector3d n =
      (vertices[face[1]] - a).cross(vertices[face[2]] - a);
  const double norm = n.norm();
  return norm > 0 ? Eigen::Vector3d(n / norm) : Eigen::Vector3d::Zero();
}

double TriangleMesh::FaceArea(int f) const {
  const Eigen::Vector3i& face = faces[f];
  const Eigen::Vector3d& a = vertices[face[0]];
  return 0.5 * (vertices[face[1]] - a).cross(vertices[face[2]] - a).norm();
}

double TriangleMesh::SurfaceArea() const {
  double area = 0;
  for (int f = 0; f < num_faces(); ++f) area += FaceArea(f);
  return area;
}

void TriangleMesh::BoundingBox(Eigen::Vector3d* min_corner,
                               Eigen::Vector3d* max_corner) const {
  CHECK(min_corner != nullptr && max_corner != nullptr);
  if (vertices.empty()) {
    min_corner->setZero();
    max_corner->setZero();
    return;
  }
  *min_corner = vertices[0];
  *max_corner = vertices[0];
  for (const Eigen::Vector3d& v : vertices) {
    *min_corner = min_corner->cwiseMin(v);
    *max_corner = max_corner->cwiseMax(v);
  }
}

TriangleMesh MakeIcosphere(const Eigen::Vector3d& center,
                           double radius,
                           int subdivisions) {
  CHECK_GE(subdivisions, 0);
  CHECK_GT(radius, 0);
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector3d> unit = {{-1, t, 0},
                                       {1, t, 0},
                                       {-1, -t, 0},
                                       {1, -t, 0},
                                       {0, -1, t},
                                       {0, 1, t},
                                       {0, -1, -t},
                                       {0, 1, -t},
                                       {t, 0, -1},
                                       {t, 0, 1},
                                       {-t, 0, -1},
                                       {-t, 0, 1}};
  for (Eigen::Vector3d& v : unit) v.normalize();
  std::vector<Eigen::Vector3i> faces = {
      {0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
      {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
      {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
      {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (int s = 0; s < subdivisions; ++s) {
    // Each edge gets one midpoint, shared by its two faces (keyed by the vertex
    // pair).
    std::vector<std::pair<uint64_t, int>> midpoints;
    midpoints.reserve(faces.size() * 3);
    std::vector<Eigen::Vector3i> edge_keys;
    auto key = [](int a, int b) {
      return (static_cast<uint64_t>(std::min(a, b)) << 32) |
             static_cast<uint32_t>(std::max(a, b));
    };
    for (const Eigen::Vector3i& f : faces) {
      for (int k = 0; k < 3; ++k)
        midpoints.emplace_back(key(f[k], f[(k + 1) % 3]), 0);
    }
    std::sort(midpoints.begin(), midpoints.end());
    midpoints.erase(std::unique(midpoints.begin(),
                                midpoints.end(),
                                [](const auto& x, const auto& y) {
                                  return x.first == y.first;
                                }),
                    midpoints.end());
    for (auto& [edge, index] : midpoints) {
      index = static_cast<int>(unit.size());
      const int a = static_cast<int>(edge >> 32);
      const int b = static_cast<int>(edge & 0xffffffffu);
      unit.push_back((unit[a] + unit[b]).normalized());
    }
    auto midpoint = [&](int a, int b) {
      const uint64_t k = key(a, b);
      return std::lower_bound(
                 midpoints.begin(),
                 midpoints.end(),
                 std::make_pair(k, std::numeric_limits<int>::min()))
          ->second;
    };
    std::vector<Eigen::Vector3i> refined;
    refined.reserve(faces.size() * 4);
    for (const Eigen::Vector3i& f : faces) {
      const int ab = midpoint(f[0], f[1]);
      const int bc = midpoint(f[1], f[2]);
      const int ca = midpoint(f[2], f[0]);
      refined.emplace_back(f[0], ab, ca);
      refined.emplace_back(f[1], bc, ab);
      refined.emplace_back(f[2], ca, bc);
      refined.emplace_back(ab, bc, ca);
    }
    faces = std::move(refined);
  }
  TriangleMesh mesh;
  mesh.vertices.reserve(unit.size());
  for (const Eigen::Vector3d& v : unit)
    mesh.vertices.push_back(center + radius * v);
  mesh.faces = std::move(faces);
  return mesh;
}

TriangleMesh MakeBoxMesh(const Eigen::Vector3d& min_corner,
                         const Eigen::Vector3d& max_corner) {
  CHECK((max_corner.array() > min_corner.array()).all());
  TriangleMesh mesh;
  // Vertex i has coordinate k at the max corner when bit k of i is set.
  for (int i = 0; i < 8; ++i) {
    mesh.vertices.emplace_back((i & 1) ? max_corner.x() : min_corner.x(),
                               (i & 2) ? max_corner.y() : min_corner.y(),
                               (i & 4) ? max_corner.z() : min_corner.z());
  }
  mesh.faces = {{0, 2, 3},
                {0, 3, 1},  // z = min (normal -z)
                {4, 5, 7},
                {4, 7, 6},  // z = max (+z)
                {0, 1, 5},
                {0, 5, 4},  // y = min (-y)
                {2, 6, 7},
                {2, 7, 3},  // y = max (+y)
                {0, 4, 6},
                {0, 6, 2},  // x = min (-x)
                {1, 3, 7},
                {1, 7, 5}};  // x = max (+x)
  return mesh;
}

}  // namespace pina
