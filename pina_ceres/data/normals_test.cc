#include "pina_ceres/data/normals.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "pina_ceres/geometry/camera.h"

namespace pina {
namespace {

constexpr double kPi = 3.14159265358979323846;

double AngleDegrees(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) *
         180.0 / kPi;
}

CameraIntrinsics SmallCamera() {
  CameraIntrinsics camera;
  camera.width = 160;
  camera.height = 120;
  camera.fx = camera.fy = 150.0;
  camera.cx = 79.5;
  camera.cy = 59.5;
  return camera;
}

// Ray-cast points of a tilted plane n.x = d seen by SmallCamera, depth noise
// `sigma`.
std::vector<Eigen::Vector3d> PlanePoints(const Eigen::Vector3d& normal,
                                         double offset,
                                         double sigma) {
  const CameraIntrinsics camera = SmallCamera();
  std::mt19937 random(3);
  std::normal_distribution<double> noise(0.0, sigma);
  std::vector<Eigen::Vector3d> points;
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const Eigen::Vector3d ray = camera.BackProject(u, v, 1.0);
      const double z = offset / normal.dot(ray);
      points.push_back(
          camera.BackProject(u, v, z + (sigma > 0 ? noise(random) : 0.0)));
    }
  }
  return points;
}

// Ray-cast points of the visible side of a sphere.
std::vector<Eigen::Vector3d> SpherePoints(const Eigen::Vector3d& center,
                                          double radius,
                                          double sigma) {
  const CameraIntrinsics camera = SmallCamera();
  std::mt19937 random(5);
  std::normal_distribution<double> noise(0.0, sigma);
  std::vector<Eigen::Vector3d> points;
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const Eigen::Vector3d ray = camera.BackProject(u, v, 1.0);
      const double a = ray.squaredNorm();
      const double b = -2.0 * ray.dot(center);
      const double c = center.squaredNorm() - radius * radius;
      const double discriminant = b * b - 4 * a * c;
      if (discriminant < 0) continue;
      const double z = (-b - std::sqrt(discriminant)) / (2 * a);
      points.push_back(
          camera.BackProject(u, v, z + (sigma > 0 ? noise(random) : 0.0)));
    }
  }
  return points;
}

struct ErrorStats {
  double mean = 0;
  double max = 0;
};

template <typename TrueNormal>
ErrorStats NormalErrors(const std::vector<Eigen::Vector3d>& points,
                        const std::vector<Eigen::Vector3d>& normals,
                        const TrueNormal& true_normal) {
  ErrorStats stats;
  for (size_t i = 0; i < points.size(); ++i) {
    const double error = AngleDegrees(normals[i], true_normal(points[i]));
    stats.mean += error / points.size();
    stats.max = std::max(stats.max, error);
  }
  return stats;
}

TEST(Normals, TiltedPlaneWithinTwoDegreesAndFacingTheCamera) {
  // The plane faces the camera (normal has negative z): dot(n, -p) > 0 for its
  // points.
  const Eigen::Vector3d plane_normal =
      Eigen::Vector3d(0.3, -0.2, -1.0).normalized();
  for (const double sigma : {0.0, 0.0005}) {
    const std::vector<Eigen::Vector3d> points =
        PlanePoints(plane_normal, -1.5, sigma);
    std::vector<Eigen::Vector3d> normals;
    std::vector<float> confidence;
    NormalEstimationOptions options;
    options.num_neighbors = 20;
    EstimateNormals(points, options, &normals, &confidence);
    ASSERT_EQ(normals.size(), points.size());
    ASSERT_EQ(confidence.size(), points.size());
    const ErrorStats errors = NormalErrors(
        points, normals, [&](const Eigen::Vector3d&) { return plane_normal; });
    EXPECT_LT(errors.max, sigma == 0 ? 0.01 : 5.0) << "sigma " << sigma;
    EXPECT_LT(errors.mean, sigma == 0 ? 0.01 : 2.0) << "sigma " << sigma;
    for (size_t i = 0; i < points.size(); ++i) {
      ASSERT_GT(normals[i].dot(-points[i]), 0.0) << i;
      ASSERT_NEAR(normals[i].norm(), 1.0, 1e-9);
      ASSERT_GE(confidence[i], 0.0f);
      ASSERT_LE(confidence[i], 1.0f);
      if (sigma == 0) {
        ASSERT_GT(confidence[i], 0.99f);
      }
    }
  }
}

