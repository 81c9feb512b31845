#include "pina_ceres/init/body_fit_residuals.h"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/synth/synthetic_sequence.h"
#include "tests/test_util.h"

namespace pina {
namespace {

const BodyModel& Body() {
  static const BodyModel body = MakeDefaultBody();
  return body;
}

const CameraIntrinsics kCamera{160, 144, 126.0, 126.0, 79.5, 71.5};

Eigen::Isometry3d CamFromWorld() {
  return SyntheticCamFromWorld(SyntheticSequenceOptions());
}

// A walking-like pose in front of the camera, random shape.
struct Blocks {
  PoseVector pose = RandomMatrix(kNumPoseParameters, 1, 0.2, 21);
  Eigen::Vector3d translation = Eigen::Vector3d(0.05, -0.1, 0.1);
  BetasVector betas = RandomMatrix(kFitBetas, 1, 0.8, 22);
  std::vector<double*> pointers() {
    return {pose.data(), translation.data(), betas.data()};
  }
};

TEST(PointDistanceCost, JacobiansMatchCentralDifferences) {
  const BodyFitModel model(Body());
  Blocks blocks;
  const Eigen::Vector3i face = Body().faces.row(777).transpose();
  const BodyPoint point =
      BodyPoint::OnTriangle(model, face, Eigen::Vector3d(0.3, 0.3, 0.4));
  const Eigen::Vector3d target(0.2, 0.1, 0.3);
  const Eigen::Vector3d normal(0.3, -0.2, 0.9);
  // Point-to-plane (one residual) on both sides of the plane (the outside
  // weight changes the slope) and the three-residual form.
  for (double side : {1.0, -1.0}) {
    const PointDistanceCost plane(model,
                                  nullptr,
                                  0,
                                  point,
                                  target + side * normal,
                                  normal,
                                  0.0,
                                  2.0,
                                  0.3);
    EXPECT_EQ(plane.num_residuals(), 1);
    ExpectJacobiansMatchCentralDifferences(
        plane, blocks.pointers(), 1e-6, 1e-6);
  }
  const PointDistanceCost full(
      model, nullptr, 0, point, target, normal, 0.3, 2.0);
  EXPECT_EQ(full.num_residuals(), 3);
  ExpectJacobiansMatchCentralDifferences(full, blocks.pointers(), 1e-6, 1e-6);
}

TEST(PointDistanceCost, OutsideWeightScalesPointsOutsideTheBody) {
  const BodyFitModel model(Body());
  Blocks blocks;
  const BodyPoint point = BodyPoint::Vertex(model, 100);
  BodyState state;
  ComputeBodyState(model,
                   blocks.pose.data(),
                   blocks.translation.data(),
                   blocks.betas.data(),
                   false,
                   &state);
  Eigen::Vector3d q;
  point.Evaluate(state, &q, nullptr);
  const Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  const double* parameters[] = {
      blocks.pose.data(), blocks.translation.data(), blocks.betas.data()};
  double outside = 0, inside = 0;
  PointDistanceCost(
      model, nullptr, 0, point, q + 0.05 * normal, normal, 0.0, 1.0, 0.25)
      .Evaluate(parameters, &outside, nullptr);
  PointDistanceCost(
      model, nullptr, 0, point, q - 0.05 * normal, normal, 0.0, 1.0, 0.25)
      .Evaluate(parameters, &inside, nullptr);
  EXPECT_NEAR(outside, -0.25 * 0.05, 1e-12);
  EXPECT_NEAR(inside, 0.05, 1e-12);
}

// A rectangle mask: the distance map is the Euclidean distance to it.
Image<uint8_t> RectangleMask() {
  Image<uint8_t> mask(kCamera.width, kCamera.height);
  for (int y = 40; y < 100; ++y) {
    for (int x = 60; x < 90; ++x) mask.at(x, y) = 255;
  }
  return mask;
}

TEST(MaskDistanceMap, IsTheDistanceToTheMaskWithItsGradient) {
  const MaskDistanceMap map(RectangleMask());
  EXPECT_EQ(map.Sample(70, 50), 0.0);
  EXPECT_NEAR(map.Sample(30, 50), 30.0, 1e-3);
  EXPECT_NEAR(map.Sample(95, 105), std::hypot(6.0, 6.0), 0.05);
  // Beyond the image border the distance keeps growing with slope 1.
  EXPECT_NEAR(map.Sample(-5, 50), 65.0, 1e-3);
  // The gradient against central differences inside the image and beyond
  // each border (where the slope outside the image takes over).
  const double h = 1e-5;
  for (const Eigen::Vector2d& point :
       {Eigen::Vector2d(30.3, 50.6),
        Eigen::Vector2d(-5.3, 50.6),
        Eigen::Vector2d(70.2, -4.7),
        Eigen::Vector2d(kCamera.width + 3.4, kCamera.height + 2.2)}) {
    const double u = point.x(), v = point.y();
    Eigen::Vector2d gradient;
    map.Sample(u, v, &gradient);
    EXPECT_NEAR(gradient.x(),
                (map.Sample(u + h, v) - map.Sample(u - h, v)) / (2 * h),
                1e-4)
        << u << ", " << v;
    EXPECT_NEAR(gradient.y(),
                (map.Sample(u, v + h) - map.Sample(u, v - h)) / (2 * h),
                1e-4)
        << u << ", " << v;
  }
  Eigen::Vector2d gradient;
  map.Sample(30.3, 50.6, &gradient);
  EXPECT_NEAR(gradient.x(), -1.0, 1e-3);
  Image<uint8_t> empty(8, 8);
  EXPECT_NE(InputErrorMessage([&] {
              MaskDistanceMap bad(empty);
            }).find("mask is empty"),
            std::string::npos);
}

TEST(SilhouetteCost, JacobiansMatchCentralDifferencesOutsideTheMask) {
  const BodyFitModel model(Body());
  Blocks blocks;
  const MaskDistanceMap map(RectangleMask());
  // Some of these vertices project outside the narrow rectangle.
  int outside_count = 0;
  for (int v : {0, 2000, 5000, 9000}) {
    const SilhouetteCost cost(model,
                              nullptr,
                              0,
                              BodyPoint::Vertex(model, v),
                              &map,
                              kCamera,
                              CamFromWorld(),
                              0.01);
    double residual = 0;
    const double* parameters[] = {
        blocks.pose.data(), blocks.translation.data(), blocks.betas.data()};
    ASSERT_TRUE(cost.Evaluate(parameters, &residual, nullptr));
    if (residual <= 0.01) continue;  // Inside the mask: flat.
    ++outside_count;
    ExpectJacobiansMatchCentralDifferences(cost, blocks.pointers(), 1e-7, 1e-4);
  }
  EXPECT_GE(outside_count, 1);
}

TEST(KeypointCost, ResidualIsTheReprojectionErrorAndJacobiansMatch) {
  const BodyFitModel model(Body());
  Blocks blocks;
  const Eigen::Vector2d keypoint(70.0, 60.0);
  for (const BodyPoint& point : {BodyPoint::JointMix({{1, 0.5}, {2, 0.5}}),
                                 BodyPoint::JointMix({{21, 1.0}}),
                                 BodyPoint::Vertex(model, 3000)}) {
    const KeypointCost cost(
        model, nullptr, 0, point, keypoint, kCamera, CamFromWorld(), 0.7);
    ExpectJacobiansMatchCentralDifferences(cost, blocks.pointers(), 1e-6, 1e-6);
    BodyState state;
    ComputeBodyState(model,
                     blocks.pose.data(),
                     blocks.translation.data(),
                     blocks.betas.data(),
                     false,
                     &state);
    Eigen::Vector3d q;
    point.Evaluate(state, &q, nullptr);
    const Eigen::Vector2d expected =
        0.7 * (kCamera.Project(CamFromWorld() * q) - keypoint);
    Eigen::Vector2d residual;
    const double* parameters[] = {
        blocks.pose.data(), blocks.translation.data(), blocks.betas.data()};
    ASSERT_TRUE(cost.Evaluate(parameters, residual.data(), nullptr));
    EXPECT_LT((residual - expected).norm(), 1e-9);
  }
}

// Inside a solve the costs read the cache; the result must be the same.
TEST(BodyPointCost, CachedStateGivesTheSameResidualsAndJacobians) {
  const BodyFitModel model(Body());
  Blocks blocks;
  BodyStateCache cache(model);
  const int frame = cache.AddFrame(
      blocks.pose.data(), blocks.translation.data(), blocks.betas.data());
  cache.PrepareForEvaluation(true, true);
  const Eigen::Vector2d keypoint(70.0, 60.0);
  const KeypointCost cached(model,
                            &cache,
                            frame,
                            BodyPoint::JointMix({{18, 1.0}}),
                            keypoint,
                            kCamera,
                            CamFromWorld(),
                            1.0);
  const KeypointCost direct(model,
                            nullptr,
                            0,
                            BodyPoint::JointMix({{18, 1.0}}),
                            keypoint,
                            kCamera,
                            CamFromWorld(),
                            1.0);
  const double* parameters[] = {
      blocks.pose.data(), blocks.translation.data(), blocks.betas.data()};
  Eigen::Vector2d r1, r2;
  Eigen::Matrix<double, 2, kNumPoseParameters, Eigen::RowMajor> j1, j2;
  Eigen::Matrix<double, 2, 3, Eigen::RowMajor> t1, t2;
  Eigen::Matrix<double, 2, kFitBetas, Eigen::RowMajor> b1, b2;
  double* jac1[] = {j1.data(), t1.data(), b1.data()};
  double* jac2[] = {j2.data(), t2.data(), b2.data()};
  ASSERT_TRUE(cached.Evaluate(parameters, r1.data(), jac1));
  ASSERT_TRUE(direct.Evaluate(parameters, r2.data(), jac2));
  EXPECT_LT((r1 - r2).norm(), 1e-12);
  EXPECT_LT((j1 - j2).norm(), 1e-10);
  EXPECT_LT((b1 - b2).norm(), 1e-10);
  // A moved block no longer matches the cache: the cost computes its own
  // state instead of using a stale one.
  blocks.pose[3 * 16 + 2] += 0.2;
  ASSERT_TRUE(cached.Evaluate(parameters, r1.data(), nullptr));
  ASSERT_TRUE(direct.Evaluate(parameters, r2.data(), nullptr));
  EXPECT_LT((r1 - r2).norm(), 1e-12);
}

}  // namespace
}  // namespace pina
