// Correspondence search throughput (Broyden, 9 training starts) on the default
// body in a walking pose, for the skinning fields the search can run on:
//
//   BodyField[Boxed]  BodySkinningField evaluated at every iteration, batched
//                  per chunk ([Boxed]: with canonical_box).
//   GaussianField  the analytic Gaussian-joint field, also per query.
//   Grid           the voxel grid pre-blended with the bones (Fast-SNARF),
//                  evaluated per candidate.
//   GridBoxed      Grid with CorrespondenceOptions::canonical_box = the grid's
//                  box (candidates leaving it are dropped at once).
//   GridBlendedRotationStart  SNARF's evaluation start (inverse blended
//                  rotation instead of the exact Jacobian).
//   GridBatched    the same grid through the generic lockstep-batched path
//                  (to compare the two strategies).
//   BlendGrid      the per-pose cost of pre-blending the grid.
//   GridResolution grid roots against the body field's own roots, by grid size.
//   Network        the skinning MLP (fitted to the body's weights; widths from
//                  the arguments) evaluated at every iteration.
//   NetworkGrid    the MLP's roots the fast way (DeformedAvatarModel::
//                  search_grid): Broyden on a 64x64x16 grid sampled from the
//                  network (sampled once: the networks are constant while
//                  tracking; NetworkGridSampling is its cost), blended per
//                  pose, then Newton steps on the network for every valid
//                  candidate.
//
// Query points: canonical body vertices displaced by N(0, 1 cm),
// forward-skinned through the same field, so each point's true root is known;
// "found" is the fraction of points with a valid candidate within 0.1 mm of it.
//
//   correspondence_bench --benchmark_counters_tabular=true
#include <benchmark/benchmark.h>
#include <time.h>

#include <Eigen/Core>
#include <algorithm>
#include <map>
#include <memory>
#include <random>
#include <vector>

#include "bench/fitted_skinning.h"
#include "pina_ceres/body/default_body.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/deform/body_skinning_field.h"
#include "pina_ceres/deform/canonical_skeleton.h"
#include "pina_ceres/deform/correspondence_search.h"
#include "pina_ceres/deform/forward_skinning.h"
#include "pina_ceres/deform/network_skinning_field.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

constexpr int kNumPoints = 20000;

struct Scene {
  BodyModel model = MakeDefaultBody();
  BodyPoser poser{model, Eigen::VectorXd()};
  CanonicalSkeleton skeleton{poser};
  Eigen::MatrixXd canonical_vertices =
      poser.PoseVertices(DaPose(), Eigen::Vector3d::Zero());
  BodySkinningField body_field = BodySkinningField::FromBody(poser, skeleton);
  Eigen::AlignedBox3d box = ScaledBoundingBox(canonical_vertices);
  SkinningWeightGrid grid = SkinningWeightGrid::Sample(body_field, box);
  BoneTransforms<double> bones;
  Eigen::Matrix3Xd truth;  // Canonical query points.

  Scene() {
    const PoseSequence motion = MakeProceduralMotion("walk", 10, 60.0);
    bones = skeleton.Bones(motion.poses[4], motion.translations[4]);
    std::mt19937 random(1);
    std::uniform_int_distribution<int> vertex(0, canonical_vertices.rows() - 1);
    std::normal_distribution<double> offset(0.0, 0.01);
    truth.resize(3, kNumPoints);
    for (int p = 0; p < kNumPoints; ++p) {
      truth.col(p) =
          canonical_vertices.row(vertex(random)).transpose() +
          Eigen::Vector3d(offset(random), offset(random), offset(random));
    }
  }
};

const Scene& GetScene() {
  static const Scene* scene = new Scene();
  return *scene;
}

// Hides the concrete type, so the search takes its lockstep-batched path.
class OpaqueSkinning : public ForwardSkinning {
 public:
  explicit OpaqueSkinning(const ForwardSkinning& inner)
      : ForwardSkinning(inner.bones()), inner_(inner) {}
  void Deform(const Eigen::Ref<const Eigen::Matrix3Xd>& canonical,
              Eigen::Matrix3Xd* deformed,
              Matrix9Xd* jacobians,
              Matrix9Xd* blended_rotations) const override {
    inner_.Deform(canonical, deformed, jacobians, blended_rotations);
  }

 private:
  const ForwardSkinning& inner_;
};

