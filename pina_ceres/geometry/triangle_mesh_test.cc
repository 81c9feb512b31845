// Tests of TriangleMesh's geometry and the shape builders (the file formats:
// mesh_io_test.cc).
#include "pina_ceres/geometry/triangle_mesh.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

namespace pina {
namespace {

constexpr double kPi = 3.14159265358979323846;

double SignedVolume(const TriangleMesh& mesh) {
  double volume = 0;
  for (const Eigen::Vector3i& f : mesh.faces) {
    volume += mesh.vertices[f[0]].dot(
                  mesh.vertices[f[1]].cross(mesh.vertices[f[2]])) /
              6.0;
  }
  return volume;
}

TEST(TriangleMesh, BoxGeometry) {
  const TriangleMesh box =
      MakeBoxMesh(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(box.num_vertices(), 8);
  EXPECT_EQ(box.num_faces(), 12);
  EXPECT_NEAR(box.SurfaceArea(), 2 * (1 * 2 + 2 * 3 + 1 * 3), 1e-12);
  EXPECT_NEAR(SignedVolume(box), 6.0, 1e-12);  // Positive: outward orientation.
  Eigen::Vector3d lo, hi;
  box.BoundingBox(&lo, &hi);
  EXPECT_EQ(lo, Eigen::Vector3d(0, 0, 0));
  EXPECT_EQ(hi, Eigen::Vector3d(1, 2, 3));
  // Every face normal points away from the centre.
  const Eigen::Vector3d center(0.5, 1, 1.5);
  for (int f = 0; f < box.num_faces(); ++f) {
    EXPECT_GT(box.FaceNormal(f).dot(box.vertices[box.faces[f][0]] - center), 0)
        << f;
    EXPECT_NEAR(box.FaceNormal(f).norm(), 1.0, 1e-12);
  }
  TriangleMesh with_normals = box;
  with_normals.ComputeVertexNormals();
  ASSERT_EQ(with_normals.vertex_normals.size(), 8u);
  for (int i = 0; i < 8; ++i) {
    EXPECT_NEAR(with_normals.vertex_normals[i].norm(), 1.0, 1e-12);
    EXPECT_GT(with_normals.vertex_normals[i].dot(box.vertices[i] - center), 0);
  }
}

TEST(TriangleMesh, IcosphereIsClosedAndOutward) {
  for (int s = 0; s <= 3; ++s) {
    const TriangleMesh sphere = MakeIcosphere(Eigen::Vector3d(1, 2, 3), 0.5, s);
    const int expected_vertices = 10 * (1 << (2 * s)) + 2;
    EXPECT_EQ(sphere.num_vertices(), expected_vertices);
    EXPECT_EQ(sphere.num_faces(),
              2 * expected_vertices - 4);  // Euler: closed genus 0.
    for (const Eigen::Vector3d& v : sphere.vertices) {
      EXPECT_NEAR((v - Eigen::Vector3d(1, 2, 3)).norm(), 0.5, 1e-12);
    }
    // Volume below the sphere's and converging to it; positive means outward
    // faces.
    const double sphere_volume = 4.0 / 3.0 * kPi * 0.125;
    const double volume = SignedVolume(sphere);
    EXPECT_GT(volume, 0);
    EXPECT_LT(volume, sphere_volume);
    if (s == 3) {
      EXPECT_GT(volume, 0.98 * sphere_volume);
    }
  }
}

}  // namespace
}  // namespace pina
