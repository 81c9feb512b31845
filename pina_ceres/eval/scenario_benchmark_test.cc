// The scenario benchmark on a tiny scenario folder written here (the layout
// of pina_synth's output) whose ground truth is the posed default body
// itself: the true-pose baseline must then score IoU 1 and Chamfer 0, the
// initial-pose baseline (perturbed poses) worse, and a mesh-folder method
// holding copies of the GT perfect scores. Plus frame selection, layout
// errors and the table formats.
#include "pina_ceres/eval/scenario_benchmark.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/geometry/mesh_io.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

namespace pina {
namespace {

namespace fs = std::filesystem;

const BodyModel& DefaultBody() {
  static const BodyModel* const body = new BodyModel(MakeDefaultBody());
  return *body;
}

std::string FrameName(int frame) {
  char name[32];
  std::snprintf(name, sizeof(name), "%06d.ply", frame);
  return name;
}

PoseSequence Motion(int num_frames, double phase) {
  PoseSequence motion;
  for (int i = 0; i < num_frames; ++i) {
    PoseVector pose = PoseVector::Zero();
    pose.segment<3>(3 * 16) = EulerXYZToAxisAngle(0, 0, -0.6 - phase - 0.1 * i);
    pose.segment<3>(3 * 4) = EulerXYZToAxisAngle(0.3 + phase, 0, 0);
    motion.poses.push_back(pose);
    motion.translations.push_back(Eigen::Vector3d(0.01 * i, 0, 0));
  }
  motion.betas = Eigen::VectorXd::Zero(10);
  motion.betas[0] = 0.5;
  return motion;
}

// ROOT/NAME/... as pina_synth writes it, GT = the posed default body;
// the initial poses turn the root by 10 degrees and shift it by 3 cm.
std::string WriteScenario(const std::string& root,
                          const std::string& name,
                          int num_frames,
                          int num_test_frames) {
  const std::string dir = JoinPath(root, name);
  CreateDirectories(JoinPath(dir, "gt/train"));
  CreateDirectories(JoinPath(dir, "gt/test"));
  const PoseSequence truth = Motion(num_frames, 0.0);
  PoseSequence initial = truth;
  for (int i = 0; i < num_frames; ++i) {
    initial.poses[i].head<3>() = EulerXYZToAxisAngle(0, 0.17, 0);
    initial.translations[i].z() += 0.03;
  }
  const PoseSequence test = Motion(num_test_frames, 0.4);
  WritePoseSequence(JoinPath(dir, "gt_poses.npz"), truth);
  WritePoseSequence(JoinPath(dir, "init_poses.npz"), initial);
  WritePoseSequence(JoinPath(dir, "gt/test_poses.npz"), test);
  const BodyPoser poser(DefaultBody(), truth.betas);
  for (int i = 0; i < num_frames; ++i) {
    WriteMesh(JoinPath(dir, "gt/train/" + FrameName(i)),
              poser.PosedMesh(truth.poses[i], truth.translations[i]));
  }
  for (int i = 0; i < num_test_frames; ++i) {
    WriteMesh(JoinPath(dir, "gt/test/" + FrameName(i)),
              poser.PosedMesh(test.poses[i], test.translations[i]));
  }
  WriteMesh(JoinPath(dir, "gt/canonical.ply"),
            poser.PosedMesh(DaPose(), Eigen::Vector3d::Zero()));
  std::ofstream(JoinPath(dir, "seq.flags")) << "--depth_dir=depth\n";
  return dir;
}

BenchmarkOptions FastOptions() {
  BenchmarkOptions options;
  options.metrics.num_samples = 5000;
  options.max_frames = 2;
  return options;
}

TEST(ScenarioBenchmark, BaselinesOnAScenarioWhoseTruthIsTheProxyBody) {
  const std::string root = MakeTestDir();
  WriteScenario(root, "tight_clean", 3, 2);
  std::ofstream(JoinPath(root, "not_a_scenario.txt")) << "x";
  CreateDirectories(JoinPath(root, "no_flags"));
  const std::vector<std::string> dirs = FindScenarioDirs(root);
  ASSERT_EQ(dirs.size(), 1u);
  const Scenario scenario = ReadScenario(dirs[0]);
  EXPECT_EQ(scenario.name, "tight_clean");
  ASSERT_EQ(scenario.train_frames.size(), 3u);
  ASSERT_EQ(scenario.test_frames.size(), 2u);
  EXPECT_EQ(scenario.train_frames[2].frame, 2);

  const ProxyBodyMethod initial(DefaultBody(),
                                ProxyBodyMethod::Poses::kInitial);
  const ProxyBodyMethod truth(DefaultBody(), ProxyBodyMethod::Poses::kTrue);
  const std::vector<BenchmarkRow> rows =
      RunScenarioBenchmark(scenario, {&initial, &truth}, FastOptions());
  ASSERT_EQ(rows.size(), 4u);  // 2 methods x 2 splits.
  const BenchmarkRow& initial_train = rows[0];
  const BenchmarkRow& truth_train = rows[1];
  const BenchmarkRow& initial_test = rows[2];
  const BenchmarkRow& truth_test = rows[3];
  EXPECT_EQ(truth_train.split, "train");
  EXPECT_EQ(truth_train.num_frames, 2);  // max_frames.
  EXPECT_EQ(truth_train.mean.iou, 1.0);
  EXPECT_LT(truth_train.mean.chamfer_l2_cm, 1e-6);
  EXPECT_GT(truth_train.mean.normal_consistency, 1 - 1e-9);
  // 10 degrees and 3 cm off: clearly worse, but the same body.
  EXPECT_LT(initial_train.mean.iou, 0.9);
  EXPECT_GT(initial_train.mean.iou, 0.2);
  EXPECT_GT(initial_train.mean.chamfer_l2_cm, 1.0);
  EXPECT_LT(initial_train.mean.normal_consistency,
            truth_train.mean.normal_consistency);
  // The unseen motion has no initial poses: both baselines use the truth,
  // and the row says so.
  EXPECT_EQ(truth_test.split, "test");
  EXPECT_NE(initial_test.split.find("true poses"), std::string::npos);
  EXPECT_EQ(initial_test.mean.iou, 1.0);
  EXPECT_EQ(truth_test.mean.iou, 1.0);
  EXPECT_GT(truth_train.wall_seconds, 0.0);
  EXPECT_GT(truth_train.peak_memory_mb, 1.0);

  const std::string table = BenchmarkTableMarkdown(rows, FastOptions());
  EXPECT_NE(table.find("| scenario | method | split | frames | IoU | C-L2 (cm) "
                       "| NC | volume IoU | wall (s) | peak (MB) |"),
            std::string::npos);
  EXPECT_NE(table.find("| tight_clean | proxy body, true poses | train | 2 | "
                       "1.0000 | 0.000 | 1.0000 | 1.0000 |"),
            std::string::npos)
      << table;
  const std::string csv = BenchmarkTableCsv(rows);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 5);
  EXPECT_EQ(csv.rfind("scenario,method,split,frames,iou,", 0), 0u);
}

// A method that counts the meshes it is asked for.
class CountingMethod : public BenchmarkMethod {
 public:
  explicit CountingMethod(const BenchmarkMethod& inner) : inner_(inner) {}
  std::string name() const override { return inner_.name(); }
  std::string SplitNote(BenchmarkSplit split) const override {
    return inner_.SplitNote(split);
  }
  std::string MeshSource(BenchmarkSplit split) const override {
    return inner_.MeshSource(split);
  }
  TriangleMesh PredictedMesh(const Scenario& scenario,
                             BenchmarkSplit split,
                             int frame) const override {
    ++calls[static_cast<int>(split)];
    return inner_.PredictedMesh(scenario, split, frame);
  }
  mutable int calls[2] = {0, 0};  // Per split.

