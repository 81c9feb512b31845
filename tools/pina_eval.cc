// pina_eval: the reconstruction metrics of a predicted mesh against ground
// truth (definitions, sample counts and seeds in pina_ceres/eval/
// mesh_metrics.h).
//
//   pina_eval --pred=pred.ply --gt=gt.ply [--csv=FILE]
//   pina_eval --pred=PRED_DIR --gt=GT_DIR [--csv=FILE]
//
// prints `IoU: x`, `Chamfer-L2 (cm): y` and `NC: z`. For two folders, every
// .ply/.obj mesh of GT_DIR is matched with the PRED_DIR mesh of the same file
// name (or the same stem with the other extension); the table has one row per
// mesh (plus the volume IoU of the uniform points alone, see
// mesh_metrics.h), and the three lines give the means. A GT mesh without a
// prediction is an error, or with --allow_missing skipped: the pairs that
// exist are scored and a line says how many were skipped and which. --csv
// writes the same numbers (atomically). Every input is checked before the
// first evaluation.
#include <gflags/gflags.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "pina_ceres/eval/mesh_metrics.h"
#include "pina_ceres/geometry/mesh_io.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "pina_ceres/util/tool_main.h"

DEFINE_string(pred, "", "Predicted mesh (.ply/.obj) or folder of meshes.");
DEFINE_string(gt, "", "Ground-truth mesh or folder (meshes matched by name).");
DEFINE_string(csv,
              "",
              "Optional CSV output (one row per mesh, then the mean).");
DEFINE_int32(num_samples,
             100000,
             "IoU points, and surface samples per mesh for Chamfer and NC.");
DEFINE_uint64(seed, 1, "Seed of every random sample.");
DEFINE_bool(allow_missing,
            false,
            "Folders: score the ground-truth meshes that have a prediction "
            "and report the others as skipped (e.g. frames a fit left out), "
            "instead of failing.");
DEFINE_double(near_surface_sigma,
              0.01,
              "Offset sigma of the near-surface IoU points (mesh units, "
              "metres).");

