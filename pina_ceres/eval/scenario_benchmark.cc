#include "pina_ceres/eval/scenario_benchmark.h"

#include <glog/logging.h>
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>

#include "pina_ceres/geometry/mesh_io.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"

namespace pina {
namespace {

namespace fs = std::filesystem;

// The GT meshes NNNNNN.ply of `dir`, each checked to have a row in `poses`
// (read from `poses_path`).
std::vector<GroundTruthFrame> ReadGroundTruthFrames(
    const std::string& dir,
    const PoseSequence& poses,
    const std::string& poses_path) {
  std::vector<GroundTruthFrame> frames;
  for (const std::string& path : ListFiles(dir, ".ply")) {
    const std::string stem = fs::path(path).stem().string();
    const bool numeric =
        !stem.empty() && std::all_of(stem.begin(), stem.end(), [](char c) {
          return c >= '0' && c <= '9';
        });
    PINA_INPUT_CHECK(numeric,
                     path,
                     ": expected a frame number as the file name (NNNNNN.ply)");
    const int frame = std::stoi(stem);
    PINA_INPUT_CHECK(frame < poses.num_frames(),
                     path,
                     ": frame ",
                     frame,
                     " has no pose row in '",
                     poses_path,
                     "' (",
                     poses.num_frames(),
                     " rows)");
    frames.push_back({frame, path});
  }
  PINA_INPUT_CHECK(
      !frames.empty(), dir, ": no ground-truth meshes (NNNNNN.ply)");
  return frames;
}

Eigen::VectorXd BetasOr(const PoseSequence& poses,
                        const PoseSequence& fallback) {
  return poses.betas.size() > 0 ? poses.betas : fallback.betas;
}

}  // namespace

const char* SplitName(BenchmarkSplit split) {
  return split == BenchmarkSplit::kTrain ? "train" : "test";
}

std::vector<std::string> FindScenarioDirs(const std::string& dir) {
  RequireDirectory(dir, "scenarios folder");
  std::vector<std::string> dirs;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.is_directory() &&
        fs::is_regular_file(entry.path() / "seq.flags")) {
      dirs.push_back(entry.path().string());
    }
  }
  std::sort(dirs.begin(), dirs.end());
  PINA_INPUT_CHECK(!dirs.empty(),
                   dir,
                   ": no scenario folders (sub-folders with a seq.flags)");
  return dirs;
}

Scenario ReadScenario(const std::string& dir) {
  Scenario scenario;
  scenario.dir = dir;
  scenario.name = fs::path(dir).filename().string();
  if (scenario.name.empty()) {
    scenario.name = fs::path(dir).parent_path().filename().string();
  }
  RequireFile(JoinPath(dir, "seq.flags"), "scenario sequence");
  const std::string init_path = JoinPath(dir, "init_poses.npz");
  const std::string gt_path = JoinPath(dir, "gt_poses.npz");
  RequireFile(init_path, "initial poses");
  RequireFile(gt_path, "true poses");
  scenario.init_poses = ReadPoseSequence(init_path);
  scenario.gt_poses = ReadPoseSequence(gt_path);
  PINA_INPUT_CHECK(
      scenario.init_poses.num_frames() == scenario.gt_poses.num_frames(),
      init_path,
      ": ",
      scenario.init_poses.num_frames(),
      " pose rows but '",
      gt_path,
      "' has ",
      scenario.gt_poses.num_frames());
  const std::string train_dir = JoinPath(dir, "gt/train");
  RequireDirectory(train_dir, "ground-truth training meshes");
  scenario.train_frames =
      ReadGroundTruthFrames(train_dir, scenario.gt_poses, gt_path);
  const std::string test_dir = JoinPath(dir, "gt/test");
  if (fs::is_directory(test_dir)) {
    const std::string test_poses_path = JoinPath(dir, "gt/test_poses.npz");
    RequireFile(test_poses_path, "true poses of the unseen motion");
    scenario.test_poses = ReadPoseSequence(test_poses_path);
    scenario.test_frames =
        ReadGroundTruthFrames(test_dir, scenario.test_poses, test_poses_path);
  } else {
    LOG(WARNING) << dir << ": no gt/test folder, animation is not scored";
  }
  return scenario;
}

std::vector<GroundTruthFrame> SelectFrames(
    const std::vector<GroundTruthFrame>& frames, int stride, int max_frames) {
  PINA_INPUT_CHECK(stride >= 1, "--frame_stride must be >= 1, got ", stride);
  PINA_INPUT_CHECK(max_frames >= 0, "--max_frames must be >= 0");
  std::vector<GroundTruthFrame> strided;
  for (size_t i = 0; i < frames.size(); i += stride) {
    strided.push_back(frames[i]);
  }
  if (max_frames == 0 || static_cast<int>(strided.size()) <= max_frames) {
    return strided;
  }
  std::vector<GroundTruthFrame> selected;
  const int n = static_cast<int>(strided.size());
  for (int k = 0; k < max_frames; ++k) {
    const int index =
        max_frames == 1
            ? 0
            : static_cast<int>(std::lround(static_cast<double>(k) * (n - 1) /
                                           (max_frames - 1)));
    selected.push_back(strided[index]);
  }
  return selected;
}