TEST(Normals, SphereWithinTwoDegrees) {
  const Eigen::Vector3d center(0.05, -0.03, 1.2);
  const double radius = 0.35;
  for (const double sigma : {0.0, 0.0003}) {
    const std::vector<Eigen::Vector3d> points =
        SpherePoints(center, radius, sigma);
    ASSERT_GT(points.size(), 5000u);
    std::vector<Eigen::Vector3d> normals;
    std::vector<float> confidence;
    EstimateNormals(points, NormalEstimationOptions(), &normals, &confidence);
    // The visible side faces the camera, so the outward normal is the oriented
    // one.
    const auto outward = [&](const Eigen::Vector3d& p) {
      return Eigen::Vector3d(p - center);
    };
    const ErrorStats errors = NormalErrors(points, normals, outward);
    EXPECT_LT(errors.mean, 2.0) << "sigma " << sigma;
    if (sigma == 0) {
      // Every point off the silhouette (viewing angle below 75 degrees) is
      // within 2 degrees; grazing points have one-sided, stretched
      // neighbourhoods.
      double max_error = 0;
      for (size_t i = 0; i < points.size(); ++i) {
        if (AngleDegrees(-points[i], outward(points[i])) > 75.0) continue;
        max_error =
            std::max(max_error, AngleDegrees(normals[i], outward(points[i])));
      }
      EXPECT_LT(max_error, 2.0);
      EXPECT_LT(errors.max, 10.0);
    }
  }
}

TEST(Normals, OrientationFollowsTheViewpoint) {
  const Eigen::Vector3d plane_normal(0, 0, -1);
  const std::vector<Eigen::Vector3d> points =
      PlanePoints(plane_normal, -2.0, 0.0);
  NormalEstimationOptions options;
  options.viewpoint = Eigen::Vector3d(0, 0, 5);  // Behind the plane.
  std::vector<Eigen::Vector3d> normals;
  std::vector<float> confidence;
  EstimateNormals(points, options, &normals, &confidence);
  for (const Eigen::Vector3d& n : normals) ASSERT_GT(n.z(), 0.999);
}

TEST(Normals, ConfidenceSeparatesPlanesFromIsotropicNoise) {
  std::mt19937 random(11);
  std::normal_distribution<double> gaussian(0.0, 1.0);
  std::vector<Eigen::Vector3d> blob(4000);
  for (Eigen::Vector3d& p : blob) {
    p = Eigen::Vector3d(gaussian(random), gaussian(random), gaussian(random)) *
            0.01 +
        Eigen::Vector3d(0, 0, 1);
  }
  std::vector<Eigen::Vector3d> normals;
  std::vector<float> confidence;
  EstimateNormals(blob, NormalEstimationOptions(), &normals, &confidence);
  double mean_confidence = 0;
  for (const float c : confidence) mean_confidence += c / confidence.size();
  EXPECT_LT(mean_confidence, 0.7);

  // One neighbourhood: exact plane -> 1, collinear points -> 0.
  Eigen::Vector3d normal;
  float plane_confidence = 0;
  NormalFromNeighborhood(
      {{0, 0, 1}, {0.01, 0, 1}, {0, 0.01, 1}, {0.01, 0.01, 1}},
      &normal,
      &plane_confidence);
  EXPECT_NEAR(std::abs(normal.z()), 1.0, 1e-9);
  EXPECT_NEAR(plane_confidence, 1.0f, 1e-6);
  float line_confidence = 1;
  NormalFromNeighborhood(
      {{0, 0, 1}, {0.01, 0, 1}, {0.02, 0, 1}}, &normal, &line_confidence);
  EXPECT_EQ(line_confidence, 0.0f);
}

TEST(Normals, HandlesTinyClouds) {
  std::vector<Eigen::Vector3d> normals;
  std::vector<float> confidence;
  EstimateNormals({}, NormalEstimationOptions(), &normals, &confidence);
  EXPECT_TRUE(normals.empty());
  EstimateNormals({{0, 0, 1}, {0.01, 0, 1}},
                  NormalEstimationOptions(),
                  &normals,
                  &confidence);
  ASSERT_EQ(normals.size(), 2u);
  EXPECT_EQ(confidence[0], 0.0f);
}

}  // namespace
}  // namespace pina
