// Reading and writing meshes (PLY, OBJ) and point clouds (PLY) for every
// tool: errors name the file, writes are atomic (util/file.h).
#ifndef PINA_CERES_GEOMETRY_MESH_IO_H_
#define PINA_CERES_GEOMETRY_MESH_IO_H_

#include <Eigen/Core>
#include <string>
#include <vector>

#include "pina_ceres/geometry/triangle_mesh.h"

namespace pina {

// Read/write by extension (.ply or .obj). Reading throws InputError with the
// file name on a missing or malformed file; writing is atomic (temporary file,
// then rename).
//
// PLY input: ASCII or binary_little_endian; vertex x y z (any numeric type),
// optional nx ny nz, optional red green blue (uchar 0..255, or float/double in
// [0, 1]); faces as a list property vertex_indices/vertex_index of any integer
// type; polygons are split into triangle fans; other elements and properties
// are skipped. OBJ input: v (optionally with r g b), vn, f with v, v/t, v//n,
// v/t/n forms and negative (relative) indices, polygons fanned; normals are
// kept only when every face corner uses the normal of the same index as its
// vertex (otherwise per-corner normals cannot be stored per vertex and are
// dropped).
//
// WriteMesh writes PLY as binary little-endian with float64 positions and
// normals, so write/read round trips are exact; colours are stored as uchar
// (exact for multiples of 1/255). OBJ is written with 17 significant digits
// (also exact).
TriangleMesh ReadMesh(const std::string& path);
void WriteMesh(const std::string& path, const TriangleMesh& mesh);
// PLY in the chosen encoding (ASCII uses 17 significant digits: exact round
// trips too).
void WritePlyMesh(const std::string& path,
                  const TriangleMesh& mesh,
                  bool binary = true);

// Point clouds with normals and a per-point scalar (e.g. normal confidence) as
// binary PLY (float64 x y z, float64 nx ny nz, float32 confidence). `normals`
// and `confidence` may be empty; otherwise they must have one entry per point.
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

#endif  // PINA_CERES_GEOMETRY_MESH_IO_H_