ProxyBodyMethod::ProxyBodyMethod(const BodyModel& body, Poses poses)
    : body_(body), poses_(poses) {}

std::string ProxyBodyMethod::name() const {
  return poses_ == Poses::kInitial ? "proxy body, initial poses"
                                   : "proxy body, true poses";
}

std::string ProxyBodyMethod::SplitNote(BenchmarkSplit split) const {
  return poses_ == Poses::kInitial && PosesOn(split) == Poses::kTrue
             ? "true poses: the unseen motion has no initial poses"
             : "";
}

ProxyBodyMethod::Poses ProxyBodyMethod::PosesOn(BenchmarkSplit split) const {
  return split == BenchmarkSplit::kTest ? Poses::kTrue : poses_;
}

std::string ProxyBodyMethod::MeshSource(BenchmarkSplit split) const {
  return StrCat(
      "proxy body ",
      static_cast<const void*>(&body_),
      PosesOn(split) == Poses::kInitial ? ", initial poses" : ", true poses");
}

TriangleMesh ProxyBodyMethod::PredictedMesh(const Scenario& scenario,
                                            BenchmarkSplit split,
                                            int frame) const {
  const PoseSequence& poses =
      split == BenchmarkSplit::kTest
          ? scenario.test_poses
          : (poses_ == Poses::kInitial ? scenario.init_poses
                                       : scenario.gt_poses);
  CHECK_LT(frame, poses.num_frames());
  const BodyPoser poser(body_, BetasOr(poses, scenario.gt_poses));
  return poser.PosedMesh(poses.poses[frame], poses.translations[frame]);
}

MeshFolderMethod::MeshFolderMethod(const std::string& name,
                                   const std::string& root)
    : name_(name), root_(root) {}

std::string MeshFolderMethod::MeshPath(const Scenario& scenario,
                                       BenchmarkSplit split,
                                       int frame) const {
  return JoinPath(JoinPath(JoinPath(JoinPath(root_, scenario.name), "meshes"),
                           SplitName(split)),
                  FrameFileName(frame, ".ply"));
}

TriangleMesh MeshFolderMethod::PredictedMesh(const Scenario& scenario,
                                             BenchmarkSplit split,
                                             int frame) const {
  const std::string path = MeshPath(scenario, split, frame);
  RequireFile(path, StrCat(name_, " mesh"));
  const TriangleMesh mesh = ReadMesh(path);
  CheckEvaluableMesh(mesh, path);
  return mesh;
}

