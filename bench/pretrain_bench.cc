// Stage-1 pretraining (pina_ceres/fit/pretrain.h) against the wall clock: the
// held-out near-surface SDF RMS and skinning L1 reached by each Ceres set-up
// within each time budget, over repetitions (min / median), and how the solver
// spent its time (iterations, cost and gradient evaluations). Not a Google
// Benchmark: one run is tens of seconds and the figures of interest are
// errors, not a per-call time.
//
//   pretrain_bench --setups=default,lbfgs,lbfgs_scaled,ncg
//       --time_limits=20,40,60 --repetitions=3
//   pretrain_bench --body_weights   (what the body's own weights look like)
//
// Set-ups (all ceres::GradientProblemSolver over the same TermObjectives);
// "a+b" is solver a for the skinning problem and b for the shape problem, and
// "default" PretrainOptions' (lbfgs_scaled+lbfgs):
//   lbfgs          L-BFGS, Wolfe line search, H0 = identity (Ceres' default);
//   lbfgs_scaled   L-BFGS, Wolfe, H0 = (s'y / y'y) I
//                  (use_approximate_eigenvalue_bfgs_scaling);
//   bfgs, bfgs_scaled   dense BFGS, Wolfe, H0 = identity / scaled (an
//                  n x n matrix: 0.8 GB for the 64 x 3 skinning network's
//                  10^4 weights, 19 GB for the 96 x 4 shape network's);
//   ncg            nonlinear conjugate gradients (Polak-Ribiere), Wolfe;
//   ncg_fr         nonlinear conjugate gradients (Fletcher-Reeves), Wolfe;
//   ncg_armijo     Polak-Ribiere with an Armijo line search (Ceres allows
//                  Armijo only for NCG and steepest descent, not (L-)BFGS).
// Results: BENCHMARKS.md.

#include <gflags/gflags.h>
#include <glog/logging.h>
#include <malloc.h>
#include <sys/resource.h>

#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/fit/pretrain.h"
#include "pina_ceres/geometry/surface_sampling.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/parallel.h"
#include "pina_ceres/util/tool_main.h"

DEFINE_string(setups, "default", "Comma-separated set-ups.");
DEFINE_string(time_limits, "60", "Comma-separated time budgets (s).");
DEFINE_int32(repetitions, 3, "Runs per set-up and budget.");
DEFINE_int32(max_iterations, -1, "Iterations per problem (-1: default).");
// Network defaults: pina_pretrain's.
DEFINE_string(shape_widths, "96,96,96,96", "Shape network hidden widths.");
DEFINE_int32(shape_skip_layer, 2, "Skip layer of the shape network (0 none).");
DEFINE_int32(num_frequencies, 6, "Positional-encoding frequencies.");
DEFINE_string(skinning_widths, "64,64,64", "Skinning network hidden widths.");
DEFINE_int32(num_near_surface_points, -1, "-1: PretrainOptions' default.");
DEFINE_int32(num_uniform_points, -1, "-1: default.");
DEFINE_int32(num_eikonal_points, -1, "-1: default.");
DEFINE_int32(num_skinning_points, -1, "-1: default.");
DEFINE_double(eikonal_weight, -1, "-1: default.");
DEFINE_string(skinning_loss, "", "squared or kl (empty: default).");
DEFINE_double(bone_weight, -1, "-1: default.");
DEFINE_int32(bone_points_per_bone, -1, "-1: default.");
DEFINE_double(skinning_time_fraction, -1, "-1: default.");
DEFINE_int32(lbfgs_rank, -1, "-1: default.");
DEFINE_bool(concurrent, true, "PretrainOptions::concurrent_solves.");
DEFINE_bool(quadrature_init,
            false,
            "PretrainOptions::spherical_quadrature_init.");
DEFINE_int32(threads, 0, "Threads (0: OpenMP's default).");
DEFINE_uint64(seed, 1, "Seed of the first repetition (+1 per repetition).");
DEFINE_string(trace,
              "",
              "Appends every iteration (setup, problem, iteration, "
              "seconds, cost) of every run to this CSV file.");
DEFINE_bool(diagnose, false, "Prints where the skinning errors are.");
DEFINE_bool(body_weights, false, "Print statistics of the body's weights.");

