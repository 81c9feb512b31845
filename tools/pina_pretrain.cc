// pina_pretrain: stage 1 of PINA, the shape and skinning networks pretrained in
// canonical space on the proxy body (see pina_ceres/fit/pretrain.h).
//
//   pina_pretrain --output_dir=OUT [--body_model=smpl.npz] [--time_limit=60]
//
// writes OUT/pretrained.avatar, OUT/canonical.ply (the avatar's zero level
// set), OUT/canonical_body.ply (the proxy body), OUT/losses.csv (stage
// pretrain_skinning / pretrain_shape, iteration, seconds, loss, gradient norm),
// OUT/losses.png (its loss curves over time) and OUT/pina_pretrain.log.
#include <gflags/gflags.h>
#include <glog/logging.h>
#include <malloc.h>

#include <cstdio>
#include <sstream>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/data/sequence_flags.h"  // --body_model.
#include "pina_ceres/fit/avatar.h"
#include "pina_ceres/fit/pretrain.h"
#include "pina_ceres/geometry/mesh_io.h"
#include "pina_ceres/io/loss_plot.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "pina_ceres/util/tool_main.h"

// "96,96,96,96": a --*_widths flag's text.
static std::string JoinWidths(const std::vector<int>& widths) {
  std::string text;
  for (int width : widths) {
    text += (text.empty() ? "" : ",") + std::to_string(width);
  }
  return text;
}

DEFINE_string(
    output_dir,
    "",
    "Folder for pretrained.avatar, meshes, losses.csv/.png and the log.");
DEFINE_string(betas,
              "",
              "Comma-separated shape coefficients (empty = mean shape).");
// Network sizes: DefaultAvatarLayout() (fit/pretrain.h). Network and sample
// defaults by measurement (BENCHMARKS.md "Stage-1
// pretraining", bench/pretrain_bench.cc; 2-core Xeon, 60 s): the shape network
// 96 x 4 reached 1.3 mm near-surface SDF RMS where 128 x 4 reached 1.8 mm and
// 64 x 4 1.8 mm in the same time (256 x 4 gets too few iterations), and 4000 +
// 1000 SDF samples beat 8000 + 2000 (1.45 vs 1.85 mm: twice the iterations)
// and 2000 + 500 (1.6 mm, overfitting). The skinning network 64 x 3 reached a
// skinning L1 of 0.014, 128 x 4 0.022.
DEFINE_string(
    shape_widths,
    JoinWidths(pina::DefaultAvatarLayout().shape_options.hidden_widths).c_str(),
    "Hidden widths of the shape network.");
DEFINE_int32(shape_skip_layer,
             pina::DefaultAvatarLayout().shape_options.skip_layers.empty()
                 ? 0
                 : pina::DefaultAvatarLayout().shape_options.skip_layers[0],
             "Layer that gets the input again (0 = none).");
DEFINE_int32(num_frequencies,
             pina::DefaultAvatarLayout().shape_options.num_frequencies,
             "Positional-encoding frequencies of the shape network.");
DEFINE_bool(pose_conditioning,
            true,
            "Condition the shape network on the 69 body-pose values (PINA). "
            "Stage 1 trains no pose dependence (the weights of the pose input "
            "stay zero), stage 2 learns it from the frames; off: a network "
            "without pose input.");
DEFINE_string(
    skinning_widths,
    JoinWidths(pina::DefaultAvatarLayout().skinning_options.hidden_widths)
        .c_str(),
    "Hidden widths of the skinning network.");
DEFINE_double(time_limit,
              60.0,
              "Seconds of pretraining (sampling and both solves; the final "
              "evaluation and the mesh extraction come on top).");
DEFINE_int32(max_iterations, 5000, "Iterations per network at most.");
DEFINE_int32(num_near_surface_points, 4000, "Near-surface SDF samples.");
DEFINE_int32(num_uniform_points,
             1000,
             "Uniform SDF samples in the padded body box.");
// Solvers by measurement (BENCHMARKS.md, "Stage-1 pretraining"; 60 s): L-BFGS
// with the s'y/y'y initial Hessian scaling reached a skinning L1 of 0.018
// (0.027 without) at the same SDF RMS; nonlinear conjugate gradients 0.07-0.09
// and 4.9 mm.
DEFINE_string(skinning_solver,
              "lbfgs_scaled",
              "Ceres line-search minimiser of the skinning network: lbfgs "
              "(L-BFGS, Wolfe line search, identity initial Hessian), "
              "lbfgs_scaled (the same with the s'y/y'y initial Hessian "
              "scaling) or ncg (nonlinear conjugate gradients, "
              "Polak-Ribiere).");