std::vector<BenchmarkRow> RunScenarioBenchmark(
    const Scenario& scenario,
    const std::vector<const BenchmarkMethod*>& methods,
    const BenchmarkOptions& options) {
  using Clock = std::chrono::steady_clock;
  std::vector<BenchmarkRow> rows;
  for (const BenchmarkSplit split :
       {BenchmarkSplit::kTrain, BenchmarkSplit::kTest}) {
    const std::vector<GroundTruthFrame> frames = SelectFrames(
        scenario.frames(split), options.frame_stride, options.max_frames);
    if (frames.empty()) continue;
    // Every GT mesh is read and checked before the first evaluation.
    std::vector<TriangleMesh> gt_meshes;
    for (const GroundTruthFrame& frame : frames) {
      gt_meshes.push_back(ReadMesh(frame.mesh));
      CheckEvaluableMesh(gt_meshes.back(), frame.mesh);
    }
    // scored_by[m]: the first method with m's mesh source (m itself or the
    // one whose row m copies).
    std::vector<size_t> scored_by(methods.size());
    std::vector<BenchmarkRow> split_rows(methods.size());
    for (size_t m = 0; m < methods.size(); ++m) {
      scored_by[m] = m;
      for (size_t other = 0; other < m; ++other) {
        if (methods[other]->MeshSource(split) ==
            methods[m]->MeshSource(split)) {
          scored_by[m] = other;
          break;
        }
      }
      BenchmarkRow& row = split_rows[m];
      row.scenario = scenario.name;
      row.method = methods[m]->name();
      const std::string note = methods[m]->SplitNote(split);
      row.split = note.empty() ? SplitName(split)
                               : StrCat(SplitName(split), " (", note, ")");
      row.num_frames = static_cast<int>(frames.size());
    }
    double prepare_seconds = 0;
    for (size_t i = 0; i < frames.size(); ++i) {
      const auto prepare_start = Clock::now();
      const PreparedMesh truth(gt_meshes[i], options.metrics, frames[i].mesh);
      prepare_seconds +=
          std::chrono::duration<double>(Clock::now() - prepare_start).count();
      for (size_t m = 0; m < methods.size(); ++m) {
        if (scored_by[m] != m) continue;
        const auto start = Clock::now();
        BenchmarkRow& row = split_rows[m];
        const MeshMetrics metrics = EvaluateMeshes(
            methods[m]->PredictedMesh(scenario, split, frames[i].frame), truth);
        row.mean.iou += metrics.iou / frames.size();
        row.mean.volume_iou += metrics.volume_iou / frames.size();
        row.mean.chamfer_l2_cm += metrics.chamfer_l2_cm / frames.size();
        row.mean.normal_consistency +=
            metrics.normal_consistency / frames.size();
        row.wall_seconds +=
            std::chrono::duration<double>(Clock::now() - start).count();
        LOG(INFO) << scenario.name << " / " << row.method << " / "
                  << SplitName(split) << " frame " << frames[i].frame
                  << ": IoU " << metrics.iou << ", C-L2 "
                  << metrics.chamfer_l2_cm << " cm, NC "
                  << metrics.normal_consistency;
      }
    }
    LOG(INFO) << scenario.name << " / " << SplitName(split) << ": "
              << frames.size() << " ground-truth meshes prepared in "
              << prepare_seconds << " s";
    const double peak_memory_mb = PeakMemoryMb();
    for (size_t m = 0; m < methods.size(); ++m) {
      BenchmarkRow& row = split_rows[m];
      if (scored_by[m] != m) {
        row.mean = split_rows[scored_by[m]].mean;
        LOG(INFO) << scenario.name << " / " << row.method << " / "
                  << SplitName(split) << ": the meshes of '"
                  << split_rows[scored_by[m]].method << "', scores copied";
      }
      row.peak_memory_mb = peak_memory_mb;
      rows.push_back(row);
    }
  }
  return rows;
}

double PeakMemoryMb() {
  rusage usage;
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss / 1024.0;  // Linux reports kilobytes.
}

std::string BenchmarkTableMarkdown(const std::vector<BenchmarkRow>& rows,
                                   const BenchmarkOptions& options) {
  std::string text = StrCat(
      "Metrics per pina_ceres/eval/mesh_metrics.h: ",
      options.metrics.num_samples,
      " samples, seed ",
      options.metrics.seed,
      ", near-surface sigma ",
      options.metrics.near_surface_sigma,
      " m; every ",
      options.frame_stride,
      "-th GT frame (--frame_stride), at most ",
      options.max_frames == 0 ? std::string("all")
                              : std::to_string(options.max_frames),
      " per split (means over the frames). Volume IoU: the uniform points "
      "only. Wall time: producing the row's meshes and scoring them against "
      "the ground truth, prepared once per frame for all rows (not counted; "
      "a row with another row's meshes is copied: 0); peak memory: the "
      "process's peak resident size after the split.\n\n",
      "| scenario | method | split | frames | IoU | C-L2 (cm) | NC "
      "| volume IoU | wall (s) | peak (MB) |\n",
      "|---|---|---|---|---|---|---|---|---|---|\n");
  for (const BenchmarkRow& row : rows) {
    char numbers[256];
    std::snprintf(numbers,
                  sizeof(numbers),
                  "| %d | %.4f | %.3f | %.4f | %.4f | %.1f | %.0f |\n",
                  row.num_frames,
                  row.mean.iou,
                  row.mean.chamfer_l2_cm,
                  row.mean.normal_consistency,
                  row.mean.volume_iou,
                  row.wall_seconds,
                  row.peak_memory_mb);
    text += StrCat(
        "| ", row.scenario, " | ", row.method, " | ", row.split, " ", numbers);
  }
  return text;
}

std::string BenchmarkTableCsv(const std::vector<BenchmarkRow>& rows) {
  std::string text =
      "scenario,method,split,frames,iou,chamfer_l2_cm,normal_consistency,"
      "volume_iou,wall_seconds,peak_memory_mb\n";
  for (const BenchmarkRow& row : rows) {
    char numbers[256];
    std::snprintf(numbers,
                  sizeof(numbers),
                  ",%d,%.9g,%.9g,%.9g,%.9g,%.3f,%.1f\n",
                  row.num_frames,
                  row.mean.iou,
                  row.mean.chamfer_l2_cm,
                  row.mean.normal_consistency,
                  row.mean.volume_iou,
                  row.wall_seconds,
                  row.peak_memory_mb);
    text += StrCat(
        row.scenario, ",\"", row.method, "\",\"", row.split, "\"", numbers);
  }
  return text;
}

}  // namespace pina
