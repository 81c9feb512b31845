// One triangle's geometry against closed forms and brute force: the closest
// point in every Voronoi region and against a dense grid; the solid angle of
// an octant and its sign; barycentric coordinates that rebuild the point,
// project points off the plane, clamp points outside, and survive tiny and
// degenerate triangles.
#include "pina_ceres/geometry/triangle.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <limits>
#include <random>

namespace pina {
namespace {

constexpr double kPi = 3.14159265358979323846;

TEST(ClosestPointOnTriangle, Regions) {
  const Eigen::Vector3d a(0, 0, 0), b(2, 0, 0), c(0, 2, 0);
  TriangleFeature feature;
  EXPECT_EQ(
      ClosestPointOnTriangle(Eigen::Vector3d(0.5, 0.5, 3), a, b, c, &feature),
      Eigen::Vector3d(0.5, 0.5, 0));
  EXPECT_EQ(feature, TriangleFeature::kFace);
  EXPECT_EQ(
      ClosestPointOnTriangle(Eigen::Vector3d(-1, -1, 1), a, b, c, &feature), a);
  EXPECT_EQ(feature, TriangleFeature::kVertex0);
  EXPECT_EQ(
      ClosestPointOnTriangle(Eigen::Vector3d(3, -0.5, 0), a, b, c, &feature),
      b);
  EXPECT_EQ(feature, TriangleFeature::kVertex1);
  EXPECT_EQ(
      ClosestPointOnTriangle(Eigen::Vector3d(-0.1, 5, 0), a, b, c, &feature),
      c);
  EXPECT_EQ(feature, TriangleFeature::kVertex2);
  EXPECT_EQ(
      ClosestPointOnTriangle(Eigen::Vector3d(1, -1, 1), a, b, c, &feature),
      Eigen::Vector3d(1, 0, 0));
  EXPECT_EQ(feature, TriangleFeature::kEdge01);
  EXPECT_TRUE(
      ClosestPointOnTriangle(Eigen::Vector3d(2, 2, -1), a, b, c, &feature)
          .isApprox(Eigen::Vector3d(1, 1, 0), 1e-15));
  EXPECT_EQ(feature, TriangleFeature::kEdge12);
  EXPECT_EQ(
      ClosestPointOnTriangle(Eigen::Vector3d(-1, 1.5, 0), a, b, c, &feature),
      Eigen::Vector3d(0, 1.5, 0));
  EXPECT_EQ(feature, TriangleFeature::kEdge20);
  // Degenerate triangles fall back to their edges.
  const Eigen::Vector3d p = ClosestPointOnTriangle(Eigen::Vector3d(1, 1, 0),
                                                   a,
                                                   Eigen::Vector3d(2, 0, 0),
                                                   Eigen::Vector3d(4, 0, 0));
  EXPECT_TRUE(p.isApprox(Eigen::Vector3d(1, 0, 0)));
  EXPECT_EQ(ClosestPointOnTriangle(Eigen::Vector3d(1, 1, 1), a, a, a), a);
}

TEST(ClosestPointOnTriangle, MatchesDenseSearch) {
  // Compare with a fine barycentric grid: the exact closest point is never
  // farther.
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> uniform(-1, 1);
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Vector3d a(uniform(rng), uniform(rng), uniform(rng));
    const Eigen::Vector3d b(uniform(rng), uniform(rng), uniform(rng));
    const Eigen::Vector3d c(uniform(rng), uniform(rng), uniform(rng));
    const Eigen::Vector3d q(
        2 * uniform(rng), 2 * uniform(rng), 2 * uniform(rng));
    const double exact = (ClosestPointOnTriangle(q, a, b, c) - q).norm();
    double grid = std::numeric_limits<double>::infinity();
    constexpr int kSteps = 200;
    for (int i = 0; i <= kSteps; ++i) {
      for (int j = 0; i + j <= kSteps; ++j) {
        const double u = double(i) / kSteps, v = double(j) / kSteps;
        grid = std::min(grid, ((1 - u - v) * a + u * b + v * c - q).norm());
      }
    }
    EXPECT_LE(exact, grid + 1e-12);
    EXPECT_GE(exact, grid - 0.02);  // Grid spacing bound (edge lengths < 3.5).
  }
}

TEST(TriangleSolidAngle, OctantOfTheUnitSphereIsAnEighth) {
  // The flat triangle through (1,0,0), (0,1,0), (0,0,1) subtends one octant
  // (4 pi / 8) from the origin, and is counter-clockwise seen from outside.
  const double angle = TriangleSolidAngle(Eigen::Vector3d::Zero(),
                                          Eigen::Vector3d::UnitX(),
                                          Eigen::Vector3d::UnitY(),
                                          Eigen::Vector3d::UnitZ());
  EXPECT_NEAR(angle, 4 * kPi / 8, 1e-12);
  // From the other side of the plane the sign flips.
  const double behind = TriangleSolidAngle(Eigen::Vector3d::Constant(2.0),
                                           Eigen::Vector3d::UnitX(),
                                           Eigen::Vector3d::UnitY(),
                                           Eigen::Vector3d::UnitZ());
  EXPECT_LT(behind, 0);
}

// A scalene triangle, not in a coordinate plane.
struct Triangle {
  Eigen::Vector3d a{0.1, -0.2, 0.3}, b{1.2, 0.1, -0.1}, c{0.4, 0.9, 0.5};
  Eigen::Vector3d Point(const Eigen::Vector3d& weights) const {
    return weights[0] * a + weights[1] * b + weights[2] * c;
  }
  Eigen::Vector3d Normal() const { return (b - a).cross(c - a).normalized(); }
};

TEST(BarycentricCoordinates, RebuildAPointOfTheTriangle) {
  const Triangle t;
  for (const Eigen::Vector3d& weights :
       {Eigen::Vector3d(0.2, 0.3, 0.5),
        Eigen::Vector3d(1, 0, 0),
        Eigen::Vector3d(0, 0.5, 0.5),
        Eigen::Vector3d(1.0 / 3, 1.0 / 3, 1.0 / 3)}) {
    const Eigen::Vector3d result =
        BarycentricCoordinates(t.Point(weights), t.a, t.b, t.c);
    EXPECT_LT((result - weights).norm(), 1e-12) << result.transpose();
    EXPECT_NEAR(result.sum(), 1.0, 1e-15);
    // A point off the plane gets the weights of its projection.
    const Eigen::Vector3d off = t.Point(weights) + 0.7 * t.Normal();
    EXPECT_LT((BarycentricCoordinates(off, t.a, t.b, t.c) - weights).norm(),
              1e-12);
  }
}

TEST(BarycentricCoordinates, PointsOutsideAreClampedToTheTriangle) {
  const Triangle t;
  // Beyond edge bc (weight of a = -0.4): a's weight becomes 0 and the others
  // keep their ratio.
  const Eigen::Vector3d beyond =
      BarycentricCoordinates(t.Point({-0.4, 0.6, 0.8}), t.a, t.b, t.c);
  EXPECT_LT((beyond - Eigen::Vector3d(0, 0.6 / 1.4, 0.8 / 1.4)).norm(), 1e-12)
      << beyond.transpose();
  // Past corner a (two negative weights): the corner.
  const Eigen::Vector3d corner =
      BarycentricCoordinates(t.Point({2.0, -0.5, -0.5}), t.a, t.b, t.c);
  EXPECT_LT((corner - Eigen::Vector3d(1, 0, 0)).norm(), 1e-12);
  EXPECT_GE(corner.minCoeff(), 0.0);
}

TEST(BarycentricCoordinates, TinyAndDegenerateTriangles) {
  // Scale does not matter: a micrometre copy of the triangle.
  const Triangle t;
  const double scale = 1e-6;
  const Eigen::Vector3d weights(0.6, 0.1, 0.3);
  const Eigen::Vector3d tiny = BarycentricCoordinates(
      scale * t.Point(weights), scale * t.a, scale * t.b, scale * t.c);
  EXPECT_LT((tiny - weights).norm(), 1e-9);
  // Collinear corners and a single point: equal weights, never NaN.
  const Eigen::Vector3d third = Eigen::Vector3d::Constant(1.0 / 3);
  EXPECT_EQ(BarycentricCoordinates(Eigen::Vector3d(0.5, 1, 0),
                                   Eigen::Vector3d::Zero(),
                                   Eigen::Vector3d::UnitX(),
                                   2 * Eigen::Vector3d::UnitX()),
            third);
  EXPECT_EQ(BarycentricCoordinates(Eigen::Vector3d::Ones(), t.a, t.a, t.a),
            third);
}

}  // namespace
}  // namespace pina
