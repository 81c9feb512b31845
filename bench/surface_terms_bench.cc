// Cost and Jacobian evaluation of PINA's on-surface SDF residuals (the heart of
// the per-frame loss) for 10,000 observed points, through the paths a user
// meets:
//
// - Residuals: OnSurfaceSdfTerm::Evaluate (search, minimum-SDF choice, SDF);
//   argument 1 searches on a grid sampled from the skinning network
//   (DeformedAvatarModel::search_grid) instead of the network itself.
// - TrainingVjp: the training path, residuals and one VJP into all four
//   blocks (shape weights, skinning weights, pose, translation).
// - CeresPoseJacobians: ResidualTermCache with the networks constant (tracking
//   a pose in one's own ceres::Problem), residuals and 10,000 x 75 rows;
//   argument as for Residuals.
// - CeresAllJacobians: every block variable (per-sample rows from unit-weight
//   VJPs), on 200 points, as its memory is points x (shape + skinning weights)
//   doubles.
//
// Networks: ShapeNetworkOptions() and SkinningNetworkOptions() defaults; the
// skinning network is fitted to the default body's weights first (L-BFGS, 150
// iterations) so that the roots exist. Points: canonical body-surface samples
// skinned to a walking pose. Candidates leaving the canonical box are dropped.
//
//   surface_terms_bench --benchmark_counters_tabular=true
#include <benchmark/benchmark.h>
#include <ceres/gradient_problem.h>
#include <ceres/gradient_problem_solver.h>
#include <ceres/problem.h>
#include <sys/resource.h>

#include <memory>
#include <vector>

#include "bench/fitted_skinning.h"
#include "cost_functions/canonical_terms.h"
#include "cost_functions/deformed_sdf_terms.h"
#include "cost_functions/residual_term_cost_function.h"
#include "pina_ceres/body/default_body.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/deform/forward_skinning.h"
#include "pina_ceres/deform/network_skinning_field.h"
#include "pina_ceres/fit/pretrain.h"
#include "pina_ceres/fit/term_objective.h"
#include "pina_ceres/geometry/surface_sampling.h"

namespace pina {
namespace {

double PeakRssMegabytes() {
  rusage usage;
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss / 1024.0;
}

struct Scene {
  BodyModel body = MakeDefaultBody();
  BodyPoser poser{body, Eigen::VectorXd()};
  CanonicalSkeleton skeleton{poser};
  ShapeNetwork shape{ShapeNetworkOptions()};
  SkinningNetwork skinning{SkinningNetworkOptions()};
  std::vector<double> shape_parameters, skinning_parameters;
  PoseVector pose;
  Eigen::Vector3d translation{0.0, 0.0, 2.5};
  Eigen::Matrix3Xd deformed;
  DeformedAvatarModel model;
  // The same with the search on a grid sampled from the skinning network.
  DeformedAvatarModel grid_model;

  Scene() {
    const TriangleMesh mesh =
        CanonicalBodyMesh(body, Eigen::VectorXd(), DaPose());
    skinning_parameters = FitSkinningNetworkToBody(body, skinning);
    shape_parameters.resize(shape.num_parameters());
    shape.InitializeGeometric(0.5, 2, shape_parameters.data());
    pose = MakeProceduralMotion("walk", 10).poses[3];
    const NetworkSkinningField field(skinning, skinning_parameters.data());
    const FieldSkinning forward(field, skeleton.Bones(pose, translation));
    const SurfaceSamples samples = SampleSurface(mesh, 10000, 2);
    Eigen::Matrix3Xd canonical(3, samples.size());
    for (int s = 0; s < samples.size(); ++s)
      canonical.col(s) = samples.points[s];
    deformed = forward.Deform(canonical);
    model.shape = &shape;
    model.skinning = &skinning;
    model.skeleton = &skeleton;
    // Candidates leaving the canonical body box x 1.2 are dropped (the
    // recommended setting).
    Eigen::MatrixXd canonical_vertices(mesh.num_vertices(), 3);
    for (int v = 0; v < mesh.num_vertices(); ++v) {
      canonical_vertices.row(v) = mesh.vertices[v].transpose();
    }
    model.search.canonical_box = ScaledBoundingBox(canonical_vertices, 1.2);
    grid_model = model;
    grid_model.search_grid =
        std::make_shared<NetworkSkinningGridCache>(model.search.canonical_box);
    grid_model.newton_steps = 4;
  }

