// Proxy-body SDF throughput: MeshDistanceField::SignedDistances against the
// shipped default body (MakeDefaultBody(): its v_template and faces), for the
// two query distributions of the training loss: near the surface (area-uniform
// surface samples plus isotropic Gaussian noise of sigma 1 cm and 5 cm) and
// uniform in the body's bounding box padded by 10 cm. Queries are in random
// order, as the training loss draws them.
//
//   cmake --build <build> --target proxy_sdf_bench -j1
//   <build>/bench/proxy_sdf_bench
// items_per_second is SDF queries per second (the target is >= 2M/s on 2
// threads).
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <random>
#include <vector>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/geometry/mesh_distance.h"
#include "pina_ceres/geometry/surface_sampling.h"
#include "pina_ceres/geometry/triangle_mesh.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

constexpr int kNumQueries = 200000;
constexpr double kBoxPadding = 0.10;  // Metres around the body's bounding box.

const TriangleMesh& DefaultBodyMesh() {
  static const TriangleMesh* const mesh = [] {
    const BodyModel model = MakeDefaultBody();
    auto* mesh = new TriangleMesh;
    for (int v = 0; v < model.v_template.rows(); ++v) {
      mesh->vertices.push_back(model.v_template.row(v).transpose());
    }
    for (int f = 0; f < model.faces.rows(); ++f) {
      mesh->faces.push_back(model.faces.row(f).transpose());
    }
    return mesh;
  }();
  return *mesh;
}

const MeshDistanceField& DefaultBodyField() {
  static const MeshDistanceField* const field =
      new MeshDistanceField(DefaultBodyMesh());
  return *field;
}

std::vector<Eigen::Vector3d> NearSurfaceQueries(double sigma) {
  const SurfaceSamples samples =
      SampleSurface(DefaultBodyMesh(), kNumQueries, 1);
  std::mt19937_64 rng(2);
  std::normal_distribution<double> noise(0.0, sigma);
  std::vector<Eigen::Vector3d> queries(kNumQueries);
  for (int i = 0; i < kNumQueries; ++i) {
    queries[i] =
        samples.points[i] + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  }
  return queries;
}

std::vector<Eigen::Vector3d> UniformQueries() {
  Eigen::Vector3d lo, hi;
  DefaultBodyMesh().BoundingBox(&lo, &hi);
  lo.array() -= kBoxPadding;
  hi.array() += kBoxPadding;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::vector<Eigen::Vector3d> queries(kNumQueries);
  for (Eigen::Vector3d& q : queries) {
    q = lo + Eigen::Vector3d(uniform(rng), uniform(rng), uniform(rng))
                 .cwiseProduct(hi - lo);
  }
  return queries;
}

// Arguments: threads.
void RunSignedDistances(benchmark::State& state,
                        const std::vector<Eigen::Vector3d>& queries,
                        bool gradients) {
  const MeshDistanceField& field = DefaultBodyField();
  SetNumThreads(static_cast<int>(state.range(0)));
  std::vector<double> sdf;
  std::vector<Eigen::Vector3d> gradient;
  for (auto _ : state) {
    field.SignedDistances(queries, &sdf, gradients ? &gradient : nullptr);
    benchmark::DoNotOptimize(sdf.data());
  }
  SetNumThreads(0);
  state.SetItemsProcessed(state.iterations() *
                          static_cast<int64_t>(queries.size()));
  state.counters["queries"] = static_cast<double>(queries.size());
  state.counters["faces"] = DefaultBodyMesh().num_faces();
}

// The same queries one at a time through SignedDistance (no batch reordering),
// for callers that cannot batch.
void RunSingleQueries(benchmark::State& state,
                      const std::vector<Eigen::Vector3d>& queries) {
  const MeshDistanceField& field = DefaultBodyField();
  SetNumThreads(static_cast<int>(state.range(0)));
  std::vector<double> sdf(queries.size());
  for (auto _ : state) {
    ParallelFor(0, static_cast<int64_t>(queries.size()), [&](int64_t i) {
      sdf[i] = field.SignedDistance(queries[i]);
    });
    benchmark::DoNotOptimize(sdf.data());
  }
  SetNumThreads(0);
  state.SetItemsProcessed(state.iterations() *
                          static_cast<int64_t>(queries.size()));
  state.counters["queries"] = static_cast<double>(queries.size());
}

const std::vector<Eigen::Vector3d>& Near1cm() {
  static const auto* const q =
      new std::vector<Eigen::Vector3d>(NearSurfaceQueries(0.01));
  return *q;
}
const std::vector<Eigen::Vector3d>& Near5cm() {
  static const auto* const q =
      new std::vector<Eigen::Vector3d>(NearSurfaceQueries(0.05));
  return *q;
}
const std::vector<Eigen::Vector3d>& Uniform() {
  static const auto* const q =
      new std::vector<Eigen::Vector3d>(UniformQueries());
  return *q;
}

void BM_DefaultBodyNearSurface1cm(benchmark::State& state) {
  RunSignedDistances(state, Near1cm(), /*gradients=*/false);
}
void BM_DefaultBodyNearSurface5cm(benchmark::State& state) {
  RunSignedDistances(state, Near5cm(), /*gradients=*/false);
}
void BM_DefaultBodyNearSurface1cmWithGradients(benchmark::State& state) {
  RunSignedDistances(state, Near1cm(), /*gradients=*/true);
}
void BM_DefaultBodyUniformInPaddedBox(benchmark::State& state) {
  RunSignedDistances(state, Uniform(), /*gradients=*/false);
}
void BM_DefaultBodyUniformInPaddedBoxWithGradients(benchmark::State& state) {
  RunSignedDistances(state, Uniform(), /*gradients=*/true);
}
void BM_DefaultBodySingleQueriesNearSurface1cm(benchmark::State& state) {
  RunSingleQueries(state, Near1cm());
}
void BM_DefaultBodySingleQueriesUniformInPaddedBox(benchmark::State& state) {
  RunSingleQueries(state, Uniform());
}

void BM_BuildDefaultBody(benchmark::State& state) {
  for (auto _ : state) {
    MeshDistanceField field(DefaultBodyMesh());
    benchmark::DoNotOptimize(field.num_nodes());
  }
  state.counters["faces"] = DefaultBodyMesh().num_faces();
}

#define PINA_SDF_BENCH(name) \
  BENCHMARK(name)->Arg(2)->Arg(1)->UseRealTime()->Unit(benchmark::kMillisecond)
PINA_SDF_BENCH(BM_DefaultBodyNearSurface1cm);
PINA_SDF_BENCH(BM_DefaultBodyNearSurface5cm);
PINA_SDF_BENCH(BM_DefaultBodyNearSurface1cmWithGradients);
PINA_SDF_BENCH(BM_DefaultBodyUniformInPaddedBox);
PINA_SDF_BENCH(BM_DefaultBodyUniformInPaddedBoxWithGradients);
PINA_SDF_BENCH(BM_DefaultBodySingleQueriesNearSurface1cm);
PINA_SDF_BENCH(BM_DefaultBodySingleQueriesUniformInPaddedBox);
BENCHMARK(BM_BuildDefaultBody)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace pina

BENCHMARK_MAIN();
