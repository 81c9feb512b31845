// PLY and OBJ input/output: exact round trips in every encoding, foreign files
// (other property types, polygons, OBJ face forms), malformed files and
// inconsistent meshes rejected with the file's name, point clouds.
#include "pina_ceres/geometry/mesh_io.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <random>
#include <string>

#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

namespace pina {
namespace {

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream stream(path, std::ios::binary);
  stream << text;
}

// A mesh with irregular doubles, normals and colours that are multiples of
// 1/255.
TriangleMesh MakeRandomMesh(bool with_normals, bool with_colors) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> uniform(-2.0, 2.0);
  TriangleMesh mesh;
  for (int i = 0; i < 50; ++i) {
    mesh.vertices.emplace_back(uniform(rng), uniform(rng), uniform(rng) * 1e-3);
    if (with_normals) {
      mesh.vertex_normals.push_back(
          Eigen::Vector3d(uniform(rng), uniform(rng), uniform(rng))
              .normalized());
    }
    if (with_colors) {
      mesh.vertex_colors.emplace_back(
          static_cast<float>(i % 256) / 255.0f,
          static_cast<float>((3 * i) % 256) / 255.0f,
          1.0f);
    }
  }
  for (int f = 0; f < 80; ++f) {
    mesh.faces.emplace_back(f % 50, (f * 7 + 1) % 50, (f * 13 + 2) % 50);
  }
  return mesh;
}

void ExpectMeshesEqual(const TriangleMesh& a, const TriangleMesh& b) {
  ASSERT_EQ(a.vertices.size(), b.vertices.size());
  ASSERT_EQ(a.faces.size(), b.faces.size());
  ASSERT_EQ(a.vertex_normals.size(), b.vertex_normals.size());
  ASSERT_EQ(a.vertex_colors.size(), b.vertex_colors.size());
  for (size_t i = 0; i < a.vertices.size(); ++i) {
    EXPECT_EQ(a.vertices[i], b.vertices[i]) << i;  // Exact.
  }
  for (size_t i = 0; i < a.vertex_normals.size(); ++i) {
    EXPECT_EQ(a.vertex_normals[i], b.vertex_normals[i]) << i;
  }
  for (size_t i = 0; i < a.vertex_colors.size(); ++i) {
    EXPECT_EQ(a.vertex_colors[i], b.vertex_colors[i]) << i;
  }
  for (size_t f = 0; f < a.faces.size(); ++f)
    EXPECT_EQ(a.faces[f], b.faces[f]) << f;
}

// Expects ReadMesh(path) to throw an InputError whose message names the file.
void ExpectReadError(const std::string& path,
                     const std::string& expected_part = "") {
  try {
    ReadMesh(path);
    ADD_FAILURE() << "no error reading " << path;
  } catch (const InputError& error) {
    const std::string message = error.what();
    EXPECT_NE(message.find(path), std::string::npos) << message;
    EXPECT_NE(message.find(expected_part), std::string::npos) << message;
  }
}

TEST(MeshIo, PlyBinaryRoundTripIsExact) {
  const std::string dir = MakeTestDir();
  for (const bool normals : {false, true}) {
    for (const bool colors : {false, true}) {
      const TriangleMesh mesh = MakeRandomMesh(normals, colors);
      const std::string path = JoinPath(dir, "mesh.ply");
      WriteMesh(path, mesh);
      ExpectMeshesEqual(mesh, ReadMesh(path));
      EXPECT_NE(ReadFileToString(path).find("format binary_little_endian 1.0"),
                std::string::npos);
    }
  }
}

TEST(MeshIo, PlyAsciiRoundTripIsExact) {
  const std::string dir = MakeTestDir();
  const TriangleMesh mesh = MakeRandomMesh(true, true);
  const std::string path = JoinPath(dir, "mesh.ply");
  WritePlyMesh(path, mesh, /*binary=*/false);
  EXPECT_NE(ReadFileToString(path).find("format ascii 1.0"), std::string::npos);
  ExpectMeshesEqual(mesh, ReadMesh(path));
}

TEST(MeshIo, ObjRoundTripIsExact) {
  const std::string dir = MakeTestDir();
  for (const bool normals : {false, true}) {
    for (const bool colors : {false, true}) {
      const TriangleMesh mesh = MakeRandomMesh(normals, colors);
      const std::string path = JoinPath(dir, "mesh.obj");
      WriteMesh(path, mesh);
      ExpectMeshesEqual(mesh, ReadMesh(path));
    }
  }
}