namespace pina {
namespace {

std::vector<std::string> Split(const std::string& text) {
  std::vector<std::string> items;
  std::stringstream stream(text);
  std::string item;
  while (std::getline(stream, item, ',')) {
    if (!item.empty()) items.push_back(item);
  }
  return items;
}

std::vector<int> Widths(const std::string& text) {
  std::vector<int> widths;
  for (const std::string& item : Split(text)) widths.push_back(std::stoi(item));
  return widths;
}

void ApplySolver(const std::string& name, PretrainSolverOptions* solver) {
  solver->line_search_type = ceres::WOLFE;
  solver->use_approximate_eigenvalue_bfgs_scaling = true;
  if (name == "lbfgs") {
    solver->line_search_direction = ceres::LBFGS;
    solver->use_approximate_eigenvalue_bfgs_scaling = false;
  } else if (name == "lbfgs_scaled") {
    solver->line_search_direction = ceres::LBFGS;
  } else if (name == "ncg_armijo") {
    solver->line_search_direction = ceres::NONLINEAR_CONJUGATE_GRADIENT;
    solver->line_search_type = ceres::ARMIJO;
  } else if (name == "bfgs") {
    solver->line_search_direction = ceres::BFGS;
    solver->use_approximate_eigenvalue_bfgs_scaling = false;
  } else if (name == "bfgs_scaled") {
    solver->line_search_direction = ceres::BFGS;
  } else if (name == "ncg") {
    solver->line_search_direction = ceres::NONLINEAR_CONJUGATE_GRADIENT;
    solver->nonlinear_conjugate_gradient_type = ceres::POLAK_RIBIERE;
  } else if (name == "ncg_fr") {
    solver->line_search_direction = ceres::NONLINEAR_CONJUGATE_GRADIENT;
    solver->nonlinear_conjugate_gradient_type = ceres::FLETCHER_REEVES;
  } else {
    PINA_INPUT_CHECK(false, "--setups: unknown solver '", name, "'");
  }
}

// "a" (both problems) or "a+b" (skinning a, shape b).
void ApplySetup(const std::string& name, PretrainOptions* options) {
  if (name == "default") return;
  const size_t plus = name.find('+');
  ApplySolver(name.substr(0, plus), &options->skinning_solver);
  ApplySolver(plus == std::string::npos ? name : name.substr(plus + 1),
              &options->shape_solver);
  if (FLAGS_lbfgs_rank > 0) {
    options->skinning_solver.max_lbfgs_rank = FLAGS_lbfgs_rank;
    options->shape_solver.max_lbfgs_rank = FLAGS_lbfgs_rank;
  }
}

// User + system time of the process (both threads).
double CpuSeconds() {
  rusage usage;
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_utime.tv_sec + 1e-6 * usage.ru_utime.tv_usec +
         usage.ru_stime.tv_sec + 1e-6 * usage.ru_stime.tv_usec;
}

double Median(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  const size_t n = values.size();
  return n % 2 == 1 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
}
double Min(const std::vector<double>& values) {
  return *std::min_element(values.begin(), values.end());
}

// How smooth and how mixed the body's weights are: a network can only be as
// close as the field is representable.
void PrintBodyWeights(const BodyModel& body) {
  const Eigen::MatrixXd& w = body.skinning_weights;
  double nonzero = 0, max_weight = 0;
  int one_hot = 0;
  for (int v = 0; v < w.rows(); ++v) {
    nonzero += (w.row(v).array() > 0).count();
    max_weight += w.row(v).maxCoeff();
    one_hot += w.row(v).maxCoeff() > 0.99;
  }
  printf(
      "body weights: %d vertices, %.2f non-zero bones per vertex, "
      "mean max weight %.3f, %.1f%% vertices one-hot (> 0.99)\n",
      static_cast<int>(w.rows()),
      nonzero / w.rows(),
      max_weight / w.rows(),
      100.0 * one_hot / w.rows());
}

// Per-point skinning L1 percentiles of `avatar` on held-out surface points,
// and the (target bone -> predicted bone) pairs of the points with L1 > 0.5.
void Diagnose(const BodyModel& body, const Avatar& avatar) {
  const TriangleMesh mesh =
      CanonicalBodyMesh(body, avatar.betas, avatar.canonical_pose);
  const SurfaceSamples surface = SampleSurface(mesh, 4000, 12345);
  Eigen::MatrixXd points(3, surface.size());
  Eigen::MatrixXd target = Eigen::MatrixXd::Zero(kNumJoints, surface.size());
  for (int s = 0; s < surface.size(); ++s) {
    points.col(s) = surface.points[s];
    const Eigen::Vector3i face = mesh.faces[surface.faces[s]];
    for (int c = 0; c < 3; ++c) {
      target.col(s) += surface.barycentrics[s][c] *
                       body.skinning_weights.row(face[c]).transpose();
    }
  }
  const SkinningNetwork network(avatar.skinning_options);
  Eigen::MatrixXd weights;
  network.Weights(avatar.skinning_parameters.data(), points, &weights, nullptr);
  std::vector<double> l1(surface.size());
  std::map<std::pair<int, int>, int> pairs;
  double above[3] = {0, 0, 0};
  for (int s = 0; s < surface.size(); ++s) {
    l1[s] = (weights.col(s) - target.col(s)).cwiseAbs().sum();
    above[0] += l1[s] > 0.1;
    above[1] += l1[s] > 0.5;
    above[2] += l1[s] > 1.0;
    if (l1[s] > 0.5) {
      int t, p;
      target.col(s).maxCoeff(&t);
      weights.col(s).maxCoeff(&p);
      ++pairs[{t, p}];
    }
  }
  std::vector<double> sorted = l1;
  std::sort(sorted.begin(), sorted.end());
  double sum = 0;
  for (double v : l1) sum += v;
  printf(
      "skinning L1 mean %.4f, median %.4f, p90 %.4f, p99 %.4f; "
      "> 0.1: %.1f%%, > 0.5: %.1f%%, > 1: %.1f%%\n",
      sum / l1.size(),
      sorted[l1.size() / 2],
      sorted[l1.size() * 9 / 10],
      sorted[l1.size() * 99 / 100],
      100 * above[0] / l1.size(),
      100 * above[1] / l1.size(),
      100 * above[2] / l1.size());
  std::vector<std::pair<int, std::pair<int, int>>> ranked;
  for (const auto& [pair, count] : pairs) ranked.push_back({count, pair});
  std::sort(ranked.rbegin(), ranked.rend());
  printf("points with L1 > 0.5 by (target bone -> predicted bone):");
  for (size_t i = 0; i < std::min<size_t>(12, ranked.size()); ++i) {
    printf(" %d->%d: %d",
           ranked[i].second.first,
           ranked[i].second.second,
           ranked[i].first);
  }
  printf("\n");
}

int Run() {
  if (FLAGS_threads > 0) {
    SetNumThreads(FLAGS_threads);
    Eigen::setNbThreads(FLAGS_threads);
  }
  const BodyModel body = MakeDefaultBody();
  if (FLAGS_body_weights) {
    PrintBodyWeights(body);
    return 0;
  }
  Avatar avatar;
  avatar.shape_options.hidden_widths = Widths(FLAGS_shape_widths);
  avatar.shape_options.skip_layers.clear();
  if (FLAGS_shape_skip_layer > 0)
    avatar.shape_options.skip_layers = {FLAGS_shape_skip_layer};
  avatar.shape_options.num_frequencies = FLAGS_num_frequencies;
  avatar.skinning_options.hidden_widths = Widths(FLAGS_skinning_widths);

  PretrainOptions base;
  if (FLAGS_max_iterations > 0) base.max_iterations = FLAGS_max_iterations;
  if (FLAGS_num_near_surface_points >= 0)
    base.num_near_surface_points = FLAGS_num_near_surface_points;
  if (FLAGS_num_uniform_points >= 0)
    base.num_uniform_points = FLAGS_num_uniform_points;
  if (FLAGS_num_eikonal_points >= 0)
    base.num_eikonal_points = FLAGS_num_eikonal_points;
  if (FLAGS_num_skinning_points >= 0)
    base.num_skinning_points = FLAGS_num_skinning_points;
  if (FLAGS_eikonal_weight >= 0) base.eikonal_weight = FLAGS_eikonal_weight;
  if (FLAGS_skinning_loss == "squared") {
    base.skinning_loss = PretrainSkinningLoss::kSquared;
  } else if (FLAGS_skinning_loss == "kl") {
    base.skinning_loss = PretrainSkinningLoss::kKlDivergence;
  } else {
    PINA_INPUT_CHECK(FLAGS_skinning_loss.empty(),
                     "--skinning_loss: unknown '",
                     FLAGS_skinning_loss,
                     "'");
  }
  if (FLAGS_bone_weight >= 0) base.bone_weight = FLAGS_bone_weight;
  if (FLAGS_bone_points_per_bone >= 0)
    base.bone_points_per_bone = FLAGS_bone_points_per_bone;
  if (FLAGS_skinning_time_fraction >= 0)
    base.skinning_time_fraction = FLAGS_skinning_time_fraction;
  base.concurrent_solves = FLAGS_concurrent;
  base.spherical_quadrature_init = FLAGS_quadrature_init;

  printf(
      "setup,time_limit,repetition,wall_s,sdf_rms_mm,skinning_l1,"
      "skin_iters,skin_evals,skin_s,shape_iters,shape_evals,shape_s,"
      "shape_eval_s,skin_cost,shape_cost,cpu_s\n");
  struct Cell {
    std::vector<double> sdf, l1, wall, shape_iters, skin_iters;
  };
  std::map<std::pair<std::string, double>, Cell> cells;
  std::vector<std::pair<std::string, double>> order;
  for (const std::string& setup : Split(FLAGS_setups)) {
    for (const std::string& limit_text : Split(FLAGS_time_limits)) {
      const double limit = std::stod(limit_text);
      order.emplace_back(setup, limit);
      for (int rep = 0; rep < FLAGS_repetitions; ++rep) {
        PretrainOptions options = base;
        ApplySetup(setup, &options);
        options.time_limit_seconds = limit;
        options.seed = FLAGS_seed + rep;
        const double cpu_start = CpuSeconds();
        const auto start = std::chrono::steady_clock::now();
        const PretrainResult result = PretrainAvatar(body, avatar, options);
        const double wall = std::chrono::duration<double>(
                                std::chrono::steady_clock::now() - start)
                                .count();
        const double cpu = CpuSeconds() - cpu_start;
        if (FLAGS_diagnose) Diagnose(body, result.avatar);
        if (!FLAGS_trace.empty()) {
          FILE* trace = fopen(FLAGS_trace.c_str(), "a");
          PINA_INPUT_CHECK(trace != nullptr, FLAGS_trace, ": cannot write");
          for (const PretrainIteration& row : result.iterations) {
            fprintf(trace,
                    "%s,%g,%d,%s,%d,%.3f,%.6g,%.4g\n",
                    setup.c_str(),
                    limit,
                    rep,
                    row.problem.c_str(),
                    row.iteration,
                    row.seconds,
                    row.cost,
                    row.gradient_norm);
          }
          fclose(trace);
        }
        const PretrainSolveStats& skin = result.solves[0];
        const PretrainSolveStats& shape = result.solves[1];
        printf(
            "%s,%g,%d,%.1f,%.3f,%.4f,%d,%d,%.1f,%d,%d,%.1f,%.1f,%.4g,%.4g,%."
            "1f\n",
            setup.c_str(),
            limit,
            rep,
            wall,
            1000 * result.final_errors.near_surface_sdf_rms,
            result.final_errors.skinning_l1,
            skin.iterations,
            skin.cost_evaluations + skin.gradient_evaluations,
            skin.seconds,
            shape.iterations,
            shape.cost_evaluations + shape.gradient_evaluations,
            shape.seconds,
            shape.evaluation_seconds,
            skin.final_cost,
            shape.final_cost,
            cpu);
        fflush(stdout);
        Cell& cell = cells[{setup, limit}];
        cell.sdf.push_back(1000 * result.final_errors.near_surface_sdf_rms);
        cell.l1.push_back(result.final_errors.skinning_l1);
        cell.wall.push_back(wall);
        cell.shape_iters.push_back(shape.iterations);
        cell.skin_iters.push_back(skin.iterations);
      }
    }
  }
  printf(
      "\n| set-up | budget (s) | wall (s) min / median | SDF RMS (mm) min / "
      "median | skinning L1 min / median | iterations skinning / shape "
      "(median) |\n|---|---|---|---|---|---|\n");
  for (const auto& key : order) {
    const Cell& c = cells[key];
    printf(
        "| %s | %g | %.1f / %.1f | %.2f / %.2f | %.3f / %.3f | %.0f / %.0f "
        "|\n",
        key.first.c_str(),
        key.second,
        Min(c.wall),
        Median(c.wall),
        Min(c.sdf),
        Median(c.sdf),
        Min(c.l1),
        Median(c.l1),
        Median(c.skin_iters),
        Median(c.shape_iters));
  }
  return 0;
}

}  // namespace
}  // namespace pina

int main(int argc, char** argv) {
  // As pina_pretrain does (see there): keep freed network workspaces in the
  // heap instead of returning them to the kernel after every evaluation.
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  return pina::RunTool(argc,
                       argv,
                       "Stage-1 pretraining errors against the wall clock.\n"
                       "  pretrain_bench --setups=lbfgs,lbfgs_scaled "
                       "--time_limits=20,60",
                       pina::Run);
}
