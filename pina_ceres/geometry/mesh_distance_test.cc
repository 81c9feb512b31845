// Tests of closest points and signed distances against brute force and analytic
// shapes.
#include "pina_ceres/geometry/mesh_distance.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <vector>

#include "pina_ceres/geometry/triangle_mesh.h"
#include "pina_ceres/util/error.h"

namespace pina {
namespace {

// Exact signed distance of an axis-aligned box.
double BoxSignedDistance(const Eigen::Vector3d& lo,
                         const Eigen::Vector3d& hi,
                         const Eigen::Vector3d& p) {
  const Eigen::Vector3d center = 0.5 * (lo + hi);
  const Eigen::Vector3d half = 0.5 * (hi - lo);
  const Eigen::Vector3d q = (p - center).cwiseAbs() - half;
  const double outside = q.cwiseMax(0.0).norm();
  const double inside = std::min(q.maxCoeff(), 0.0);
  return outside + inside;
}

// Largest distance between an icosphere (vertices on the sphere, faces inside
// it) and its sphere: radius minus the smallest distance of a face plane to the
// centre.
double IcosphereApproximationError(const TriangleMesh& mesh,
                                   const Eigen::Vector3d& center,
                                   double radius) {
  double min_plane_distance = radius;
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const double d = std::abs(
        mesh.FaceNormal(f).dot(mesh.vertices[mesh.faces[f][0]] - center));
    min_plane_distance = std::min(min_plane_distance, d);
  }
  return radius - min_plane_distance;
}

TEST(MeshDistanceField, BoxSignedDistanceIsExact) {
  const Eigen::Vector3d lo(-0.3, 0.1, 1.0), hi(0.5, 0.4, 1.8);
  const MeshDistanceField field(MakeBoxMesh(lo, hi));
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> uniform(0, 1);
  std::normal_distribution<double> jitter(0, 1e-3);
  std::vector<Eigen::Vector3d> queries;
  // Uniform in a padded box: inside and outside.
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d t(uniform(rng), uniform(rng), uniform(rng));
    queries.push_back(lo - Eigen::Vector3d::Constant(0.2) +
                      t.cwiseProduct(hi - lo + Eigen::Vector3d::Constant(0.4)));
  }
  // Within ~1 mm of edges and corners, on both sides.
  for (int i = 0; i < 2000; ++i) {
    Eigen::Vector3d p;
    for (int k = 0; k < 3; ++k) p[k] = uniform(rng) < 0.5 ? lo[k] : hi[k];
    const int free_axis = static_cast<int>(uniform(rng) * 4);  // 3: a corner.
    if (free_axis < 3)
      p[free_axis] = lo[free_axis] + uniform(rng) * (hi - lo)[free_axis];
    queries.push_back(p +
                      Eigen::Vector3d(jitter(rng), jitter(rng), jitter(rng)));
  }
  int inside = 0, outside = 0;
  for (const Eigen::Vector3d& q : queries) {
    const double expected = BoxSignedDistance(lo, hi, q);
    Eigen::Vector3d gradient;
    const double sdf = field.SignedDistance(q, &gradient);
    ASSERT_NEAR(sdf, expected, 1e-4) << q.transpose();
    EXPECT_NEAR(sdf, expected, 1e-12) << q.transpose();
    EXPECT_NEAR(gradient.norm(), 1.0, 1e-9);
    (expected < 0 ? inside : outside)++;
  }
  EXPECT_GT(inside, 700);
  EXPECT_GT(outside, 700);
  // Points on the surface have distance 0 and the face normal as gradient.
  Eigen::Vector3d gradient;
  EXPECT_NEAR(field.SignedDistance(Eigen::Vector3d(0.1, 0.25, 1.8), &gradient),
              0.0,
              1e-15);
  EXPECT_TRUE(gradient.isApprox(Eigen::Vector3d(0, 0, 1)));
}