DEFINE_string(shape_solver,
              "lbfgs",
              "Ceres line-search minimiser of the shape network (as "
              "--skinning_solver).");
DEFINE_bool(concurrent_solves,
            true,
            "Train the two networks at the same time, one thread each (with "
            "at least 2 threads); otherwise one after the other.");
DEFINE_int32(mesh_resolution,
             128,
             "Grid samples along the longest side for canonical.ply.");
DEFINE_uint64(seed, 1, "Random seed.");

namespace pina {
namespace {

std::vector<double> ParseList(const std::string& flag,
                              const std::string& text) {
  std::vector<double> values;
  std::stringstream stream(text);
  std::string item;
  while (std::getline(stream, item, ',')) {
    size_t used = 0;
    double value = 0;
    try {
      value = std::stod(item, &used);
    } catch (const std::logic_error&) {
      used = 0;
    }
    PINA_INPUT_CHECK(used == item.size() && used > 0,
                     "--",
                     flag,
                     ": '",
                     item,
                     "' is not a number");
    values.push_back(value);
  }
  return values;
}

std::vector<int> ParseWidths(const std::string& flag, const std::string& text) {
  std::vector<int> widths;
  for (double value : ParseList(flag, text)) {
    PINA_INPUT_CHECK(value >= 1 && value == static_cast<int>(value),
                     "--",
                     flag,
                     ": widths must be positive whole numbers");
    widths.push_back(static_cast<int>(value));
  }
  PINA_INPUT_CHECK(!widths.empty(), "--", flag, " is empty");
  return widths;
}

PretrainSolverOptions ParseSolver(const std::string& flag,
                                  const std::string& name) {
  PretrainSolverOptions solver;
  if (name == "lbfgs") {
    solver.line_search_direction = ceres::LBFGS;
  } else if (name == "lbfgs_scaled") {
    solver.line_search_direction = ceres::LBFGS;
    solver.use_approximate_eigenvalue_bfgs_scaling = true;
  } else if (name == "ncg") {
    solver.line_search_direction = ceres::NONLINEAR_CONJUGATE_GRADIENT;
    solver.nonlinear_conjugate_gradient_type = ceres::POLAK_RIBIERE;
  } else {
    PINA_INPUT_CHECK(false,
                     "--",
                     flag,
                     ": '",
                     name,
                     "' is none of lbfgs, lbfgs_scaled, ncg");
  }
  return solver;
}

int Run() {
  const std::string output_dir = ResolveFlagPath("output_dir");
  PINA_INPUT_CHECK(!output_dir.empty(),
                   "no output folder given (--output_dir)");
  PINA_INPUT_CHECK(FLAGS_time_limit > 0 && FLAGS_max_iterations > 0,
                   "--time_limit and --max_iterations must be positive");
  PINA_INPUT_CHECK(FLAGS_mesh_resolution >= 8,
                   "--mesh_resolution must be at least 8");
  PINA_INPUT_CHECK(
      FLAGS_num_near_surface_points > 0 && FLAGS_num_uniform_points >= 0,
      "sample counts must be positive");
  const BodyModel body = LoadBodyModelOrDefault(ResolveFlagPath("body_model"));

  Avatar avatar;
  avatar.body_model = ResolveFlagPath("body_model");
  const std::vector<double> betas = ParseList("betas", FLAGS_betas);
  PINA_INPUT_CHECK(static_cast<int>(betas.size()) <= body.num_betas(),
                   "--betas: ",
                   betas.size(),
                   " values but the body model has ",
                   body.num_betas());
  avatar.betas = Eigen::Map<const Eigen::VectorXd>(betas.data(), betas.size());
  avatar.shape_options.hidden_widths =
      ParseWidths("shape_widths", FLAGS_shape_widths);
  const int num_shape_layers =
      static_cast<int>(avatar.shape_options.hidden_widths.size());
  PINA_INPUT_CHECK(
      FLAGS_shape_skip_layer >= 0 && FLAGS_shape_skip_layer <= num_shape_layers,
      "--shape_skip_layer must be in 0..",
      num_shape_layers);
  avatar.shape_options.skip_layers.clear();
  if (FLAGS_shape_skip_layer > 0)
    avatar.shape_options.skip_layers = {FLAGS_shape_skip_layer};
  PINA_INPUT_CHECK(FLAGS_num_frequencies >= 0 && FLAGS_num_frequencies <= 12,
                   "--num_frequencies must be in 0..12");
  avatar.shape_options.num_frequencies = FLAGS_num_frequencies;
  avatar.shape_options.pose_conditioning = FLAGS_pose_conditioning;
  avatar.skinning_options.hidden_widths =
      ParseWidths("skinning_widths", FLAGS_skinning_widths);

  PretrainOptions options;
  options.time_limit_seconds = FLAGS_time_limit;
  options.max_iterations = FLAGS_max_iterations;
  options.num_near_surface_points = FLAGS_num_near_surface_points;
  options.num_uniform_points = FLAGS_num_uniform_points;
  options.seed = FLAGS_seed;
  options.skinning_solver =
      ParseSolver("skinning_solver", FLAGS_skinning_solver);
  options.shape_solver = ParseSolver("shape_solver", FLAGS_shape_solver);
  options.concurrent_solves = FLAGS_concurrent_solves;

  CreateDirectories(output_dir);
  LogToFile(JoinPath(output_dir, "pina_pretrain.log"));
  LOG(INFO) << "pina_pretrain: body '" << body.source << "' ("
            << body.num_vertices() << " vertices), shape network "
            << FLAGS_shape_widths << ", skinning network "
            << FLAGS_skinning_widths << ", " << FLAGS_time_limit
            << " s at most";
  const PretrainResult result =
      PretrainAvatar(body, avatar, options, [](const PretrainIteration& row) {
        if (row.iteration % 25 != 0) return;
        LOG(INFO) << "stage 1 (canonical pretraining): iteration "
                  << row.iteration << ", loss " << row.cost << ", "
                  << row.seconds << " s, about "
                  << std::max(0.0, FLAGS_time_limit - row.seconds) << " s left";
      });
  LOG(INFO) << "stage 1 done: " << result.solver_report;
  LOG(INFO) << "near-surface SDF RMS "
            << 1000 * result.initial_errors.near_surface_sdf_rms << " mm -> "
            << 1000 * result.final_errors.near_surface_sdf_rms
            << " mm; skinning L1 " << result.initial_errors.skinning_l1
            << " -> " << result.final_errors.skinning_l1;

  WriteAvatar(JoinPath(output_dir, "pretrained.avatar"), result.avatar);
  const TriangleMesh body_mesh =
      CanonicalBodyMesh(body, avatar.betas, avatar.canonical_pose);
  WriteMesh(JoinPath(output_dir, "canonical_body.ply"), body_mesh);
  Eigen::Vector3d box_min, box_max;
  body_mesh.BoundingBox(&box_min, &box_max);
  const Eigen::Vector3d padding = Eigen::Vector3d::Constant(0.05);
  WriteMesh(JoinPath(output_dir, "canonical.ply"),
            ExtractCanonicalMesh(result.avatar,
                                 box_min - padding,
                                 box_max + padding,
                                 FLAGS_mesh_resolution));
  std::ostringstream csv;
  csv << "stage,iteration,seconds,loss,gradient_norm\n";
  for (const PretrainIteration& row : result.iterations) {
    csv << "pretrain_" << row.problem << ',' << row.iteration << ','
        << row.seconds << ',' << row.cost << ',' << row.gradient_norm << '\n';
  }
  WriteStringAtomically(JoinPath(output_dir, "losses.csv"), csv.str());
  WriteLossPlot(JoinPath(output_dir, "losses.png"),
                ParseLossesCsv(csv.str(), "losses.csv"),
                LossPlotOptions());
  LOG(INFO) << "wrote " << JoinPath(output_dir, "pretrained.avatar")
            << " and canonical.ply";
  return 0;
}

}  // namespace
}  // namespace pina

int main(int argc, char** argv) {
  // Keep freed blocks in the heap: every loss evaluation allocates its network
  // workspaces (megabytes) afresh, and glibc's default returns them to the
  // kernel, so that each evaluation page-faults them back in. Measured
  // (bench/pretrain_bench.cc, skinning network 64 x 3, 300 iterations, one
  // thread): 8.2 s -> 4.9 s, with identical results.
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  return pina::RunTool(
      argc,
      argv,
      "Stage 1 of PINA: pretrains an avatar's shape and skinning networks in "
      "canonical space on the proxy body (the default body, or --body_model); "
      "writes pretrained.avatar, canonical.ply (its zero level set), "
      "canonical_body.ply, losses.csv, losses.png (its loss curves) and "
      "pina_pretrain.log.\n"
      "\n"
      "Example:\n"
      "  pina_pretrain --output_dir=out/pretrain --time_limit=60",
      {"body_model"},
      pina::Run);
}