// Threads of pina's loops and of Eigen's matrix products (0: defaults). With
// one loop thread the loop body runs outside an active OpenMP region, where
// Eigen would otherwise parallelise the network's products itself.
void SetThreads(int threads) {
  SetNumThreads(threads);
  Eigen::setNbThreads(threads);
}

// CPU seconds of the whole process (all threads): on a loaded machine, points
// per CPU second times the cores is what an idle machine would reach.
double ProcessCpuSeconds() {
  timespec now;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &now);
  return now.tv_sec + 1e-9 * now.tv_nsec;
}

// points_per_cpu_s: points searched per CPU second since `cpu_start`.
void SetCpuRate(benchmark::State& state, int num_points, double cpu_start) {
  state.counters["points_per_cpu_s"] = static_cast<double>(state.iterations()) *
                                       num_points /
                                       (ProcessCpuSeconds() - cpu_start);
}

double FoundFraction(const Correspondences& found,
                     const Eigen::Matrix3Xd& truth,
                     double tolerance) {
  int hits = 0;
  for (int p = 0; p < found.num_points; ++p) {
    for (int s = 0; s < found.num_starts(); ++s) {
      if (found.valid(p, s) &&
          (found.canonical.col(found.index(p, s)) - truth.col(p)).norm() <
              tolerance) {
        ++hits;
        break;
      }
    }
  }
  return static_cast<double>(hits) / found.num_points;
}

// Searches `num_points` points through `search_skinning`; the points are the
// truth deformed by `truth_skinning`.
void RunSearch(
    benchmark::State& state,
    const ForwardSkinning& truth_skinning,
    const ForwardSkinning& search_skinning,
    int num_points,
    int chunk_size,
    InitialJacobian initial_jacobian = InitialJacobian::kExact,
    const Eigen::AlignedBox3d& canonical_box = Eigen::AlignedBox3d()) {
  const Scene& scene = GetScene();
  SetThreads(static_cast<int>(state.range(0)));
  const Eigen::Matrix3Xd truth = scene.truth.leftCols(num_points);
  const Eigen::Matrix3Xd deformed = truth_skinning.Deform(truth);
  CorrespondenceOptions options;
  options.chunk_size = chunk_size;
  options.initial_jacobian = initial_jacobian;
  options.canonical_box = canonical_box;
  Correspondences found;
  const double cpu_start = ProcessCpuSeconds();
  for (auto _ : state) {
    found = SearchCorrespondences(search_skinning, deformed, options);
    benchmark::DoNotOptimize(found.canonical.data());
  }
  SetCpuRate(state, num_points, cpu_start);
  state.SetItemsProcessed(state.iterations() * num_points);
  state.counters["points_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * num_points,
                         benchmark::Counter::kIsRate);
  state.counters["found"] = FoundFraction(found, truth, 1e-4);
  state.counters["valid_per_point"] =
      static_cast<double>(found.num_valid()) / found.num_points;
  double iterations = 0.0;
  for (uint8_t i : found.iterations) iterations += i;
  state.counters["iters_per_candidate"] = iterations / found.iterations.size();
  // Where the iterations go: share spent on candidates that end diverged.
  double diverged_iterations = 0.0;
  for (size_t c = 0; c < found.status.size(); ++c) {
    if (found.status[c] == CandidateStatus::kDiverged) {
      diverged_iterations += found.iterations[c];
    }
  }
  state.counters["diverged_share"] = diverged_iterations / iterations;
  SetThreads(0);
}

void BM_BodyField(benchmark::State& state) {
  const Scene& scene = GetScene();
  const FieldSkinning skinning(scene.body_field, scene.bones);
  RunSearch(state, skinning, skinning, 4000, static_cast<int>(state.range(1)));
}

void BM_BodyFieldBoxed(benchmark::State& state) {
  const Scene& scene = GetScene();
  const FieldSkinning skinning(scene.body_field, scene.bones);
  RunSearch(
      state, skinning, skinning, 4000, 128, InitialJacobian::kExact, scene.box);
}

void BM_GaussianField(benchmark::State& state) {
  const Scene& scene = GetScene();
  const GaussianJointSkinningField field(scene.body_field.bone_centroids(),
                                         0.1);
  const FieldSkinning skinning(field, scene.bones);
  RunSearch(state, skinning, skinning, 4000, static_cast<int>(state.range(1)));
}

