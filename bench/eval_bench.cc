// Metric time per mesh pair: EvaluateMeshes (volumetric IoU + Chamfer-L2 +
// normal consistency, pina_ceres/eval/mesh_metrics.h) at the default 100,000
// samples for the default body (about 19.6k triangles) in two different poses
// (walk-like swing of the arms and legs versus the rest pose, 5 cm apart), and
// the IoU alone (the winding-number part). Mesh construction is outside the
// timed loop; everything the metric builds (BVHs, samples) is inside.
//
//   cmake --build <build> --target eval_bench -j1
//   <build>/bench/eval_bench
// Target: <= 2 s per evaluation on 2 cores.
#include <benchmark/benchmark.h>

#include <Eigen/Core>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/default_body.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/eval/mesh_metrics.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

struct MeshPair {
  TriangleMesh pred;
  TriangleMesh gt;
};

const MeshPair& BodyPair() {
  static const MeshPair* const pair = [] {
    const BodyModel body = MakeDefaultBody();
    const BodyPoser poser(body, Eigen::VectorXd::Zero(10));
    PoseVector swing = PoseVector::Zero();
    swing.segment<3>(3 * 1) = EulerXYZToAxisAngle(0.4, 0, 0);    // Left hip.
    swing.segment<3>(3 * 2) = EulerXYZToAxisAngle(-0.4, 0, 0);   // Right hip.
    swing.segment<3>(3 * 5) = EulerXYZToAxisAngle(0.6, 0, 0);    // Knee.
    swing.segment<3>(3 * 16) = EulerXYZToAxisAngle(0, 0, -1.0);  // Shoulders.
    swing.segment<3>(3 * 17) = EulerXYZToAxisAngle(0, 0, 1.0);
    auto* pair = new MeshPair;
    pair->pred = poser.PosedMesh(swing, Eigen::Vector3d(0.05, 0, 0));
    pair->gt = poser.PosedMesh(PoseVector::Zero(), Eigen::Vector3d::Zero());
    return pair;
  }();
  return *pair;
}

void BM_EvaluateMeshes(benchmark::State& state) {
  const MeshPair& pair = BodyPair();
  MeshMetricsOptions options;
  options.num_samples = static_cast<int>(state.range(0));
  MeshMetrics metrics;
  for (auto _ : state) {
    metrics = EvaluateMeshes(pair.pred, pair.gt, options);
    benchmark::DoNotOptimize(metrics);
  }
  state.counters["triangles"] = pair.gt.num_faces();
  state.counters["threads"] = NumThreads();
  state.counters["IoU"] = metrics.iou;
  state.counters["C-L2_cm"] = metrics.chamfer_l2_cm;
  state.counters["NC"] = metrics.normal_consistency;
}
BENCHMARK(BM_EvaluateMeshes)
    ->Arg(100000)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(3.0);

void BM_VolumetricIoU(benchmark::State& state) {
  const MeshPair& pair = BodyPair();
  MeshMetricsOptions options;
  options.num_samples = static_cast<int>(state.range(0));
  for (auto _ : state) {
    benchmark::DoNotOptimize(VolumetricIoU(pair.pred, pair.gt, options));
  }
}
BENCHMARK(BM_VolumetricIoU)
    ->Arg(100000)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);

}  // namespace
}  // namespace pina

BENCHMARK_MAIN();