 private:
  const BenchmarkMethod& inner_;
};

TEST(ScenarioBenchmark, MethodsWithTheSameMeshesAreScoredOnce) {
  const std::string root = MakeTestDir();
  const Scenario scenario =
      ReadScenario(WriteScenario(root, "tight_clean", 2, 2));
  const ProxyBodyMethod initial(DefaultBody(),
                                ProxyBodyMethod::Poses::kInitial);
  const ProxyBodyMethod truth(DefaultBody(), ProxyBodyMethod::Poses::kTrue);
  EXPECT_NE(initial.MeshSource(BenchmarkSplit::kTrain),
            truth.MeshSource(BenchmarkSplit::kTrain));
  EXPECT_EQ(initial.MeshSource(BenchmarkSplit::kTest),
            truth.MeshSource(BenchmarkSplit::kTest));
  // Another body with the same poses is another source.
  const BodyModel other_body = DefaultBody();
  EXPECT_NE(ProxyBodyMethod(other_body, ProxyBodyMethod::Poses::kTrue)
                .MeshSource(BenchmarkSplit::kTest),
            truth.MeshSource(BenchmarkSplit::kTest));

  const CountingMethod counted_initial(initial);
  const CountingMethod counted_truth(truth);
  const std::vector<BenchmarkRow> rows = RunScenarioBenchmark(
      scenario, {&counted_initial, &counted_truth}, FastOptions());
  ASSERT_EQ(rows.size(), 4u);
  EXPECT_EQ(counted_initial.calls[0], 2);  // Train: its own poses.
  EXPECT_EQ(counted_truth.calls[0], 2);
  // Test: the same (true-pose) meshes, produced for the first method only.
  EXPECT_EQ(counted_initial.calls[1], 2);
  EXPECT_EQ(counted_truth.calls[1], 0);
  const BenchmarkRow& initial_test = rows[2];
  const BenchmarkRow& truth_test = rows[3];
  EXPECT_EQ(initial_test.method, "proxy body, initial poses");
  EXPECT_NE(initial_test.split.find("true poses"), std::string::npos);
  EXPECT_EQ(initial_test.num_frames, 2);
  EXPECT_EQ(initial_test.mean.iou, truth_test.mean.iou);
  EXPECT_EQ(initial_test.mean.chamfer_l2_cm, truth_test.mean.chamfer_l2_cm);
  EXPECT_EQ(initial_test.mean.normal_consistency,
            truth_test.mean.normal_consistency);
  EXPECT_GT(initial_test.wall_seconds, 0.0);
  EXPECT_EQ(truth_test.wall_seconds, 0.0);  // Copied.
  // The train rows differ (the initial poses are off).
  EXPECT_LT(rows[0].mean.iou, rows[1].mean.iou);
}

TEST(ScenarioBenchmark, MeshFolderMethodReadsAnotherToolsMeshes) {
  const std::string root = MakeTestDir();
  const Scenario scenario = ReadScenario(WriteScenario(root, "skirt", 2, 1));
  const std::string out = JoinPath(root, "fit_output");
  const MeshFolderMethod method("avatar", out);
  // Copies of the GT as the "predictions".
  for (const BenchmarkSplit split :
       {BenchmarkSplit::kTrain, BenchmarkSplit::kTest}) {
    for (const GroundTruthFrame& frame : scenario.frames(split)) {
      const std::string path = method.MeshPath(scenario, split, frame.frame);
      CreateDirectories(ParentPath(path));
      fs::copy_file(frame.mesh, path);
    }
  }
  EXPECT_EQ(method.MeshPath(scenario, BenchmarkSplit::kTest, 0),
            JoinPath(out, "skirt/meshes/test/000000.ply"));
  const std::vector<BenchmarkRow> rows =
      RunScenarioBenchmark(scenario, {&method}, FastOptions());
  ASSERT_EQ(rows.size(), 2u);
  for (const BenchmarkRow& row : rows) {
    EXPECT_EQ(row.method, "avatar");
    EXPECT_EQ(row.mean.iou, 1.0);
  }
  // A missing prediction is an input error naming the file.
  fs::remove(method.MeshPath(scenario, BenchmarkSplit::kTrain, 1));
  const std::string message = InputErrorMessage(
      [&] { RunScenarioBenchmark(scenario, {&method}, FastOptions()); });
  EXPECT_NE(message.find("skirt/meshes/train/000001.ply"), std::string::npos)
      << message;
}

TEST(ScenarioBenchmark, SelectFramesStridesThenSpreads) {
  std::vector<GroundTruthFrame> frames;
  for (int i = 0; i < 10; ++i) frames.push_back({i, ""});
  auto numbers = [](const std::vector<GroundTruthFrame>& selected) {
    std::vector<int> result;
    for (const GroundTruthFrame& frame : selected)
      result.push_back(frame.frame);
    return result;
  };
  EXPECT_EQ(numbers(SelectFrames(frames, 1, 0)).size(), 10u);
  EXPECT_EQ(numbers(SelectFrames(frames, 3, 0)),
            (std::vector<int>{0, 3, 6, 9}));
  EXPECT_EQ(numbers(SelectFrames(frames, 1, 3)), (std::vector<int>{0, 5, 9}));
  EXPECT_EQ(numbers(SelectFrames(frames, 2, 1)), (std::vector<int>{0}));
  EXPECT_NE(InputErrorMessage([&] { SelectFrames(frames, 0, 0); }), "");
}

TEST(ScenarioBenchmark, LayoutErrorsNameTheFile) {
  const std::string root = MakeTestDir();
  EXPECT_NE(InputErrorMessage([&] { FindScenarioDirs(root); }).find(root),
            std::string::npos);
  const std::string dir = WriteScenario(root, "jacket", 2, 1);
  // A GT frame beyond the pose rows.
  fs::copy_file(JoinPath(dir, "gt/train/000000.ply"),
                JoinPath(dir, "gt/train/000007.ply"));
  std::string message = InputErrorMessage([&] { ReadScenario(dir); });
  EXPECT_NE(message.find("gt/train/000007.ply: frame 7 has no pose row"),
            std::string::npos)
      << message;
  fs::remove(JoinPath(dir, "gt/train/000007.ply"));
  fs::remove(JoinPath(dir, "gt/test_poses.npz"));
  message = InputErrorMessage([&] { ReadScenario(dir); });
  EXPECT_NE(message.find("test_poses.npz"), std::string::npos) << message;
}

}  // namespace
}  // namespace pina
