// Known answers of the metrics: identical meshes, concentric and shifted
// spheres (analytic volumes, the analytic distribution of the near-surface
// points, |r1 - r2| Chamfer), a box against a rotated copy (IoU 1 / sqrt(2)
// and an exact point-in-box check of the winding-number classification),
// input errors, and determinism.
#include "pina_ceres/eval/mesh_metrics.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "pina_ceres/eval/winding_number.h"
#include "pina_ceres/util/parallel.h"
#include "tests/test_util.h"

namespace pina {
namespace {

constexpr double kPi = 3.14159265358979323846;

MeshMetricsOptions FewSamples(int num_samples = 20000) {
  MeshMetricsOptions options;
  options.num_samples = num_samples;
  return options;
}

MeshMetricsOptions UniformOnly(int num_samples) {
  MeshMetricsOptions options = FewSamples(num_samples);
  options.near_surface_fraction = 0.0;
  return options;
}

// Volume enclosed by a closed, outward-oriented mesh (divergence theorem).
double MeshVolume(const TriangleMesh& mesh) {
  double volume = 0;
  for (const Eigen::Vector3i& f : mesh.faces) {
    volume += mesh.vertices[f[0]].dot(
                  mesh.vertices[f[1]].cross(mesh.vertices[f[2]])) /
              6.0;
  }
  return volume;
}

// Radius of the ball with the mesh's volume.
double EquivalentRadius(const TriangleMesh& mesh) {
  return std::cbrt(3.0 * MeshVolume(mesh) / (4.0 * kPi));
}

// P(|m e + sigma z| < radius) for a unit vector e and z ~ N(0, I_3): the
// integral of the noncentral chi (3 degrees of freedom) density
// rho / (m sigma sqrt(2 pi)) (exp(-(rho - m)^2 / 2 sigma^2) -
// exp(-(rho + m)^2 / 2 sigma^2)), by Simpson's rule.
double ProbabilityWithinRadius(double m, double sigma, double radius) {
  const int steps = 4000;
  const double h = radius / steps;
  auto density = [&](double rho) {
    return rho / (m * sigma * std::sqrt(2 * kPi)) *
           (std::exp(-(rho - m) * (rho - m) / (2 * sigma * sigma)) -
            std::exp(-(rho + m) * (rho + m) / (2 * sigma * sigma)));
  };
  double sum = density(0) + density(radius);
  for (int i = 1; i < steps; ++i) {
    sum += (i % 2 == 1 ? 4 : 2) * density(i * h);
  }
  return sum * h / 3;
}

TriangleMesh Transformed(const TriangleMesh& mesh,
                         const Eigen::Matrix3d& rotation,
                         const Eigen::Vector3d& translation) {
  TriangleMesh result = mesh;
  for (Eigen::Vector3d& v : result.vertices) v = rotation * v + translation;
  return result;
}

TEST(MeshMetrics, IdenticalMeshesAtTheDefaultSampleCount) {
  // About the size of the default body (20k triangles), default options.
  const TriangleMesh sphere =
      MakeIcosphere(Eigen::Vector3d(0.1, 0.9, 0), 0.5, 5);
  const MeshMetrics metrics = EvaluateMeshes(sphere, sphere);
  EXPECT_EQ(metrics.iou, 1.0);
  EXPECT_EQ(metrics.volume_iou, 1.0);
  EXPECT_LT(metrics.chamfer_l2_cm, 1e-9);
  EXPECT_GT(metrics.normal_consistency, 1.0 - 1e-9);
  EXPECT_LE(metrics.normal_consistency, 1.0 + 1e-12);
}

TEST(MeshMetrics, ConcentricSpheres) {
  const TriangleMesh gt = MakeIcosphere(Eigen::Vector3d::Zero(), 1.0, 4);
  const TriangleMesh pred = MakeIcosphere(Eigen::Vector3d::Zero(), 1.1, 4);
  // Plain volume ratio (uniform points only): (1 / 1.1)^3.
  EXPECT_NEAR(VolumetricIoU(pred, gt, UniformOnly(100000)),
              std::pow(1.0 / 1.1, 3),
              0.01);
  // Chamfer |r1 - r2| = 0.1 m = 10 cm both ways, normals parallel.
  const MeshMetrics metrics = EvaluateMeshes(pred, gt, FewSamples());
  EXPECT_NEAR(metrics.chamfer_pred_to_gt_cm, 10.0, 0.1);
  EXPECT_NEAR(metrics.chamfer_gt_to_pred_cm, 10.0, 0.1);
  EXPECT_NEAR(metrics.chamfer_l2_cm, 10.0, 0.1);
  EXPECT_GT(metrics.normal_consistency, 0.995);
  // Swapping the meshes swaps the directed halves.
  const MeshMetrics swapped = EvaluateMeshes(gt, pred, FewSamples());
  EXPECT_NEAR(swapped.chamfer_l2_cm, metrics.chamfer_l2_cm, 0.05);
}

TEST(MeshMetrics, NearSurfacePointsFollowTheirAnalyticDistribution) {
  // The default mix (half near the GT surface): the expected IoU of two
  // concentric spheres is known in closed form from the volumes and the
  // noncentral chi distribution of the near-surface points' radii.
  const TriangleMesh gt = MakeIcosphere(Eigen::Vector3d::Zero(), 1.0, 4);
  const TriangleMesh pred = MakeIcosphere(Eigen::Vector3d::Zero(), 1.03, 4);
  MeshMetricsOptions options = FewSamples(100000);
  options.near_surface_sigma = 0.05;
  const double gt_radius = EquivalentRadius(gt);
  const double pred_radius = EquivalentRadius(pred);
  // The padded box: the joint box [-1.03, 1.03]^3 plus 10% of its side.
  const double half_side = 1.03 + options.box_padding * 2.06;
  const double box_volume = std::pow(2 * half_side, 3);
  const double uniform_inside_gt = MeshVolume(gt) / box_volume;
  const double uniform_inside_pred = MeshVolume(pred) / box_volume;
  const double near_inside_gt =
      ProbabilityWithinRadius(gt_radius, options.near_surface_sigma, gt_radius);
  const double near_inside_pred = ProbabilityWithinRadius(
      gt_radius, options.near_surface_sigma, pred_radius);
  ASSERT_GT(near_inside_pred, near_inside_gt + 0.1);  // The test has power.
  const double expected = (uniform_inside_gt + near_inside_gt) /
                          (uniform_inside_pred + near_inside_pred);
  const double plain_ratio = std::pow(gt_radius / pred_radius, 3);
  ASSERT_GT(plain_ratio - expected, 0.05);
  EXPECT_NEAR(VolumetricIoU(pred, gt, options), expected, 0.01);
  // The uniform half alone estimates the plain volume ratio.
  const MeshMetrics metrics = EvaluateMeshes(pred, gt, options);
  EXPECT_EQ(metrics.iou, VolumetricIoU(pred, gt, options));
  EXPECT_NEAR(metrics.volume_iou, plain_ratio, 0.015);
}

TEST(MeshMetrics, ShiftedSpheres) {
  const double radius = 1.0, shift = 0.5;
  const TriangleMesh gt = MakeIcosphere(Eigen::Vector3d::Zero(), radius, 4);
  const TriangleMesh pred =
      MakeIcosphere(Eigen::Vector3d(shift, 0, 0), radius, 4);
  // Lens volume of two balls of radius r at distance d:
  // pi (4 r + d) (2 r - d)^2 / 12.
  const double ball = 4.0 / 3.0 * kPi * std::pow(radius, 3);
  const double lens =
      kPi * (4 * radius + shift) * std::pow(2 * radius - shift, 2) / 12.0;
  EXPECT_NEAR(VolumetricIoU(pred, gt, UniformOnly(100000)),
              lens / (2 * ball - lens),
              0.01);
  const MeshMetrics metrics = EvaluateMeshes(pred, gt, FewSamples());
  // Each directed Chamfer lies between 0 and the shift (50 cm), and the
  // normals disagree where the surfaces are far apart.
  EXPECT_GT(metrics.chamfer_l2_cm, 5.0);
  EXPECT_LT(metrics.chamfer_l2_cm, 50.0);
  EXPECT_NEAR(
      metrics.chamfer_pred_to_gt_cm, metrics.chamfer_gt_to_pred_cm, 0.5);
  EXPECT_LT(metrics.normal_consistency, 0.99);
  EXPECT_GT(metrics.normal_consistency, 0.5);
}

TEST(MeshMetrics, BoxAgainstRotatedBox) {
  // The cube [-1, 1]^3 and its copy turned 45 degrees about z intersect in a
  // regular octagonal prism: IoU = 8 (sqrt 2 - 1) / (8 - 8 (sqrt 2 - 1)) =
  // 1 / sqrt 2.
  const TriangleMesh gt =
      MakeBoxMesh(Eigen::Vector3d::Constant(-1), Eigen::Vector3d::Constant(1));
  const Eigen::Matrix3d rotation =
      Eigen::AngleAxisd(kPi / 4, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const TriangleMesh pred = Transformed(gt, rotation, Eigen::Vector3d::Zero());
  EXPECT_NEAR(
      VolumetricIoU(pred, gt, UniformOnly(100000)), 1.0 / std::sqrt(2.0), 0.01);
  // With the default point mix, the winding numbers classify every point as
  // the exact point-in-box test does (ties are on the faces only).
  const MeshMetricsOptions options = FewSamples(50000);
  const std::vector<Eigen::Vector3d> points =
      IoUSamplePoints(pred, gt, options).points;
  ASSERT_EQ(points.size(), 50000u);
  std::vector<uint8_t> inside_gt(points.size()), inside_pred(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    inside_gt[i] = (points[i].cwiseAbs().array() < 1.0).all();
    inside_pred[i] =
        ((rotation.transpose() * points[i]).cwiseAbs().array() < 1.0).all();
  }
  const std::vector<uint8_t> winding_gt =
      FastWindingNumber(gt).InsideFlags(points);
  const std::vector<uint8_t> winding_pred =
      FastWindingNumber(pred).InsideFlags(points);
  int mismatches = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    mismatches += winding_gt[i] != inside_gt[i];
    mismatches += winding_pred[i] != inside_pred[i];
  }
  EXPECT_EQ(mismatches, 0);
  EXPECT_NEAR(VolumetricIoU(pred, gt, options),
              IoUOfInsideFlags(inside_pred, inside_gt),
              1e-12);
  // The near-surface half sits on the GT's faces, so the mix is stricter
  // than the volume ratio.
  EXPECT_LT(IoUOfInsideFlags(inside_pred, inside_gt), 1.0 / std::sqrt(2.0));
}

TEST(MeshMetrics, HoleInThePredictionBarelyChangesTheIoU) {
  // A prediction with a small hole (a few triangles missing) still encloses
  // its volume for the winding number (w stays near 1 inside, except right
  // at the hole).
  const TriangleMesh gt = MakeIcosphere(Eigen::Vector3d::Zero(), 1.0, 4);
  TriangleMesh holed = gt;
  holed.faces.erase(holed.faces.begin(), holed.faces.begin() + 10);
  const double iou = VolumetricIoU(holed, gt, FewSamples());
  EXPECT_GT(iou, 0.995);
}

TEST(MeshMetrics, SampleCountSeedAndThreadsAreHonoured) {
  const TriangleMesh gt = MakeIcosphere(Eigen::Vector3d::Zero(), 1.0, 3);
  const TriangleMesh pred = MakeIcosphere(Eigen::Vector3d(0.2, 0, 0), 1.0, 3);
  const MeshMetrics first = EvaluateMeshes(pred, gt, FewSamples(5000));
  const MeshMetrics again = EvaluateMeshes(pred, gt, FewSamples(5000));
  EXPECT_EQ(first.iou, again.iou);
  EXPECT_EQ(first.chamfer_l2_cm, again.chamfer_l2_cm);
  EXPECT_EQ(first.normal_consistency, again.normal_consistency);
  const int threads = NumThreads();
  SetNumThreads(1);
  const MeshMetrics serial = EvaluateMeshes(pred, gt, FewSamples(5000));
  SetNumThreads(threads);
  EXPECT_EQ(first.iou, serial.iou);
  EXPECT_EQ(first.chamfer_l2_cm, serial.chamfer_l2_cm);
  EXPECT_EQ(first.normal_consistency, serial.normal_consistency);
  MeshMetricsOptions other_seed = FewSamples(5000);
  other_seed.seed = 2;
  EXPECT_NE(EvaluateMeshes(pred, gt, other_seed).chamfer_l2_cm,
            first.chamfer_l2_cm);
  const IoUSamples samples = IoUSamplePoints(pred, gt, FewSamples(1234));
  EXPECT_EQ(samples.points.size(), 1234u);
  ASSERT_EQ(samples.uniform.size(), 1234u);
  EXPECT_EQ(std::count(samples.uniform.begin(), samples.uniform.end(), 1), 617);
}

void ExpectSameMetrics(const MeshMetrics& a, const MeshMetrics& b) {
  EXPECT_EQ(a.iou, b.iou);
  EXPECT_EQ(a.volume_iou, b.volume_iou);
  EXPECT_EQ(a.chamfer_pred_to_gt_cm, b.chamfer_pred_to_gt_cm);
  EXPECT_EQ(a.chamfer_gt_to_pred_cm, b.chamfer_gt_to_pred_cm);
  EXPECT_EQ(a.normal_consistency_pred_to_gt, b.normal_consistency_pred_to_gt);
  EXPECT_EQ(a.normal_consistency_gt_to_pred, b.normal_consistency_gt_to_pred);
}

TEST(MeshMetrics, PreparedGroundTruthServesManyPredictions) {
  // A ground truth with a zero-area triangle (removed by the preparation).
  TriangleMesh gt = MakeIcosphere(Eigen::Vector3d::Zero(), 1.0, 3);
  gt.vertices.push_back(Eigen::Vector3d(0, 0, 1));
  gt.faces.push_back(Eigen::Vector3i(0, 0, gt.num_vertices() - 1));
  const TriangleMesh near = MakeIcosphere(Eigen::Vector3d(0.2, 0, 0), 1.0, 3);
  const TriangleMesh far = MakeIcosphere(Eigen::Vector3d(0, 0.5, 0), 0.7, 2);
  const MeshMetricsOptions options = FewSamples(5000);
  const PreparedMesh prepared(gt, options);
  EXPECT_EQ(prepared.options().num_samples, 5000);
  // Scored in turn against one preparation, each prediction gets what a
  // fresh evaluation gives it: the preparation keeps no state between them.
  const MeshMetrics near_first = EvaluateMeshes(near, prepared);
  const MeshMetrics far_metrics = EvaluateMeshes(far, prepared);
  const MeshMetrics near_again = EvaluateMeshes(near, prepared);
  ExpectSameMetrics(near_first, EvaluateMeshes(near, gt, options));
  ExpectSameMetrics(far_metrics, EvaluateMeshes(far, gt, options));
  ExpectSameMetrics(near_again, near_first);
  EXPECT_LT(far_metrics.iou, near_first.iou);
  // A moved preparation still works.
  const PreparedMesh moved = PreparedMesh(gt, options);
  ExpectSameMetrics(EvaluateMeshes(far, moved), far_metrics);
  // Errors name the mesh.
  EXPECT_EQ(InputErrorMessage(
                [&] { PreparedMesh(TriangleMesh{}, options, "gt.ply"); }),
            "gt.ply: the mesh has no triangles");
  EXPECT_EQ(
      InputErrorMessage([&] { EvaluateMeshes(TriangleMesh{}, prepared); }),
      "predicted mesh: the mesh has no triangles");
}

TEST(MeshMetrics, RejectsMeshesWithoutArea) {
  const TriangleMesh sphere = MakeIcosphere(Eigen::Vector3d::Zero(), 1.0, 1);
  EXPECT_EQ(InputErrorMessage([&] { EvaluateMeshes(TriangleMesh{}, sphere); }),
            "predicted mesh: the mesh has no triangles");
  TriangleMesh flat;
  flat.vertices = {Eigen::Vector3d::Zero(),
                   Eigen::Vector3d::UnitX(),
                   2 * Eigen::Vector3d::UnitX()};
  flat.faces = {Eigen::Vector3i(0, 1, 2)};
  EXPECT_EQ(InputErrorMessage([&] { EvaluateMeshes(sphere, flat); }),
            "ground-truth mesh: every triangle of the mesh has zero area");
  TriangleMesh bad_index = sphere;
  bad_index.faces[0][1] = 1000;
  EXPECT_NE(InputErrorMessage([&] {
              CheckEvaluableMesh(bad_index, "x.ply");
            }).find("x.ply: face 0 uses vertex 1000"),
            std::string::npos);
  MeshMetricsOptions no_samples;
  no_samples.num_samples = 0;
  EXPECT_NE(
      InputErrorMessage([&] { EvaluateMeshes(sphere, sphere, no_samples); }),
      "");
}

}  // namespace
}  // namespace pina
