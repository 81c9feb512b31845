// Tests of area-weighted surface sampling: the distribution over faces and
// within a face, samples on the surface with their face normals, determinism,
// and input errors.
//
// The statistical tests run with fixed seeds (so they are deterministic), with
// thresholds that a correct sampler exceeds with probability < 1e-4 for any
// seed, while the typical bugs (uniform face choice, a missing square root in
// the triangle warp) exceed them by orders of magnitude.
#include "pina_ceres/geometry/surface_sampling.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <vector>

#include "pina_ceres/geometry/mesh_distance.h"
#include "pina_ceres/geometry/triangle_mesh.h"
#include "pina_ceres/util/error.h"

namespace pina {
namespace {

// Pearson's chi-square statistic of observed counts against expected
// probabilities.
double ChiSquare(const std::vector<int>& observed,
                 const std::vector<double>& probability) {
  double total = 0;
  for (const int count : observed) total += count;
  double chi2 = 0;
  for (size_t i = 0; i < observed.size(); ++i) {
    const double expected = total * probability[i];
    chi2 += (observed[i] - expected) * (observed[i] - expected) / expected;
  }
  return chi2;
}

TEST(SampleSurface, FacesAreChosenInProportionToTheirArea) {
  // Sides of areas 6 (x), 3 (y) and 2 (z) square metres, two triangles each.
  const TriangleMesh box =
      MakeBoxMesh(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 2, 3));
  constexpr int kSamples = 120000;
  const SurfaceSamples samples = SampleSurface(box, kSamples, 42);
  ASSERT_EQ(samples.size(), kSamples);
  std::vector<int> per_triangle(box.num_faces(), 0);
  for (const int f : samples.faces) {
    ASSERT_GE(f, 0);
    ASSERT_LT(f, box.num_faces());
    ++per_triangle[f];
  }
  const double total_area = box.SurfaceArea();
  ASSERT_NEAR(total_area, 22.0, 1e-12);
  std::vector<double> probability(box.num_faces());
  for (int f = 0; f < box.num_faces(); ++f)
    probability[f] = box.FaceArea(f) / total_area;
  // 11 degrees of freedom: P(chi2 > 40) < 1e-4. Choosing faces uniformly would
  // give ~8000.
  EXPECT_LT(ChiSquare(per_triangle, probability), 40.0);
  // Per side of the box: within 5 standard deviations of the binomial
  // expectation.
  for (int side = 0; side < 6; ++side) {
    const int count = per_triangle[2 * side] + per_triangle[2 * side + 1];
    const double p = probability[2 * side] + probability[2 * side + 1];
    const double sigma = std::sqrt(kSamples * p * (1 - p));
    EXPECT_NEAR(count, kSamples * p, 5 * sigma) << "side " << side;
  }
}

TEST(SampleSurface, PointsAreUniformWithinATriangle) {
  // A scalene, obtuse triangle.
  TriangleMesh triangle;
  const Eigen::Vector3d a(0.1, 0.2, -0.3), b(1.3, 0.1, 0.2), c(-0.4, 0.9, 0.4);
  triangle.vertices = {a, b, c};
  triangle.faces = {{0, 1, 2}};
  constexpr int kSamples = 80000;
  const SurfaceSamples samples = SampleSurface(triangle, kSamples, 7);
  // The edge midpoints cut the triangle into four triangles of equal area;
  // classify each sample by its barycentric coordinates (corner sub-triangle k
  // if weight k > 1/2).
  std::vector<int> quarter(4, 0);
  for (const Eigen::Vector3d& w : samples.barycentrics) {
    int region = 3;  // The middle one.
    for (int k = 0; k < 3; ++k) {
      if (w[k] > 0.5) region = k;
    }
    ++quarter[region];
  }
  // 3 degrees of freedom: P(chi2 > 25) < 2e-5. Without the square root in the
  // warp the corner at `a` would get about 44% of the samples (chi2 ~ 25000).
  EXPECT_LT(ChiSquare(quarter, {0.25, 0.25, 0.25, 0.25}), 25.0);

  // Mean and covariance of the uniform distribution on a triangle: the centroid
  // m and (1/12) sum_i (v_i - m)(v_i - m)^T.
  const Eigen::Vector3d centroid = (a + b + c) / 3.0;
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& v : {a, b, c}) {
    covariance += (v - centroid) * (v - centroid).transpose() / 12.0;
  }
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : samples.points) mean += p / kSamples;
  Eigen::Matrix3d sample_covariance = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& p : samples.points) {
    sample_covariance += (p - mean) * (p - mean).transpose() / (kSamples - 1);
  }
  for (int k = 0; k < 3; ++k) {
    const double standard_error = std::sqrt(covariance(k, k) / kSamples);
    EXPECT_NEAR(mean[k], centroid[k], 5 * standard_error) << k;
  }
  // The sample covariance converges like 1/sqrt(n) too; 3% of the largest entry
  // is > 5 standard errors here.
  EXPECT_LT((sample_covariance - covariance).cwiseAbs().maxCoeff(),
            0.03 * covariance.cwiseAbs().maxCoeff());
}