  std::vector<double*> Blocks() {
    return {shape_parameters.data(),
            skinning_parameters.data(),
            pose.data(),
            translation.data()};
  }
};

Scene& GetScene() {
  static Scene* scene = new Scene;
  return *scene;
}

// Argument: 1 = search on the grid sampled from the network.
void BM_Residuals(benchmark::State& state) {
  Scene& scene = GetScene();
  const OnSurfaceSdfTerm term(
      state.range(0) ? scene.grid_model : scene.model, scene.deformed, 1.0);
  std::vector<double> residuals(term.num_samples());
  const std::vector<double*> blocks = scene.Blocks();
  for (auto _ : state) {
    term.Evaluate(blocks.data(),
                  0,
                  term.num_samples(),
                  residuals.data(),
                  nullptr,
                  nullptr);
  }
  state.counters["points"] = term.num_samples();
  state.counters["without_root"] = term.num_without_root();
  state.counters["peak_rss_MB"] = PeakRssMegabytes();
}

void BM_TrainingVjp(benchmark::State& state) {
  Scene& scene = GetScene();
  const OnSurfaceSdfTerm term(scene.model, scene.deformed, 1.0);
  std::vector<double> residuals(term.num_samples());
  std::vector<double> shape_gradient(scene.shape.num_parameters());
  std::vector<double> skinning_gradient(scene.skinning.num_parameters());
  std::vector<double> pose_gradient(72), translation_gradient(3);
  double* gradients[] = {shape_gradient.data(),
                         skinning_gradient.data(),
                         pose_gradient.data(),
                         translation_gradient.data()};
  const std::vector<double*> blocks = scene.Blocks();
  const auto l2 = [&](const double* r, double* w) {
    std::copy(r, r + term.num_samples(), w);
  };
  for (auto _ : state) {
    term.EvaluateWithWeightFunction(
        blocks.data(), 0, term.num_samples(), residuals.data(), l2, gradients);
  }
  state.counters["points"] = term.num_samples();
  state.counters["peak_rss_MB"] = PeakRssMegabytes();
}

void CeresJacobians(benchmark::State& state,
                    int num_points,
                    bool networks_constant,
                    bool grid_search = false) {
  Scene& scene = GetScene();
  const OnSurfaceSdfTerm term(grid_search ? scene.grid_model : scene.model,
                              scene.deformed.leftCols(num_points),
                              1.0);
  ResidualTermCache cache;
  ceres::Problem::Options options;
  options.evaluation_callback = &cache;
  ceres::Problem problem(options);
  const std::vector<double*> blocks = scene.Blocks();
  const int index = cache.AddTerm(&term, blocks);
  for (int s = 0; s < term.num_samples(); ++s) {
    problem.AddResidualBlock(
        new ResidualTermCostFunction(&term, s, &cache, index), nullptr, blocks);
  }
  if (networks_constant) {
    problem.SetParameterBlockConstant(blocks[0]);
    problem.SetParameterBlockConstant(blocks[1]);
  }
  cache.SetProblem(&problem);
  for (auto _ : state) {
    cache.PrepareForEvaluation(/*evaluate_jacobians=*/true,
                               /*new_evaluation_point=*/true);
  }
  state.counters["points"] = num_points;
  state.counters["jacobian_MB"] =
      num_points * 8.0 *
      (kNumPoseParameters + 3 +
       (networks_constant
            ? 0
            : scene.shape.num_parameters() + scene.skinning.num_parameters())) /
      1e6;
  state.counters["peak_rss_MB"] = PeakRssMegabytes();
}

void BM_CeresPoseJacobians(benchmark::State& state) {
  CeresJacobians(state, 10000, true, state.range(0) != 0);
}
void BM_CeresAllJacobians(benchmark::State& state) {
  CeresJacobians(state, 200, false);
}

BENCHMARK(BM_Residuals)
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_TrainingVjp)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_CeresPoseJacobians)
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_CeresAllJacobians)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1);

}  // namespace
}  // namespace pina

BENCHMARK_MAIN();
