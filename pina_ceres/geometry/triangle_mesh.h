// TriangleMesh: the one mesh type of pina_ceres (body template, proxy meshes,
// extracted avatars, ground truth), its per-face geometry and closed test
// shapes. Files: mesh_io.h (PLY and OBJ).
#ifndef PINA_CERES_GEOMETRY_TRIANGLE_MESH_H_
#define PINA_CERES_GEOMETRY_TRIANGLE_MESH_H_

#include <Eigen/Core>
#include <string>
#include <vector>

namespace pina {

struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3i> faces;  // Counter-clockwise seen from outside.
  // Optional per-vertex data: empty, or one entry per vertex.
  std::vector<Eigen::Vector3d> vertex_normals;
  std::vector<Eigen::Vector3f> vertex_colors;  // In [0, 1].

  int num_vertices() const { return static_cast<int>(vertices.size()); }
  int num_faces() const { return static_cast<int>(faces.size()); }

  // Area-weighted vertex normals from the faces (fills vertex_normals).
  void ComputeVertexNormals();
  // Unit face normal and area of face f.
  Eigen::Vector3d FaceNormal(int f) const;
  double FaceArea(int f) const;
  double SurfaceArea() const;
  void BoundingBox(Eigen::Vector3d* min_corner,
                   Eigen::Vector3d* max_corner) const;
};

// Closed test and proxy shapes, counter-clockwise from outside.
// Icosahedron subdivided `subdivisions` times (10 * 4^s + 2 vertices), vertices
// on the sphere of `radius` around `center`.
TriangleMesh MakeIcosphere(const Eigen::Vector3d& center,
                           double radius,
                           int subdivisions);
// Axis-aligned box with 8 vertices and 12 triangles.
TriangleMesh MakeBoxMesh(const Eigen::Vector3d& min_corner,
                         const Eigen::Vector3d& max_corner);

}  // namespace pina

// Transitional: ReadMesh, WriteMesh and the point-cloud files were declared
// here; files that use them include mesh_io.h. Remove once pina_ceres/init,
// pina_ceres/synth, tools/pina_init.cc, tools/pina_fit.cc and
// tests/init_tool_test.cc do.
#include "pina_ceres/geometry/mesh_io.h"  // IWYU pragma: export

#endif  // PINA_CERES_GEOMETRY_TRIANGLE_MESH_H_
