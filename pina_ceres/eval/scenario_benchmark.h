// The scenario benchmark behind tools/pina_bench: reads generated scenario
// folders (pina_synth output with ground truth), produces each method's mesh
// per evaluated frame, scores it with EvaluateMeshes (mesh_metrics.h) and
// formats the results as one Markdown table and a CSV.
//
// Scenario folder layout (written by pina_synth):
//   SCEN/seq.flags                 the input sequence (its presence marks a
//                                  scenario)
//   SCEN/init_poses.npz            initial poses of the training frames
//   SCEN/gt_poses.npz              true poses of the training frames
//   SCEN/gt/train/NNNNNN.ply       true clothed mesh of training frame NNNNNN
//                                  (world coordinates, depth/ numbering =
//                                  pose row)
//   SCEN/gt/test/NNNNNN.ply        true mesh of unseen-motion frame NNNNNN
//   SCEN/gt/test_poses.npz         true poses of the unseen motion (row NNNNNN)
//   SCEN/gt/canonical.ply          the canonical clothed mesh (not scored here)
//
// Methods: the baselines any avatar must beat are the naked proxy body (the
// default body or --body_model with the pose file's betas) posed with the
// initial poses and with the true poses. The unseen motion has no initial
// poses, so the "initial poses" baseline uses the true test poses there (its
// test rows equal the true-pose ones and are labelled so). Further methods
// (a fitted avatar) plug in as another BenchmarkMethod; MeshFolderMethod
// scores the meshes any tool wrote to OUT/<scenario>/meshes/{train,test}/
// NNNNNN.ply.
#ifndef PINA_CERES_EVAL_SCENARIO_BENCHMARK_H_
#define PINA_CERES_EVAL_SCENARIO_BENCHMARK_H_

#include <memory>
#include <string>
#include <vector>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/eval/mesh_metrics.h"
#include "pina_ceres/geometry/triangle_mesh.h"

namespace pina {

enum class BenchmarkSplit { kTrain, kTest };
// "train" (reconstruction) or "test" (animation with unseen motion).
const char* SplitName(BenchmarkSplit split);

struct GroundTruthFrame {
  int frame = 0;     // NNNNNN of the file name = pose row.
  std::string mesh;  // Path of the GT mesh.
};

struct Scenario {
  std::string name;  // Folder name.
  std::string dir;
  PoseSequence init_poses;  // Training frames.
  PoseSequence gt_poses;
  PoseSequence test_poses;                     // Unseen motion.
  std::vector<GroundTruthFrame> train_frames;  // Sorted by frame.
  std::vector<GroundTruthFrame> test_frames;

  const std::vector<GroundTruthFrame>& frames(BenchmarkSplit split) const {
    return split == BenchmarkSplit::kTrain ? train_frames : test_frames;
  }
};

// The sub-folders of `dir` holding a seq.flags, sorted by name; InputError
// when there is none.
std::vector<std::string> FindScenarioDirs(const std::string& dir);
// Reads and checks the layout above (missing files, GT frames without a pose
// row); errors name the file.
Scenario ReadScenario(const std::string& dir);

// Frames to score: every `stride`-th GT frame, then at most `max_frames` of
// those (evenly spaced, first and last included; 0 = all).
std::vector<GroundTruthFrame> SelectFrames(
    const std::vector<GroundTruthFrame>& frames, int stride, int max_frames);

// A way to produce the mesh of a scenario frame: one row group per method.
class BenchmarkMethod {
 public:
  virtual ~BenchmarkMethod() = default;
  virtual std::string name() const = 0;
  // A note for the table's split cell ("" when none), e.g. that the initial-
  // pose baseline uses true poses on the unseen motion.
  virtual std::string SplitNote(BenchmarkSplit split) const { return ""; }
  // The method's mesh of `frame` of `split`, in the GT's world coordinates.
  virtual TriangleMesh PredictedMesh(const Scenario& scenario,
                                     BenchmarkSplit split,
                                     int frame) const = 0;
  // Names where the meshes of `split` come from: methods of one benchmark
  // run that return the same source have the same meshes there, so the
  // benchmark produces and scores them for the first of them only and copies
  // its scores into the others' rows (the initial-pose baseline on the unseen
  // motion is the true-pose one). Default: the method's name.
  virtual std::string MeshSource(BenchmarkSplit split) const { return name(); }
};

// The naked proxy body posed with the scenario's initial or true poses.
class ProxyBodyMethod : public BenchmarkMethod {
 public:
  enum class Poses { kInitial, kTrue };
  // Keeps a reference to `body`, which must outlive the method.
  ProxyBodyMethod(const BodyModel& body, Poses poses);
  std::string name() const override;
  std::string SplitNote(BenchmarkSplit split) const override;
  TriangleMesh PredictedMesh(const Scenario& scenario,
                             BenchmarkSplit split,
                             int frame) const override;
  // The body (by address) and the poses used on `split`.
  std::string MeshSource(BenchmarkSplit split) const override;

 private:
  // The poses used on `split` (the unseen motion has only true ones).
  Poses PosesOn(BenchmarkSplit split) const;

  const BodyModel& body_;
  Poses poses_;
};

// Meshes written by another tool: ROOT/<scenario>/meshes/<split>/NNNNNN.ply.
// (The extension point for pina_fit's avatars: point it at their output.)
class MeshFolderMethod : public BenchmarkMethod {
 public:
  MeshFolderMethod(const std::string& name, const std::string& root);
  std::string name() const override { return name_; }
  TriangleMesh PredictedMesh(const Scenario& scenario,
                             BenchmarkSplit split,
                             int frame) const override;
  std::string MeshPath(const Scenario& scenario,
                       BenchmarkSplit split,
                       int frame) const;

 private:
  std::string name_;
  std::string root_;
};

struct BenchmarkOptions {
  MeshMetricsOptions metrics;
  int frame_stride = 1;
  int max_frames = 8;  // Per split and scenario; 0 = all.
};

// One table row: the mean over the scored frames of one method, scenario and
// split.
struct BenchmarkRow {
  std::string scenario;
  std::string method;
  std::string split;  // SplitName plus the method's note.
  int num_frames = 0;
  MeshMetrics mean;
  // Producing the row's meshes and scoring them against the prepared ground
  // truth (preparing it, once per frame for all rows, is not counted); 0 for
  // a row copied from another method with the same MeshSource.
  double wall_seconds = 0;
  double peak_memory_mb = 0;  // Process peak (getrusage) after the split.
};

// Scores every method on both splits of `scenario` (a split without GT
// frames is skipped). Every GT mesh of a split is read and checked first;
// then each frame's ground truth is prepared once (PreparedMesh) and scored
// against the mesh of every method (one per distinct MeshSource).
std::vector<BenchmarkRow> RunScenarioBenchmark(
    const Scenario& scenario,
    const std::vector<const BenchmarkMethod*>& methods,
    const BenchmarkOptions& options);

// Peak resident memory of this process so far, MB (ru_maxrss).
double PeakMemoryMb();

// The Markdown table (with a line stating the sample count, seed and frame
// selection) and the CSV of the rows.
std::string BenchmarkTableMarkdown(const std::vector<BenchmarkRow>& rows,
                                   const BenchmarkOptions& options);
std::string BenchmarkTableCsv(const std::vector<BenchmarkRow>& rows);

}  // namespace pina

#endif  // PINA_CERES_EVAL_SCENARIO_BENCHMARK_H_