TEST(MeshDistanceField, BvhEqualsBruteForce) {
  const Eigen::Vector3d center(0.1, -0.2, 0.3);
  const TriangleMesh sphere = MakeIcosphere(center, 0.4, 4);
  // A mesh that is not closed and has overlapping, thin and degenerate
  // triangles.
  TriangleMesh soup;
  std::mt19937_64 rng(13);
  std::uniform_real_distribution<double> uniform(-1, 1);
  for (int f = 0; f < 3000; ++f) {
    const Eigen::Vector3d a(uniform(rng), uniform(rng), uniform(rng));
    soup.vertices.push_back(a);
    soup.vertices.push_back(
        a + 0.1 * Eigen::Vector3d(uniform(rng), uniform(rng), 0));
    soup.vertices.push_back(
        f % 100 == 0 ? a : a + 0.05 * Eigen::Vector3d::Random());
    soup.faces.emplace_back(3 * f, 3 * f + 1, 3 * f + 2);
  }
  for (const TriangleMesh* mesh :
       {&sphere, static_cast<const TriangleMesh*>(&soup)}) {
    const MeshDistanceField field(*mesh);
    std::normal_distribution<double> normal(0, 1);
    for (int i = 0; i < 1500; ++i) {
      // Near the surface, in the volume and far away.
      const double scale = i < 500 ? 0.05 : (i < 1000 ? 0.5 : 10.0);
      const Eigen::Vector3d q =
          center +
          scale * Eigen::Vector3d(normal(rng), normal(rng), normal(rng)) +
          (i < 500 ? Eigen::Vector3d(0.4, 0, 0) : Eigen::Vector3d::Zero());
      const MeshDistanceField::Closest fast = field.ClosestPoint(q);
      const MeshDistanceField::Closest brute = field.ClosestPointBruteForce(q);
      ASSERT_GE(fast.face, 0);
      EXPECT_NEAR(fast.distance, brute.distance, 1e-12) << q.transpose();
      EXPECT_NEAR((fast.point - q).norm(), fast.distance, 1e-12);
      // Ties (shared edges) may pick another face, but never a different point.
      if (fast.face != brute.face) {
        EXPECT_LT((fast.point - brute.point).norm(), 1e-9);
      } else {
        EXPECT_EQ(fast.point, brute.point);
      }
    }
  }
}

// A refit keeps the tree's grouping: with the mesh's own vertices it is the
// same field bit for bit, and after a deformation that regroups the faces (a
// bend and a stretch) its queries still equal a fresh build's and brute force.
TEST(MeshDistanceField, RefitEqualsABuild) {
  const TriangleMesh rest = MakeIcosphere(Eigen::Vector3d::Zero(), 0.4, 4);
  const MeshDistanceField rest_field(rest);
  TriangleMesh bent = rest;
  std::mt19937_64 rng(5);
  std::normal_distribution<double> jitter(0, 0.003);
  for (Eigen::Vector3d& v : bent.vertices) {
    const double angle = 2.0 * v.z();  // Up to 46 degrees about z.
    v = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()) *
        Eigen::Vector3d(2.5 * v.x(), v.y(), 1.5 * v.z());
    v += Eigen::Vector3d(jitter(rng), jitter(rng), jitter(rng));
  }
  const MeshDistanceField same(rest_field, rest.vertices);
  const MeshDistanceField built(bent);
  const MeshDistanceField refit(rest_field, bent.vertices);
  EXPECT_EQ(refit.num_nodes(), rest_field.num_nodes());
  std::normal_distribution<double> normal(0, 0.5);
  std::vector<Eigen::Vector3d> queries;
  for (int i = 0; i < 1000; ++i) {
    queries.emplace_back(normal(rng), normal(rng), normal(rng));
  }
  std::vector<double> batched;
  refit.SignedDistances(queries, &batched);
  for (size_t i = 0; i < queries.size(); ++i) {
    const Eigen::Vector3d& q = queries[i];
    Eigen::Vector3d gradient_rest, gradient_same;
    EXPECT_EQ(same.SignedDistance(q, &gradient_same),
              rest_field.SignedDistance(q, &gradient_rest));
    EXPECT_EQ(gradient_same, gradient_rest);
    const MeshDistanceField::Closest closest = refit.ClosestPoint(q);
    EXPECT_EQ(closest.distance, built.ClosestPoint(q).distance);
    EXPECT_NEAR(
        closest.distance, refit.ClosestPointBruteForce(q).distance, 1e-12);
    Eigen::Vector3d gradient_built, gradient_refit;
    const double sdf = refit.SignedDistance(q, &gradient_refit);
    EXPECT_NEAR(sdf, built.SignedDistance(q, &gradient_built), 1e-12);
    EXPECT_NEAR((gradient_refit - gradient_built).norm(), 0, 1e-9);
    EXPECT_EQ(batched[i], sdf);
  }
  EXPECT_THROW(MeshDistanceField(rest_field, {Eigen::Vector3d::Zero()}),
               InputError);
}

