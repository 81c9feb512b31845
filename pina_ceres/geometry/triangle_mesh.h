// TriangleMesh: the one mesh type of pina_ceres (body template, proxy meshes, extracted
// avatars, ground truth), with PLY (ASCII and binary little-endian) and OBJ input/output.
#ifndef PINA_CERES_GEOMETRY_TRIANGLE_MESH_H_
#define PINA_CERES_GEOMETRY_TRIANGLE_MESH_H_

#include <string>
#include <vector>

#include <Eigen/Core>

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
  void BoundingBox(Eigen::Vector3d* min_corner, Eigen::Vector3d* max_corner) const;
};

// Read/write by extension (.ply or .obj). Reading throws InputError with the file name on
// a missing or malformed file; writing is atomic (temporary file, then rename).
TriangleMesh ReadMesh(const std::string& path);
void WriteMesh(const std::string& path, const TriangleMesh& mesh);

// Point clouds with normals and a per-point scalar (e.g. normal confidence) as PLY.
void WritePointCloudPly(const std::string& path,
                        const std::vector<Eigen::Vector3d>& points,
                        const std::vector<Eigen::Vector3d>& normals,
                        const std::vector<float>& confidence);
// Reads what WritePointCloudPly writes (normals/confidence empty when absent).
void ReadPointCloudPly(const std::string& path,
                       std::vector<Eigen::Vector3d>* points,
                       std::vector<Eigen::Vector3d>* normals,
                       std::vector<float>* confidence);

}  // namespace pina

#endif  // PINA_CERES_GEOMETRY_TRIANGLE_MESH_H_