void BM_Grid(benchmark::State& state) {
  const Scene& scene = GetScene();
  const BlendedGridSkinning skinning(scene.grid, scene.bones);
  RunSearch(state, skinning, skinning, kNumPoints, 128);
}

// Candidates leaving the grid's box are dropped at once.
void BM_GridBoxed(benchmark::State& state) {
  const Scene& scene = GetScene();
  const BlendedGridSkinning skinning(scene.grid, scene.bones);
  RunSearch(state,
            skinning,
            skinning,
            kNumPoints,
            128,
            InitialJacobian::kExact,
            scene.box);
}

// SNARF's evaluation setting: start from the inverse blended rotation.
void BM_GridBlendedRotationStart(benchmark::State& state) {
  const Scene& scene = GetScene();
  const BlendedGridSkinning skinning(scene.grid, scene.bones);
  RunSearch(state,
            skinning,
            skinning,
            kNumPoints,
            128,
            InitialJacobian::kBlendedRotation);
}

void BM_GridBatched(benchmark::State& state) {
  const Scene& scene = GetScene();
  const BlendedGridSkinning skinning(scene.grid, scene.bones);
  RunSearch(state,
            skinning,
            OpaqueSkinning(skinning),
            kNumPoints,
            static_cast<int>(state.range(1)));
}

void BM_BlendGrid(benchmark::State& state) {
  const Scene& scene = GetScene();
  SetThreads(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    const BlendedGridSkinning skinning(scene.grid, scene.bones);
    benchmark::DoNotOptimize(&skinning);
  }
  state.counters["nodes"] = static_cast<double>(scene.grid.num_nodes());
  SetThreads(0);
}

// Grid of dims (range 1..3): search on the grid for points deformed by the body
// field, then the distance of the grid roots to the field's true roots.
void BM_GridResolution(benchmark::State& state) {
  const Scene& scene = GetScene();
  SetThreads(static_cast<int>(state.range(0)));
  const Eigen::Vector3i dims(static_cast<int>(state.range(1)),
                             static_cast<int>(state.range(2)),
                             static_cast<int>(state.range(3)));
  const SkinningWeightGrid grid =
      SkinningWeightGrid::Sample(scene.body_field, scene.box, dims);
  const FieldSkinning exact(scene.body_field, scene.bones);
  const BlendedGridSkinning skinning(grid, scene.bones);
  const int num_points = 4000;
  const Eigen::Matrix3Xd truth = scene.truth.leftCols(num_points);
  const Eigen::Matrix3Xd deformed = exact.Deform(truth);
  Correspondences found;
  for (auto _ : state) {
    found = SearchCorrespondences(skinning, deformed);
    benchmark::DoNotOptimize(found.canonical.data());
  }
  // Distance from each truth to its nearest valid grid root.
  std::vector<double> errors;
  for (int p = 0; p < num_points; ++p) {
    double best = 1e9;
    for (int s = 0; s < found.num_starts(); ++s) {
      if (found.valid(p, s)) {
        best = std::min(
            best,
            (found.canonical.col(found.index(p, s)) - truth.col(p)).norm());
      }
    }
    errors.push_back(best);
  }
  std::sort(errors.begin(), errors.end());
  state.counters["median_mm"] = 1e3 * errors[errors.size() / 2];
  state.counters["p95_mm"] = 1e3 * errors[errors.size() * 95 / 100];
  state.counters["within_5mm"] =
      static_cast<double>(
          std::lower_bound(errors.begin(), errors.end(), 0.005) -
          errors.begin()) /
      errors.size();
  state.counters["points_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * num_points,
                         benchmark::Counter::kIsRate);
  state.counters["MB"] = 64.0 * grid.num_nodes() / 1e6;  // Float nodes.
  SetThreads(0);
}

// A skinning network of `width` x `depth` fitted to the body, and its field.
struct NetworkScene {
  SkinningNetwork network;
  std::vector<double> parameters;
  NetworkSkinningField field;

  NetworkScene(int width, int depth)
      : network(Options(width, depth)),
        parameters(FitSkinningNetworkToBody(GetScene().model, network)),
        field(network, parameters.data()) {}

  static SkinningNetworkOptions Options(int width, int depth) {
    SkinningNetworkOptions options;
    options.hidden_widths.assign(depth, width);
    return options;
  }
};

const NetworkScene& GetNetworkScene(int width, int depth) {
  static std::map<std::pair<int, int>, const NetworkScene*> scenes;
  const NetworkScene*& scene = scenes[{width, depth}];
  if (scene == nullptr) scene = new NetworkScene(width, depth);
  return *scene;
}