// Meshes that stress the float pre-test: needles (largest angle near 180
// degrees, whose float interior test is ill conditioned), thin right triangles,
// degenerate and collinear triangles, overlapping triangles of very different
// sizes, and a fan of 300 triangles sharing one apex, so that queries above the
// apex tie on all of them (more candidates than the search keeps inline).
TriangleMesh HardMesh(const Eigen::Vector3d& offset) {
  TriangleMesh mesh;
  std::mt19937_64 rng(29);
  std::uniform_real_distribution<double> uniform(-1, 1);
  auto add = [&](const Eigen::Vector3d& a,
                 const Eigen::Vector3d& b,
                 const Eigen::Vector3d& c) {
    const int first = mesh.num_vertices();
    mesh.vertices.push_back(a + offset);
    mesh.vertices.push_back(b + offset);
    mesh.vertices.push_back(c + offset);
    mesh.faces.emplace_back(first, first + 1, first + 2);
  };
  for (int i = 0; i < 400; ++i) {
    const Eigen::Vector3d a(uniform(rng), uniform(rng), uniform(rng));
    const Eigen::Vector3d u =
        0.2 * Eigen::Vector3d(uniform(rng), uniform(rng), uniform(rng));
    const Eigen::Vector3d w =
        Eigen::Vector3d(uniform(rng), uniform(rng), uniform(rng));
    switch (i % 5) {
      case 0:  // Needle: c almost on the segment ab.
        add(a, a + u, a + 0.5 * u + 1e-4 * w);
        break;
      case 1:  // Thin right triangle (well conditioned at its right angle).
        add(a, a + u, a + 1e-3 * u.cross(w).normalized());
        break;
      case 2:  // Degenerate: a repeated corner, or collinear corners.
        add(a, a + u, i % 10 == 2 ? a : a + 2.0 * u);
        break;
      case 3:  // Large.
        add(a, a + 5 * u, a + 5 * w.cross(u));
        break;
      default:  // Ordinary.
        add(a, a + u, a + 0.2 * w);
    }
  }
  // The fan: a cone of half-angle 60 degrees with its apex at (0, 0, 2),
  // opening downwards.
  const int apex = mesh.num_vertices();
  mesh.vertices.push_back(Eigen::Vector3d(0, 0, 2) + offset);
  constexpr int kFan = 300;
  for (int k = 0; k < kFan; ++k) {
    const double angle = 2 * 3.14159265358979323846 * k / kFan;
    mesh.vertices.push_back(
        Eigen::Vector3d(std::cos(angle), std::sin(angle), 2 - 0.577) + offset);
  }
  for (int k = 0; k < kFan; ++k) {
    mesh.faces.emplace_back(apex, apex + 1 + (k + 1) % kFan, apex + 1 + k);
  }
  return mesh;
}