TEST(SampleSurface, SamplesLieOnTheSurfaceWithFaceNormals) {
  const Eigen::Vector3d center(0.2, -0.1, 1.5);
  const double radius = 0.4;
  const TriangleMesh sphere = MakeIcosphere(center, radius, 3);
  const TriangleMesh box =
      MakeBoxMesh(Eigen::Vector3d(-1, 0, 2), Eigen::Vector3d(0.5, 0.3, 2.2));
  for (const TriangleMesh* mesh : {&sphere, &box}) {
    const MeshDistanceField field(*mesh);
    const SurfaceSamples samples = SampleSurface(*mesh, 5000, 3);
    ASSERT_EQ(samples.points.size(), 5000u);
    ASSERT_EQ(samples.normals.size(), 5000u);
    ASSERT_EQ(samples.faces.size(), 5000u);
    ASSERT_EQ(samples.barycentrics.size(), 5000u);
    for (int i = 0; i < samples.size(); ++i) {
      const int f = samples.faces[i];
      ASSERT_GE(f, 0);
      ASSERT_LT(f, mesh->num_faces());
      const Eigen::Vector3d& w = samples.barycentrics[i];
      EXPECT_GE(w.minCoeff(), 0.0);
      EXPECT_LE(w.maxCoeff(), 1.0);
      EXPECT_NEAR(w.sum(), 1.0, 1e-15);
      const Eigen::Vector3i& face = mesh->faces[f];
      const Eigen::Vector3d expected = w[0] * mesh->vertices[face[0]] +
                                       w[1] * mesh->vertices[face[1]] +
                                       w[2] * mesh->vertices[face[2]];
      EXPECT_LT((samples.points[i] - expected).norm(), 1e-15);
      EXPECT_LT(field.ClosestPoint(samples.points[i]).distance, 1e-12);
      // The normal is the unit normal of the sample's face (not interpolated).
      EXPECT_EQ(samples.normals[i], mesh->FaceNormal(f));
      EXPECT_NEAR(samples.normals[i].norm(), 1.0, 1e-15);
    }
  }
  // On the icosphere the face normals point outwards, and the samples lie
  // between the inscribed and the circumscribed spheres.
  const SurfaceSamples samples = SampleSurface(sphere, 2000, 5);
  for (int i = 0; i < samples.size(); ++i) {
    EXPECT_GT(samples.normals[i].dot(samples.points[i] - center), 0.0);
    EXPECT_LE((samples.points[i] - center).norm(), radius + 1e-12);
    EXPECT_GT((samples.points[i] - center).norm(), 0.97 * radius);
  }
}

TEST(SampleSurface, DeterministicForASeed) {
  const TriangleMesh sphere = MakeIcosphere(Eigen::Vector3d::Zero(), 1.0, 2);
  const SurfaceSamples first = SampleSurface(sphere, 1000, 123);
  const SurfaceSamples second = SampleSurface(sphere, 1000, 123);
  EXPECT_EQ(first.points, second.points);
  EXPECT_EQ(first.normals, second.normals);
  EXPECT_EQ(first.faces, second.faces);
  EXPECT_EQ(first.barycentrics, second.barycentrics);
  const SurfaceSamples other = SampleSurface(sphere, 1000, 124);
  int same = 0;
  for (int i = 0; i < 1000; ++i) same += other.points[i] == first.points[i];
  EXPECT_EQ(same, 0);
}

TEST(SampleSurface, ZeroAreaFacesAreNeverChosenAndEmptyInputs) {
  TriangleMesh mesh =
      MakeBoxMesh(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 1, 1));
  // A degenerate face (repeated corner) and a collinear one.
  mesh.vertices.emplace_back(2, 0, 0);
  mesh.vertices.emplace_back(3, 0, 0);
  const int degenerate = mesh.num_faces();
  mesh.faces.emplace_back(0, 0, 1);
  mesh.faces.emplace_back(1, 8, 9);
  const SurfaceSamples samples = SampleSurface(mesh, 20000, 9);
  for (const int f : samples.faces) EXPECT_LT(f, degenerate);

  EXPECT_EQ(SampleSurface(mesh, 0, 1).size(), 0);
  TriangleMesh flat;
  flat.vertices = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
  flat.faces = {{0, 1, 2}};
  EXPECT_THROW(SampleSurface(flat, 10, 1), InputError);
  EXPECT_THROW(SampleSurface(TriangleMesh(), 10, 1), InputError);
}

}  // namespace
}  // namespace pina
