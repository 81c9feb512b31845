// FastWindingNumber: exact 1/0 inside and outside closed meshes, agreement of
// the dipole far field with the exact sum, the value behind a punched hole
// (the analytic solid angle of a spherical cap), and the batched queries.
#include "pina_ceres/eval/winding_number.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Random points with radius in [min_radius, max_radius) about the origin.
std::vector<Eigen::Vector3d> PointsInShell(double min_radius,
                                           double max_radius,
                                           int count,
                                           uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> coordinate(-1.0, 1.0);
  std::uniform_real_distribution<double> radius(min_radius, max_radius);
  std::vector<Eigen::Vector3d> points;
  while (static_cast<int>(points.size()) < count) {
    const Eigen::Vector3d direction(
        coordinate(rng), coordinate(rng), coordinate(rng));
    if (direction.norm() < 1e-3 || direction.norm() > 1) continue;
    points.push_back(radius(rng) * direction.normalized());
  }
  return points;
}

// A lumpy closed surface: the icosphere with radius 1 + 0.3 sin(3x) cos(2y),
// so that the tree has nodes of varied shape.
TriangleMesh LumpySphere() {
  TriangleMesh mesh = MakeIcosphere(Eigen::Vector3d::Zero(), 1.0, 4);
  for (Eigen::Vector3d& v : mesh.vertices) {
    v *= 1.0 + 0.3 * std::sin(3 * v.x()) * std::cos(2 * v.y());
  }
  return mesh;
}

TEST(FastWindingNumber, OneInsideZeroOutsideAClosedMesh) {
  const TriangleMesh sphere = MakeIcosphere(Eigen::Vector3d::Zero(), 1.0, 3);
  const FastWindingNumber winding(sphere);
  for (const Eigen::Vector3d& q : PointsInShell(0.0, 0.9, 200, 1)) {
    EXPECT_NEAR(winding.ExactWindingNumber(q), 1.0, 1e-9);
    EXPECT_NEAR(winding.WindingNumber(q), 1.0, 0.1);
    EXPECT_TRUE(winding.IsInside(q));
  }
  for (const Eigen::Vector3d& q : PointsInShell(1.05, 5.0, 200, 2)) {
    EXPECT_NEAR(winding.ExactWindingNumber(q), 0.0, 1e-9);
    EXPECT_NEAR(winding.WindingNumber(q), 0.0, 0.1);
    EXPECT_FALSE(winding.IsInside(q));
  }
  // Far away the root's dipole alone answers; it must still be ~0.
  EXPECT_NEAR(winding.WindingNumber(Eigen::Vector3d(100, -50, 30)), 0, 1e-6);
}

// Largest |fast - exact| over points everywhere (including within a few
// millimetres of the surface) and the number of points whose side differs.
void FarFieldError(const FastWindingNumber& winding,
                   int num_points,
                   double* max_error,
                   int* disagreements) {
  *max_error = 0;
  *disagreements = 0;
  for (const Eigen::Vector3d& q : PointsInShell(0.0, 2.0, num_points, 3)) {
    const double exact = winding.ExactWindingNumber(q);
    const double fast = winding.WindingNumber(q);
    *max_error = std::max(*max_error, std::abs(fast - exact));
    *disagreements += (fast > 0.5) != (exact > 0.5);
  }
}

TEST(FastWindingNumber, FarFieldMatchesTheExactSum) {
  const TriangleMesh mesh = LumpySphere();
  const FastWindingNumber winding(mesh);
  EXPECT_GT(winding.num_nodes(), 100);
  double error = 0, error_beta4 = 0;
  int disagreements = 0, disagreements_beta4 = 0;
  FarFieldError(winding, 2000, &error, &disagreements);
  // The dipole is good to a few percent at beta = 2, and no point changes
  // side (near w = 0.5 the sum is exact).
  EXPECT_LT(error, 0.1);
  EXPECT_EQ(disagreements, 0);
  // A larger beta opens more nodes and is more accurate (the error falls
  // like 1 / beta^2).
  FarFieldError(
      FastWindingNumber(mesh, 4.0), 2000, &error_beta4, &disagreements_beta4);
  EXPECT_LT(error_beta4, 0.5 * error);
  EXPECT_EQ(disagreements_beta4, 0);
}

TEST(FastWindingNumber, RobustToAPunchedHole) {
  // Remove the cap z > cos(theta) of the unit sphere: seen from the centre,
  // the hole subtends 2 pi (1 - cos theta), so w(0) = 1 - (1 - cos theta) / 2.
  const double cos_theta = 0.9;
  const TriangleMesh sphere = MakeIcosphere(Eigen::Vector3d::Zero(), 1.0, 4);
  TriangleMesh holed;
  holed.vertices = sphere.vertices;
  for (const Eigen::Vector3i& face : sphere.faces) {
    const Eigen::Vector3d centroid =
        (sphere.vertices[face[0]] + sphere.vertices[face[1]] +
         sphere.vertices[face[2]]) /
        3.0;
    if (centroid.normalized().z() <= cos_theta) holed.faces.push_back(face);
  }
  ASSERT_LT(holed.faces.size(), sphere.faces.size());
  const FastWindingNumber winding(holed);
  // The exact sum to the jaggedness of the hole's rim, the fast one also to
  // the far-field error.
  EXPECT_NEAR(winding.ExactWindingNumber(Eigen::Vector3d::Zero()),
              1.0 - (1.0 - cos_theta) / 2.0,
              1e-2);
  EXPECT_NEAR(winding.WindingNumber(Eigen::Vector3d::Zero()),
              1.0 - (1.0 - cos_theta) / 2.0,
              0.05);
  // Away from the hole the inside test is unaffected.
  for (const Eigen::Vector3d& q : PointsInShell(0.0, 0.95, 300, 5)) {
    if (q.z() > 0.5) continue;
    EXPECT_TRUE(winding.IsInside(q)) << q.transpose();
  }
  for (const Eigen::Vector3d& q : PointsInShell(1.05, 3.0, 300, 6)) {
    EXPECT_FALSE(winding.IsInside(q)) << q.transpose();
    EXPECT_NEAR(winding.WindingNumber(q), winding.ExactWindingNumber(q), 0.1);
  }
  // Even just below the hole's rim the value is between the two sides.
  const double below = winding.WindingNumber(Eigen::Vector3d(0, 0, 0.85));
  EXPECT_GT(below, 0.2);
  EXPECT_LT(below, 0.8);
}

TEST(FastWindingNumber, BatchedQueriesEqualSingleOnes) {
  const TriangleMesh mesh = LumpySphere();
  const FastWindingNumber winding(mesh);
  const std::vector<Eigen::Vector3d> points = PointsInShell(0.0, 2.0, 1000, 7);
  const std::vector<double> batched = winding.WindingNumbers(points);
  const std::vector<uint8_t> inside = winding.InsideFlags(points);
  ASSERT_EQ(batched.size(), points.size());
  int num_inside = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    EXPECT_EQ(batched[i], winding.WindingNumber(points[i]));
    EXPECT_EQ(inside[i], batched[i] > 0.5);
    num_inside += inside[i];
  }
  EXPECT_GT(num_inside, 50);
  EXPECT_LT(num_inside, 950);
}

TEST(FastWindingNumber, EmptyMeshIsOutsideEverywhere) {
  const FastWindingNumber winding(TriangleMesh{});
  EXPECT_EQ(winding.WindingNumber(Eigen::Vector3d::Zero()), 0.0);
  EXPECT_FALSE(winding.IsInside(Eigen::Vector3d::Zero()));
}

}  // namespace
}  // namespace pina