// The batched path (Morton order, packets of 8, leaf hints) must return exactly
// what the single queries return, and the distance must be exactly the
// brute-force minimum: the BVH finds the same minimum over the same
// double-precision triangle distances.
TEST(MeshDistanceField, BatchedEqualsSingleAndBruteForce) {
  const Eigen::Vector3d far_offset(1000.0, -500.0, 250.0);
  const TriangleMesh sphere =
      MakeIcosphere(Eigen::Vector3d(0.1, 0.2, 0.3), 0.5, 3);
  const struct {
    TriangleMesh mesh;
    Eigen::Vector3d offset;  // Of HardMesh's fan apex from (0, 0, 2).
  } cases[] = {{HardMesh(Eigen::Vector3d::Zero()), Eigen::Vector3d::Zero()},
               {HardMesh(far_offset), far_offset},
               {sphere, Eigen::Vector3d::Zero()}};
  for (const auto& test_case : cases) {
    const TriangleMesh& mesh = test_case.mesh;
    const MeshDistanceField field(mesh);
    Eigen::Vector3d lo, hi;
    mesh.BoundingBox(&lo, &hi);
    std::mt19937_64 rng(31);
    std::uniform_real_distribution<double> uniform(0, 1);
    std::normal_distribution<double> normal(0, 1);
    auto gaussian = [&](double sigma) {
      return Eigen::Vector3d(
          sigma * normal(rng), sigma * normal(rng), sigma * normal(rng));
    };
    std::vector<Eigen::Vector3d> queries;
    for (int i = 0; i < 1001; ++i) {  // Uniform in the padded box.
      const Eigen::Vector3d t(uniform(rng), uniform(rng), uniform(rng));
      queries.push_back(
          lo - Eigen::Vector3d::Constant(0.3) +
          t.cwiseProduct(hi - lo + Eigen::Vector3d::Constant(0.6)));
    }
    for (int i = 0; i < 1000; ++i) {  // Near vertices, and exactly on some.
      const Eigen::Vector3d& v =
          mesh.vertices[(i * 7919) % mesh.num_vertices()];
      queries.push_back(i % 4 == 0 ? v : Eigen::Vector3d(v + gaussian(0.01)));
    }
    for (int i = 0; i < 500; ++i) {  // Edge midpoints, and far away.
      const Eigen::Vector3i& f = mesh.faces[(i * 104729) % mesh.num_faces()];
      queries.push_back(i % 2 == 0
                            ? Eigen::Vector3d(0.5 * (mesh.vertices[f[0]] +
                                                     mesh.vertices[f[1]]))
                            : Eigen::Vector3d(lo + gaussian(20.0)));
    }
    // Above the fan's apex: every fan triangle is at the same distance.
    for (int i = 0; i < 50; ++i) {
      queries.push_back(test_case.offset +
                        Eigen::Vector3d(0, 0, 2.0 + 0.01 * (i + 1)));
    }
    std::vector<double> sdf;
    std::vector<Eigen::Vector3d> gradients;
    field.SignedDistances(queries, &sdf, &gradients);
    ASSERT_EQ(sdf.size(), queries.size());
    ASSERT_EQ(gradients.size(), queries.size());
    std::vector<double> sdf_only;
    field.SignedDistances(queries, &sdf_only);
    EXPECT_EQ(sdf_only, sdf);
    for (size_t i = 0; i < queries.size(); ++i) {
      Eigen::Vector3d gradient;
      const double single = field.SignedDistance(queries[i], &gradient);
      ASSERT_EQ(single, sdf[i]) << i << ": " << queries[i].transpose();
      EXPECT_EQ(gradient, gradients[i]) << i;
      const MeshDistanceField::Closest brute =
          field.ClosestPointBruteForce(queries[i]);
      ASSERT_EQ(std::abs(sdf[i]), brute.distance)
          << i << ": " << queries[i].transpose();
      const MeshDistanceField::Closest fast = field.ClosestPoint(queries[i]);
      EXPECT_EQ(fast.distance, brute.distance);
      EXPECT_LT((fast.point - brute.point).norm(), 1e-9);
    }
  }
  // Small batches take the unsorted path.
  const MeshDistanceField field(sphere);
  std::vector<Eigen::Vector3d> few = {Eigen::Vector3d(1, 1, 1),
                                      Eigen::Vector3d(0.1, 0.2, 0.3)};
  std::vector<double> sdf;
  field.SignedDistances(few, &sdf);
  ASSERT_EQ(sdf.size(), 2u);
  EXPECT_EQ(sdf[0], field.SignedDistance(few[0]));
  EXPECT_EQ(sdf[1], field.SignedDistance(few[1]));
  EXPECT_LT(sdf[1], 0);
  field.SignedDistances({}, &sdf);
  EXPECT_TRUE(sdf.empty());
}

