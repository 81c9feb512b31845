#include "pina_ceres/eval/mesh_metrics.h"

#include <glog/logging.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "pina_ceres/eval/winding_number.h"
#include "pina_ceres/geometry/mesh_distance.h"
#include "pina_ceres/geometry/surface_sampling.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/parallel.h"
#include "pina_ceres/util/random.h"

namespace pina {
namespace {

constexpr int kQueryBlock = 256;

// The independent random streams of one evaluation, each seeded from the
// user's seed and its id (SplitMix64), so changing one sample count does not
// shift the others.
enum Stream : uint64_t {
  kPredSurfaceStream = 1,
  kGtSurfaceStream = 2,
  kNearSurfaceStream = 3,
  kNearOffsetStream = 4,
  kUniformStream = 5,
};

uint64_t StreamSeed(uint64_t seed, Stream stream) {
  uint64_t z = seed + 0x9E3779B97F4A7C15ull * (static_cast<uint64_t>(stream));
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// Three standard normal values (util/random.h: portable).
Eigen::Vector3d Gaussian3(std::mt19937_64* rng) {
  const std::pair<double, double> first = StandardNormalPair(rng);
  const std::pair<double, double> second = StandardNormalPair(rng);
  return Eigen::Vector3d(first.first, first.second, second.first);
}

// The mesh without zero-area triangles (they bound no volume, have no normal
// and would only produce ties in the closest-point search).
TriangleMesh WithoutDegenerateFaces(const TriangleMesh& mesh) {
  TriangleMesh clean;
  clean.vertices = mesh.vertices;
  for (int f = 0; f < mesh.num_faces(); ++f) {
    if (mesh.FaceArea(f) > 0) clean.faces.push_back(mesh.faces[f]);
  }
  return clean;
}

void JointBox(const TriangleMesh& a,
              const TriangleMesh& b,
              Eigen::Vector3d* lo,
              Eigen::Vector3d* hi) {
  Eigen::Vector3d a_lo, a_hi, b_lo, b_hi;
  a.BoundingBox(&a_lo, &a_hi);
  b.BoundingBox(&b_lo, &b_hi);
  *lo = a_lo.cwiseMin(b_lo);
  *hi = a_hi.cwiseMax(b_hi);
}

struct DirectedResult {
  double mean_distance = 0;
  double mean_abs_cos = 0;
};

// Mean distance and mean |cos| of the normals from `samples` to the surface
// of `field` (built on `target`, whose unit face normals are
// `target_normals`).
DirectedResult Directed(const SurfaceSamples& samples,
                        const MeshDistanceField& field,
                        const std::vector<Eigen::Vector3d>& target_normals) {
  const int64_t count = samples.size();
  std::vector<double> distance(count), abs_cos(count);
  ParallelFor(0, (count + kQueryBlock - 1) / kQueryBlock, [&](int64_t block) {
    const int64_t end = std::min(count, (block + 1) * kQueryBlock);
    for (int64_t i = block * kQueryBlock; i < end; ++i) {
      const MeshDistanceField::Closest closest =
          field.ClosestPoint(samples.points[i]);
      distance[i] = closest.distance;
      abs_cos[i] =
          std::abs(samples.normals[i].dot(target_normals[closest.face]));
    }
  });
  // Summed in order, so the result does not depend on the thread count.
  DirectedResult result;
  for (int64_t i = 0; i < count; ++i) {
    result.mean_distance += distance[i];
    result.mean_abs_cos += abs_cos[i];
  }
  result.mean_distance /= count;
  result.mean_abs_cos /= count;
  return result;
}

std::vector<Eigen::Vector3d> FaceNormals(const TriangleMesh& mesh) {
  std::vector<Eigen::Vector3d> normals(mesh.num_faces());
  for (int f = 0; f < mesh.num_faces(); ++f) normals[f] = mesh.FaceNormal(f);
  return normals;
}

void CheckOptions(const MeshMetricsOptions& options) {
  PINA_INPUT_CHECK(options.num_samples > 0,
                   "the number of samples must be positive, got ",
                   options.num_samples);
  PINA_INPUT_CHECK(
      options.near_surface_fraction >= 0 && options.near_surface_fraction <= 1,
      "the near-surface fraction must be in [0, 1], got ",
      options.near_surface_fraction);
  PINA_INPUT_CHECK(options.near_surface_sigma >= 0 && options.box_padding >= 0,
                   "the near-surface sigma and box padding must be >= 0");
  PINA_INPUT_CHECK(options.winding_beta > 0, "winding beta must be positive");
}

// The near-surface IoU points: area-weighted samples of `gt` plus Gaussian
// offsets.
std::vector<Eigen::Vector3d> NearSurfacePoints(
    const TriangleMesh& gt, const MeshMetricsOptions& options) {
  const int num_near = static_cast<int>(
      std::lround(options.num_samples * options.near_surface_fraction));
  if (num_near == 0) return {};
  std::vector<Eigen::Vector3d> near =
      SampleSurface(gt, num_near, StreamSeed(options.seed, kNearSurfaceStream))
          .points;
  std::mt19937_64 offset_rng(StreamSeed(options.seed, kNearOffsetStream));
  for (Eigen::Vector3d& point : near) {
    point += options.near_surface_sigma * Gaussian3(&offset_rng);
  }
  return near;
}

// The IoU points of a pair: uniform points in the joint box of `pred` and
// `gt` (padded), interleaved with the ground truth's near-surface points.
IoUSamples InterleavedIoUSamples(const TriangleMesh& pred,
                                 const TriangleMesh& gt,
                                 const std::vector<Eigen::Vector3d>& near,
                                 const MeshMetricsOptions& options) {
  const int num_uniform = options.num_samples - static_cast<int>(near.size());
  Eigen::Vector3d lo, hi;
  JointBox(pred, gt, &lo, &hi);
  const double padding = options.box_padding * (hi - lo).maxCoeff();
  lo.array() -= padding;
  hi.array() += padding;

  std::vector<Eigen::Vector3d> uniform(num_uniform);
  std::mt19937_64 uniform_rng(StreamSeed(options.seed, kUniformStream));
  for (Eigen::Vector3d& point : uniform) {
    for (int axis = 0; axis < 3; ++axis) {
      point[axis] = lo[axis] + (hi[axis] - lo[axis]) * Uniform01(&uniform_rng);
    }
  }
  // Interleaved, so that the static parallel schedule gives every thread a
  // similar share of the (slower) near-surface queries.
  IoUSamples samples;
  samples.points.reserve(options.num_samples);
  samples.uniform.reserve(options.num_samples);
  size_t u = 0, n = 0;
  while (u < uniform.size() || n < near.size()) {
    if (u < uniform.size()) {
      samples.points.push_back(uniform[u++]);
      samples.uniform.push_back(1);
    }
    if (n < near.size()) {
      samples.points.push_back(near[n++]);
      samples.uniform.push_back(0);
    }
  }
  return samples;
}

struct IoUResult {
  double iou = 0;
  double volume_iou = 0;
};

IoUResult IoUOfSamples(const IoUSamples& samples,
                       const FastWindingNumber& pred_winding,
                       const FastWindingNumber& gt_winding) {
  const std::vector<uint8_t> inside_pred =
      pred_winding.InsideFlags(samples.points);
  const std::vector<uint8_t> inside_gt = gt_winding.InsideFlags(samples.points);
  IoUResult result;
  result.iou = IoUOfInsideFlags(inside_pred, inside_gt);
  const bool any_uniform =
      std::find(samples.uniform.begin(), samples.uniform.end(), 1) !=
      samples.uniform.end();
  result.volume_iou =
      any_uniform ? IoUOfInsideFlags(inside_pred, inside_gt, &samples.uniform)
                  : std::numeric_limits<double>::quiet_NaN();
  return result;
}

// One mesh of an evaluation (without its zero-area triangles) and what the
// metrics query on it; the surface samples come from `surface_stream`.
struct EvaluationSide {
  EvaluationSide(const TriangleMesh& raw_mesh,
                 const MeshMetricsOptions& options,
                 Stream surface_stream)
      : mesh(WithoutDegenerateFaces(raw_mesh)),
        winding(mesh, options.winding_beta),
        field(mesh),
        face_normals(FaceNormals(mesh)),
        samples(SampleSurface(mesh,
                              options.num_samples,
                              StreamSeed(options.seed, surface_stream))) {}

  const TriangleMesh mesh;
  const FastWindingNumber winding;
  const MeshDistanceField field;
  const std::vector<Eigen::Vector3d> face_normals;
  const SurfaceSamples samples;
};

}  // namespace

void CheckEvaluableMesh(const TriangleMesh& mesh, const std::string& name) {
  PINA_INPUT_CHECK(mesh.num_faces() > 0, name, ": the mesh has no triangles");
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    PINA_INPUT_CHECK(
        mesh.vertices[v].allFinite(), name, ": vertex ", v, " is not finite");
  }
  bool has_area = false;
  for (int f = 0; f < mesh.num_faces(); ++f) {
    for (int k = 0; k < 3; ++k) {
      PINA_INPUT_CHECK(
          mesh.faces[f][k] >= 0 && mesh.faces[f][k] < mesh.num_vertices(),
          name,
          ": face ",
          f,
          " uses vertex ",
          mesh.faces[f][k],
          " but the mesh has ",
          mesh.num_vertices(),
          " vertices");
    }
    has_area = has_area || mesh.FaceArea(f) > 0;
  }
  PINA_INPUT_CHECK(
      has_area, name, ": every triangle of the mesh has zero area");
}

IoUSamples IoUSamplePoints(const TriangleMesh& pred,
                           const TriangleMesh& gt,
                           const MeshMetricsOptions& options) {
  CheckOptions(options);
  return InterleavedIoUSamples(
      pred, gt, NearSurfacePoints(gt, options), options);
}

double IoUOfInsideFlags(const std::vector<uint8_t>& inside_a,
                        const std::vector<uint8_t>& inside_b,
                        const std::vector<uint8_t>* selected) {
  CHECK_EQ(inside_a.size(), inside_b.size());
  CHECK(selected == nullptr || selected->size() == inside_a.size());
  int64_t intersection = 0, union_count = 0;
  for (size_t i = 0; i < inside_a.size(); ++i) {
    if (selected != nullptr && !(*selected)[i]) continue;
    intersection += inside_a[i] && inside_b[i];
    union_count += inside_a[i] || inside_b[i];
  }
  return union_count == 0 ? 1.0
                          : static_cast<double>(intersection) / union_count;
}

double VolumetricIoU(const TriangleMesh& pred,
                     const TriangleMesh& gt,
                     const MeshMetricsOptions& options) {
  CheckOptions(options);
  CheckEvaluableMesh(pred, "predicted mesh");
  CheckEvaluableMesh(gt, "ground-truth mesh");
  const TriangleMesh clean_pred = WithoutDegenerateFaces(pred);
  const TriangleMesh clean_gt = WithoutDegenerateFaces(gt);
  return IoUOfSamples(IoUSamplePoints(clean_pred, clean_gt, options),
                      FastWindingNumber(clean_pred, options.winding_beta),
                      FastWindingNumber(clean_gt, options.winding_beta))
      .iou;
}

struct PreparedMesh::Parts {
  Parts(const TriangleMesh& gt, const MeshMetricsOptions& options)
      : side(gt, options, kGtSurfaceStream),
        near_surface_points(NearSurfacePoints(side.mesh, options)) {}