namespace pina {
namespace {

namespace fs = std::filesystem;

struct MeshPair {
  std::string name;  // The ground truth's file name.
  std::string pred;
  std::string gt;
};

bool IsMeshFile(const fs::path& path) {
  const std::string extension = path.extension().string();
  return extension == ".ply" || extension == ".obj";
}

struct Inputs {
  std::vector<MeshPair> pairs;
  // GT file names without a prediction (--allow_missing).
  std::vector<std::string> skipped;
};

// The GT meshes of `gt_dir` with their counterparts in `pred_dir`; those
// without one are an error unless `allow_missing`.
Inputs MatchFolders(const std::string& pred_dir,
                    const std::string& gt_dir,
                    bool allow_missing) {
  Inputs inputs;
  std::vector<MeshPair>& pairs = inputs.pairs;
  for (const std::string& gt : ListFiles(gt_dir, "")) {
    if (!IsMeshFile(gt)) continue;
    const fs::path gt_path(gt);
    const std::string name = gt_path.filename().string();
    std::string pred = JoinPath(pred_dir, name);
    if (!fs::is_regular_file(pred)) {
      const std::string other_extension =
          gt_path.extension() == ".ply" ? ".obj" : ".ply";
      const std::string other =
          JoinPath(pred_dir, gt_path.stem().string() + other_extension);
      if (allow_missing && !fs::is_regular_file(other)) {
        inputs.skipped.push_back(name);
        continue;
      }
      PINA_INPUT_CHECK(fs::is_regular_file(other),
                       pred,
                       ": no predicted mesh for ground truth '",
                       gt,
                       "' (expected the same file name in --pred, or "
                       "--allow_missing)");
      pred = other;
    }
    pairs.push_back({name, pred, gt});
  }
  PINA_INPUT_CHECK(!pairs.empty() || !inputs.skipped.empty(),
                   gt_dir,
                   ": no .ply or .obj meshes in the folder");
  PINA_INPUT_CHECK(!pairs.empty(),
                   pred_dir,
                   ": no prediction for any of the ",
                   inputs.skipped.size(),
                   " ground-truth meshes of '",
                   gt_dir,
                   "'");
  return inputs;
}

Inputs ReadInputs() {
  PINA_INPUT_CHECK(!FLAGS_pred.empty(), "--pred is required");
  PINA_INPUT_CHECK(!FLAGS_gt.empty(), "--gt is required");
  PINA_INPUT_CHECK(fs::exists(FLAGS_pred), FLAGS_pred, ": does not exist");
  PINA_INPUT_CHECK(fs::exists(FLAGS_gt), FLAGS_gt, ": does not exist");
  const bool pred_is_dir = fs::is_directory(FLAGS_pred);
  const bool gt_is_dir = fs::is_directory(FLAGS_gt);
  PINA_INPUT_CHECK(pred_is_dir == gt_is_dir,
                   pred_is_dir ? FLAGS_gt : FLAGS_pred,
                   ": expected a ",
                   pred_is_dir ? "folder" : "mesh file",
                   " like ",
                   pred_is_dir ? FLAGS_pred : FLAGS_gt);
  if (pred_is_dir) {
    return MatchFolders(FLAGS_pred, FLAGS_gt, FLAGS_allow_missing);
  }
  Inputs inputs;
  inputs.pairs = {
      {fs::path(FLAGS_gt).filename().string(), FLAGS_pred, FLAGS_gt}};
  return inputs;
}

// "skipped 1 of 3 ground-truth meshes without a prediction: c.ply".
std::string SkippedLine(const Inputs& inputs) {
  std::string line = StrCat("skipped ",
                            inputs.skipped.size(),
                            " of ",
                            inputs.skipped.size() + inputs.pairs.size(),
                            " ground-truth meshes without a prediction");
  for (size_t i = 0; i < inputs.skipped.size(); ++i) {
    line += (i == 0 ? ": " : ", ") + inputs.skipped[i];
  }
  return line + "\n";
}

TriangleMesh ReadEvaluableMesh(const std::string& path) {
  const TriangleMesh mesh = ReadMesh(path);  // Errors name the file.
  CheckEvaluableMesh(mesh, path);
  return mesh;
}

std::string CsvRow(const std::string& name, const MeshMetrics& metrics) {
  char row[512];
  std::snprintf(row,
                sizeof(row),
                "%s,%.9g,%.9g,%.9g,%.9g\n",
                name.c_str(),
                metrics.iou,
                metrics.volume_iou,
                metrics.chamfer_l2_cm,
                metrics.normal_consistency);
  return row;
}

int Run() {
  PINA_INPUT_CHECK(FLAGS_num_samples > 0, "--num_samples must be positive");
  const Inputs inputs = ReadInputs();
  const std::vector<MeshPair>& pairs = inputs.pairs;
  // Read everything first, so that a bad file fails before any work.
  std::vector<TriangleMesh> preds, gts;
  for (const MeshPair& pair : pairs) {
    preds.push_back(ReadEvaluableMesh(pair.pred));
    gts.push_back(ReadEvaluableMesh(pair.gt));
  }
  MeshMetricsOptions options;
  options.num_samples = FLAGS_num_samples;
  options.seed = FLAGS_seed;
  options.near_surface_sigma = FLAGS_near_surface_sigma;
  PINA_INPUT_CHECK(FLAGS_near_surface_sigma >= 0,
                   "--near_surface_sigma must be >= 0");

  const bool table = pairs.size() > 1 || fs::is_directory(FLAGS_gt);
  if (table) {
    std::printf(
        "| mesh | IoU | Chamfer-L2 (cm) | NC | volume IoU |\n"
        "|---|---|---|---|---|\n");
  }
  MeshMetrics mean;
  std::string csv = "file,iou,volume_iou,chamfer_l2_cm,normal_consistency\n";
  for (size_t i = 0; i < pairs.size(); ++i) {
    const MeshMetrics metrics = EvaluateMeshes(preds[i], gts[i], options);
    mean.iou += metrics.iou / pairs.size();
    mean.volume_iou += metrics.volume_iou / pairs.size();
    mean.chamfer_l2_cm += metrics.chamfer_l2_cm / pairs.size();
    mean.normal_consistency += metrics.normal_consistency / pairs.size();
    csv += CsvRow(pairs[i].name, metrics);
    if (table) {
      std::printf("| %s | %.4f | %.4f | %.4f | %.4f |\n",
                  pairs[i].name.c_str(),
                  metrics.iou,
                  metrics.chamfer_l2_cm,
                  metrics.normal_consistency,
                  metrics.volume_iou);
      std::fflush(stdout);
    }
  }
  if (table) {
    std::printf("| mean (%zu meshes) | %.4f | %.4f | %.4f | %.4f |\n\n",
                pairs.size(),
                mean.iou,
                mean.chamfer_l2_cm,
                mean.normal_consistency,
                mean.volume_iou);
    csv += CsvRow("mean", mean);
  }
  if (FLAGS_allow_missing && fs::is_directory(FLAGS_gt)) {
    std::printf("%s", SkippedLine(inputs).c_str());
  }
  std::printf("IoU: %.4f\nChamfer-L2 (cm): %.4f\nNC: %.4f\n",
              mean.iou,
              mean.chamfer_l2_cm,
              mean.normal_consistency);
  if (!FLAGS_csv.empty()) WriteStringAtomically(FLAGS_csv, csv);
  return 0;
}

}  // namespace
}  // namespace pina

int main(int argc, char** argv) {
  return pina::RunTool(
      argc,
      argv,
      "Volumetric IoU, Chamfer-L2 (cm) and normal consistency of a predicted "
      "mesh against ground truth (definitions in "
      "pina_ceres/eval/mesh_metrics.h). --pred and --gt are two meshes "
      "(.ply/.obj) or two folders whose meshes are matched by file name (one "
      "table row each, then the means); with --allow_missing, ground-truth "
      "meshes without a prediction are skipped and counted.\n"
      "\n"
      "Example:\n"
      "  pina_eval --pred=out/fit/meshes --gt=out/scenarios/tight/gt/train "
      "--allow_missing --csv=out/eval.csv",
      pina::Run);
}