TEST(MeshDistanceField, SphereWithinTessellationError) {
  const Eigen::Vector3d center(-0.2, 0.5, 2.0);
  const double radius = 0.3;
  const TriangleMesh sphere = MakeIcosphere(center, radius, 5);
  const double error = IcosphereApproximationError(sphere, center, radius);
  ASSERT_GT(error, 0);
  ASSERT_LT(error, 1e-4);  // Subdivision 5 of a 30 cm sphere: ~0.07 mm.
  const MeshDistanceField field(sphere);
  std::mt19937_64 rng(17);
  std::normal_distribution<double> normal(0, 1);
  std::vector<Eigen::Vector3d> queries;
  for (int i = 0; i < 4000; ++i) {
    const Eigen::Vector3d direction =
        Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
    const double r = i < 3000 ? radius + 0.05 * normal(rng)
                              : 2 * radius * std::abs(normal(rng));
    queries.push_back(center + r * direction);
  }
  std::vector<double> sdf;
  std::vector<Eigen::Vector3d> gradients;
  field.SignedDistances(queries, &sdf, &gradients);
  ASSERT_EQ(sdf.size(), queries.size());
  ASSERT_EQ(gradients.size(), queries.size());
  int sign_checked = 0;
  for (size_t i = 0; i < queries.size(); ++i) {
    const Eigen::Vector3d offset = queries[i] - center;
    const double analytic = offset.norm() - radius;
    EXPECT_NEAR(sdf[i], analytic, error + 1e-12) << i;
    if (std::abs(analytic) > error) {
      EXPECT_EQ(sdf[i] < 0, analytic < 0) << i;
      ++sign_checked;
    }
    // Batched results equal the single-query ones.
    Eigen::Vector3d gradient;
    EXPECT_EQ(field.SignedDistance(queries[i], &gradient), sdf[i]);
    EXPECT_EQ(gradient, gradients[i]);
    // Away from the centre the gradient is close to the radial direction.
    if (offset.norm() > 0.5 * radius) {
      EXPECT_GT(gradients[i].dot(offset.normalized()), 0.99) << i;
    }
  }
  EXPECT_GT(sign_checked, 3500);
}

TEST(MeshDistanceField, GradientMatchesFiniteDifferences) {
  const MeshDistanceField field(MakeIcosphere(Eigen::Vector3d::Zero(), 0.5, 3));
  std::mt19937_64 rng(19);
  std::normal_distribution<double> normal(0, 0.3);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d q(normal(rng), normal(rng), normal(rng));
    Eigen::Vector3d gradient;
    field.SignedDistance(q, &gradient);
    Eigen::Vector3d numeric;
    constexpr double kStep = 1e-7;
    for (int k = 0; k < 3; ++k) {
      Eigen::Vector3d plus = q, minus = q;
      plus[k] += kStep;
      minus[k] -= kStep;
      numeric[k] = (field.SignedDistance(plus) - field.SignedDistance(minus)) /
                   (2 * kStep);
    }
    // The SDF is not differentiable on the medial axis; such points are rare
    // enough that the numeric gradient (also a unit vector elsewhere) must
    // match for most samples.
    if (std::abs(numeric.norm() - 1) < 1e-4) {
      EXPECT_LT((numeric - gradient).norm(), 1e-4) << q.transpose();
    }
  }
}

TEST(MeshDistanceField, WindingNumberAgreesWithSign) {
  const MeshDistanceField field(
      MakeIcosphere(Eigen::Vector3d(0, 0, 1), 0.5, 2));
  std::mt19937_64 rng(23);
  std::uniform_real_distribution<double> uniform(-0.8, 0.8);
  for (int i = 0; i < 300; ++i) {
    const Eigen::Vector3d q(uniform(rng), uniform(rng), 1 + uniform(rng));
    const double sdf = field.SignedDistance(q);
    const double winding = field.WindingNumber(q);
    if (std::abs(sdf) < 1e-6) continue;
    EXPECT_NEAR(winding, sdf < 0 ? 1.0 : 0.0, 1e-9) << q.transpose();
  }
}

TEST(MeshDistanceField, OpenAndTinyMeshes) {
  TriangleMesh triangle;
  triangle.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  triangle.faces = {{0, 1, 2}};
  const MeshDistanceField field(triangle);
  // Above the counter-clockwise side: positive; below: negative.
  EXPECT_DOUBLE_EQ(field.SignedDistance(Eigen::Vector3d(0.2, 0.2, 0.5)), 0.5);
  EXPECT_DOUBLE_EQ(field.SignedDistance(Eigen::Vector3d(0.2, 0.2, -0.5)), -0.5);
  EXPECT_NEAR(
      field.ClosestPoint(Eigen::Vector3d(2, 0, 0)).distance, 1.0, 1e-15);
  EXPECT_NEAR(field.WindingNumber(Eigen::Vector3d(0.2, 0.2, 1e-3)), -0.5, 0.01);

  const MeshDistanceField empty{TriangleMesh()};
  EXPECT_EQ(empty.ClosestPoint(Eigen::Vector3d::Zero()).face, -1);
}

}  // namespace
}  // namespace pina