// Arguments: threads, width, depth.
void BM_Network(benchmark::State& state) {
  const Scene& scene = GetScene();
  const NetworkScene& network = GetNetworkScene(
      static_cast<int>(state.range(1)), static_cast<int>(state.range(2)));
  const FieldSkinning skinning(network.field, scene.bones);
  RunSearch(
      state, skinning, skinning, 2000, 128, InitialJacobian::kExact, scene.box);
}

// Arguments: threads, width, depth, Newton steps.
void BM_NetworkGrid(benchmark::State& state) {
  const Scene& scene = GetScene();
  SetThreads(static_cast<int>(state.range(0)));
  const NetworkScene& network = GetNetworkScene(
      static_cast<int>(state.range(1)), static_cast<int>(state.range(2)));
  const int newton_steps = static_cast<int>(state.range(3));
  const NetworkSkinningGridCache cache(scene.box);
  const std::shared_ptr<const SkinningWeightGrid> grid =
      cache.Get(network.network, network.parameters.data());
  const FieldSkinning exact(network.field, scene.bones);
  const int num_points = kNumPoints;
  const Eigen::Matrix3Xd truth = scene.truth.leftCols(num_points);
  const Eigen::Matrix3Xd deformed = exact.Deform(truth);
  CorrespondenceOptions options;
  options.canonical_box = scene.box;
  Correspondences found;
  const double cpu_start = ProcessCpuSeconds();
  for (auto _ : state) {
    const BlendedGridSkinning skinning(*grid, scene.bones);
    found = SearchCorrespondences(skinning, deformed, options);
    RefineCorrespondences(exact, deformed, newton_steps, options, &found);
    benchmark::DoNotOptimize(found.canonical.data());
  }
  SetCpuRate(state, num_points, cpu_start);
  state.counters["points_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * num_points,
                         benchmark::Counter::kIsRate);
  state.counters["found"] = FoundFraction(found, truth, 1e-4);
  state.counters["valid_per_point"] =
      static_cast<double>(found.num_valid()) / found.num_points;
  SetThreads(0);
}

// Arguments: threads, width, depth.
void BM_NetworkGridSampling(benchmark::State& state) {
  const Scene& scene = GetScene();
  SetThreads(static_cast<int>(state.range(0)));
  const NetworkScene& network = GetNetworkScene(
      static_cast<int>(state.range(1)), static_cast<int>(state.range(2)));
  std::vector<double> parameters = network.parameters;
  const NetworkSkinningGridCache cache(scene.box);
  for (auto _ : state) {
    parameters[0] += 1e-9;  // A new parameter vector each time.
    benchmark::DoNotOptimize(cache.Get(network.network, parameters.data()));
  }
  SetThreads(0);
}

// Arguments: threads[, chunk size].
BENCHMARK(BM_BodyField)
    ->Args({2, 128})
    ->Args({2, 16})
    ->Args({1, 128})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_BodyFieldBoxed)
    ->Args({2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_GaussianField)
    ->Args({2, 128})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_Grid)
    ->Args({2})
    ->Args({1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_GridBoxed)
    ->Args({2})
    ->Args({1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_GridBlendedRotationStart)
    ->Args({2})
    ->Args({1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_GridBatched)
    ->Args({2, 128})
    ->Args({2, 16})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_BlendGrid)
    ->Args({2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
// Arguments: threads, dims.
BENCHMARK(BM_GridResolution)
    ->Args({2, 32, 32, 8})
    ->Args({2, 64, 64, 16})
    ->Args({2, 96, 96, 24})
    ->Args({2, 128, 128, 32})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
// Arguments: threads, width, depth[, Newton steps]; 64 x 3 is pina_pretrain's
// skinning network, 128 x 4 SkinningNetworkOptions' default.
BENCHMARK(BM_Network)
    ->Args({2, 64, 3})
    ->Args({1, 64, 3})
    ->Args({2, 128, 4})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_NetworkGrid)
    ->Args({2, 64, 3, 2})
    ->Args({2, 64, 3, 4})
    ->Args({2, 128, 4, 4})
    ->Args({1, 64, 3, 4})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_NetworkGridSampling)
    ->Args({2, 64, 3})
    ->Args({2, 128, 4})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace pina

BENCHMARK_MAIN();