TEST(MeshIo, ReadsForeignAsciiPly) {
  const std::string dir = MakeTestDir();
  const std::string path = JoinPath(dir, "quad.ply");
  // Float positions, uchar colours, an unused property, a quad and a pentagon,
  // an extra element, CRLF line ends in the header.
  WriteText(
      path,
      "ply\r\nformat ascii 1.0\r\ncomment made by hand\r\n"
      "element vertex 5\r\nproperty float x\r\nproperty float y\r\nproperty "
      "float z\r\n"
      "property float intensity\r\n"
      "property uchar red\r\nproperty uchar green\r\nproperty uchar blue\r\n"
      "element face 2\r\nproperty list uchar uint vertex_index\r\n"
      "property int flags\r\n"
      "element camera 1\r\nproperty float fov\r\nend_header\r\n"
      "0 0 0 9 255 0 0\n1 0 0 9 0 255 0\n1 1 0 9 0 0 255\n0 1 0 9 0 0 0\n"
      "0.5 2 0.25 9 51 102 153\n"
      "4 0 1 2 3 7\n5 0 1 2 4 3 8\n60\n");
  const TriangleMesh mesh = ReadMesh(path);
  ASSERT_EQ(mesh.num_vertices(), 5);
  EXPECT_EQ(mesh.vertices[4], Eigen::Vector3d(0.5, 2, 0.25));
  ASSERT_EQ(mesh.num_faces(), 2 + 3);
  EXPECT_EQ(mesh.faces[0], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(mesh.faces[1], Eigen::Vector3i(0, 2, 3));
  EXPECT_EQ(mesh.faces[2], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(mesh.faces[3], Eigen::Vector3i(0, 2, 4));
  EXPECT_EQ(mesh.faces[4], Eigen::Vector3i(0, 4, 3));
  ASSERT_EQ(mesh.vertex_colors.size(), 5u);
  EXPECT_EQ(mesh.vertex_colors[0], Eigen::Vector3f(1, 0, 0));
  EXPECT_NEAR(mesh.vertex_colors[4].x(), 0.2f, 1e-7);
  EXPECT_TRUE(mesh.vertex_normals.empty());
}

TEST(MeshIo, ReadsForeignBinaryPly) {
  const std::string dir = MakeTestDir();
  const std::string path = JoinPath(dir, "float.ply");
  std::string data =
      "ply\nformat binary_little_endian 1.0\nelement vertex 4\n"
      "property float x\nproperty float y\nproperty float z\n"
      "property float nx\nproperty float ny\nproperty float nz\n"
      "element face 1\nproperty list int int vertex_indices\nend_header\n";
  auto append = [&](auto value) {
    char bytes[sizeof(value)];
    std::memcpy(bytes, &value, sizeof(value));
    data.append(bytes, sizeof(value));
  };
  const float corners[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  for (const auto& corner : corners) {
    append(corner[0]);
    append(corner[1]);
    append(0.5f);
    append(0.0f);
    append(0.0f);
    append(1.0f);
  }
  append(int32_t{4});
  for (int32_t i : {0, 1, 2, 3}) append(i);
  WriteText(path, data);
  const TriangleMesh mesh = ReadMesh(path);
  ASSERT_EQ(mesh.num_vertices(), 4);
  ASSERT_EQ(mesh.num_faces(), 2);
  EXPECT_EQ(mesh.vertices[2], Eigen::Vector3d(1, 1, 0.5));
  ASSERT_EQ(mesh.vertex_normals.size(), 4u);
  EXPECT_EQ(mesh.vertex_normals[3], Eigen::Vector3d(0, 0, 1));
  EXPECT_EQ(mesh.faces[1], Eigen::Vector3i(0, 2, 3));

  // The same file cut anywhere in the body is reported as truncated.
  const size_t header_size = data.find("end_header\n") + 11;
  for (size_t cut : {header_size, header_size + 10, data.size() - 1}) {
    WriteText(path, data.substr(0, cut));
    ExpectReadError(path, "truncated");
  }
}

TEST(MeshIo, ReadsObjFaceForms) {
  const std::string dir = MakeTestDir();
  const std::string path = JoinPath(dir, "forms.obj");
  WriteText(path,
            "# comment\nmtllib x.mtl\no thing\n"
            "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
            "vt 0 0\nvn 0 0 1\n"
            "f 1 2 3\n"
            "f 1/1 3/1 4/1\n"
            "f -4//1 -3//1 -2//1 -1//1  # a quad with relative indices\n"
            "s off\nf 1/1/1 2/1/1 3/1/1\n");
  const TriangleMesh mesh = ReadMesh(path);
  ASSERT_EQ(mesh.num_vertices(), 4);
  ASSERT_EQ(mesh.num_faces(), 1 + 1 + 2 + 1);
  EXPECT_EQ(mesh.faces[1], Eigen::Vector3i(0, 2, 3));
  EXPECT_EQ(mesh.faces[2], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(mesh.faces[3], Eigen::Vector3i(0, 2, 3));
  // One normal shared by all corners cannot be stored per vertex: dropped.
  EXPECT_TRUE(mesh.vertex_normals.empty());
  EXPECT_TRUE(mesh.vertex_colors.empty());
}

TEST(MeshIo, MalformedFilesThrowInputErrorNamingTheFile) {
  const std::string dir = MakeTestDir();
  ExpectReadError(JoinPath(dir, "missing.ply"));
  ExpectReadError(JoinPath(dir, "missing.obj"));

  const std::string header_vertex =
      "element vertex 3\nproperty double x\nproperty double y\nproperty double "
      "z\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  const std::string body = "0 0 0\n1 0 0\n0 1 0\n";
  struct Case {
    std::string name, contents, expected;
  };
  const Case cases[] = {
      {"not_ply.ply", "plx\nformat ascii 1.0\n", "not a PLY"},
      {"no_format.ply", "ply\n" + header_vertex + body + "3 0 1 2\n", "format"},
      {"big_endian.ply",
       "ply\nformat binary_big_endian 1.0\n" + header_vertex,
       "format"},
      {"no_end.ply",
       "ply\nformat ascii 1.0\nelement vertex 3\nproperty double x\n",
       "end_header"},
      {"bad_type.ply",
       "ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n",
       "property"},
      {"no_xyz.ply",
       "ply\nformat ascii 1.0\nelement vertex 1\nproperty double "
       "x\nend_header\n1\n",
       "x, y"},
      {"index_range.ply",
       "ply\nformat ascii 1.0\n" + header_vertex + body + "3 0 1 3\n",
       "vertex 3"},
      {"negative_index.ply",
       "ply\nformat ascii 1.0\n" + header_vertex + body + "3 0 -1 2\n",
       "index"},
      {"two_corners.ply",
       "ply\nformat ascii 1.0\n" + header_vertex + body + "2 0 1\n",
       "expected >= 3"},
      {"truncated_ascii.ply",
       "ply\nformat ascii 1.0\n" + header_vertex + body + "3 0 1\n",
       "truncated"},
      {"garbage_value.ply",
       "ply\nformat ascii 1.0\n" + header_vertex + "0 0 zero\n",
       "malformed"},
      {"huge_count.ply",
       "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\n"
       "property double x\nproperty double y\nproperty double z\nend_header\n",
       "truncated"},
      {"bad_index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "out of range"},
      {"zero_index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "malformed"},
      {"bad_vertex.obj", "v 0 0\n", "expected 'v x y z"},
      {"bad_number.obj", "v 0 0 a\n", "malformed"},
      {"short_face.obj", "v 0 0 0\nv 1 0 0\nf 1 2\n", "corners"},
      {"mesh.stl", "solid\n", "extension"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string path = JoinPath(dir, c.name);
    WriteText(path, c.contents);
    ExpectReadError(path, c.expected);
  }
}

TEST(MeshIo, WriteRejectsInconsistentMeshAndLeavesNoFile) {
  const std::string dir = MakeTestDir();
  TriangleMesh mesh =
      MakeBoxMesh(Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones());
  mesh.vertex_normals.resize(3);
  const std::string path = JoinPath(dir, "bad.ply");
  EXPECT_THROW(WriteMesh(path, mesh), InputError);
  EXPECT_THROW(ReadFileToString(path), InputError);  // Nothing written.
  mesh.vertex_normals.clear();
  mesh.faces[0][1] = 8;
  EXPECT_THROW(WriteMesh(JoinPath(dir, "bad.obj"), mesh), InputError);
}

TEST(MeshIo, PointCloudRoundTrip) {
  const std::string dir = MakeTestDir();
  const std::string path = JoinPath(dir, "cloud.ply");
  std::mt19937_64 rng(3);
  std::normal_distribution<double> normal;
  std::vector<Eigen::Vector3d> points, normals;
  std::vector<float> confidence;
  for (int i = 0; i < 100; ++i) {
    points.emplace_back(normal(rng), normal(rng), normal(rng));
    normals.push_back(
        Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized());
    confidence.push_back(static_cast<float>(normal(rng)));
  }
  WritePointCloudPly(path, points, normals, confidence);
  std::vector<Eigen::Vector3d> read_points, read_normals;
  std::vector<float> read_confidence;
  ReadPointCloudPly(path, &read_points, &read_normals, &read_confidence);
  EXPECT_EQ(read_points, points);
  EXPECT_EQ(read_normals, normals);
  EXPECT_EQ(read_confidence, confidence);

  WritePointCloudPly(path, points, {}, {});
  ReadPointCloudPly(path, &read_points, &read_normals, &read_confidence);
  EXPECT_EQ(read_points, points);
  EXPECT_TRUE(read_normals.empty());
  EXPECT_TRUE(read_confidence.empty());
  // A point cloud is also a mesh without faces.
  EXPECT_EQ(ReadMesh(path).vertices, points);

  EXPECT_THROW(WritePointCloudPly(path, points, {}, {1.0f}), InputError);
  EXPECT_THROW(ReadPointCloudPly(
                   JoinPath(dir, "none.ply"), &read_points, nullptr, nullptr),
               InputError);
}

}  // namespace
}  // namespace pina