  const EvaluationSide side;
  const std::vector<Eigen::Vector3d> near_surface_points;
};

PreparedMesh::PreparedMesh(const TriangleMesh& gt,
                           const MeshMetricsOptions& options,
                           const std::string& name)
    : options_(options) {
  CheckOptions(options);
  CheckEvaluableMesh(gt, name);
  parts_ = std::make_unique<const Parts>(gt, options);
}

PreparedMesh::~PreparedMesh() = default;
PreparedMesh::PreparedMesh(PreparedMesh&&) noexcept = default;
PreparedMesh& PreparedMesh::operator=(PreparedMesh&&) noexcept = default;

MeshMetrics EvaluateMeshes(const TriangleMesh& pred,
                           const TriangleMesh& gt,
                           const MeshMetricsOptions& options) {
  CheckOptions(options);
  CheckEvaluableMesh(pred, "predicted mesh");
  return EvaluateMeshes(pred, PreparedMesh(gt, options));
}

MeshMetrics EvaluateMeshes(const TriangleMesh& pred, const PreparedMesh& gt) {
  CheckEvaluableMesh(pred, "predicted mesh");
  const MeshMetricsOptions& options = gt.options();
  const PreparedMesh::Parts& truth = *gt.parts_;
  const EvaluationSide predicted(pred, options, kPredSurfaceStream);

  MeshMetrics metrics;
  const IoUResult iou = IoUOfSamples(
      InterleavedIoUSamples(
          predicted.mesh, truth.side.mesh, truth.near_surface_points, options),
      predicted.winding,
      truth.side.winding);
  metrics.iou = iou.iou;
  metrics.volume_iou = iou.volume_iou;

  const DirectedResult pred_to_gt =
      Directed(predicted.samples, truth.side.field, truth.side.face_normals);
  const DirectedResult gt_to_pred =
      Directed(truth.side.samples, predicted.field, predicted.face_normals);
  metrics.chamfer_pred_to_gt_cm =
      pred_to_gt.mean_distance * options.cm_per_unit;
  metrics.chamfer_gt_to_pred_cm =
      gt_to_pred.mean_distance * options.cm_per_unit;
  metrics.chamfer_l2_cm =
      0.5 * (metrics.chamfer_pred_to_gt_cm + metrics.chamfer_gt_to_pred_cm);
  metrics.normal_consistency_pred_to_gt = pred_to_gt.mean_abs_cos;
  metrics.normal_consistency_gt_to_pred = gt_to_pred.mean_abs_cos;
  metrics.normal_consistency =
      0.5 * (pred_to_gt.mean_abs_cos + gt_to_pred.mean_abs_cos);
  return metrics;
}

}  // namespace pina
