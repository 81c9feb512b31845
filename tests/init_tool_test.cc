// pina_init end to end: a small synthetic sequence of the default body (two
// frames, 160 x 144) fitted from the automatic start, and bad inputs that must
// fail with one line on stderr and no output.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/geometry/triangle_mesh.h"
#include "pina_ceres/io/image_io.h"
#include "pina_ceres/io/npz.h"
#include "pina_ceres/synth/synthetic_sequence.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

#ifndef PINA_INIT_BINARY
#error "PINA_INIT_BINARY must name the pina_init executable"
#endif

namespace pina {
namespace {

namespace fs = std::filesystem;

ToolRun RunInit(const std::string& cwd, const std::string& arguments) {
  return RunTool(PINA_INIT_BINARY, cwd, arguments, "OMP_NUM_THREADS=1");
}

const BodyModel& Body() {
  static const BodyModel body = MakeDefaultBody();
  return body;
}

// root/seq: two consecutive frames of a 20-frame walk, pina_synth's camera.
std::string MakeSequence(const std::string& root) {
  SyntheticSequenceOptions options;
  const PoseSequence walk = MakeProceduralMotion("walk", 20, 90);
  for (int f = 0; f < 2; ++f) {
    options.poses.poses.push_back(walk.poses[f]);
    options.poses.translations.push_back(walk.translations[f]);
  }
  options.camera = CameraIntrinsics{160, 144, 126.0, 126.0, 79.5, 71.5};
  options.subject_name = "naked";
  options.subject = ClothedSubjectPreset("naked");
  options.noise_name = "clean";
  options.noise = SensorNoisePreset("clean");
  options.write_gt_meshes = false;
  const std::string seq = JoinPath(root, "seq");
  WriteSyntheticSequence(Body(), options, seq);
  return seq;
}

void ExpectOneLineErrorAndNoOutput(const ToolRun& result,
                                   const std::string& out,
                                   const std::string& expected) {
  ExpectOneLineError(result, expected);
  EXPECT_FALSE(fs::exists(JoinPath(out, "init_poses.npz")));
  EXPECT_FALSE(fs::exists(JoinPath(out, "meshes")));
}

// Frame 0 starts from the sequence's --init_poses (the synthetic sequence's
// perturbed truth); the automatic start is tested in init/body_fitter_test.
TEST(InitTool, WritesPosesAndMeshesCloseToTheTruth) {
  const std::string root = MakeTestDir();
  const std::string seq = MakeSequence(root);
  const ToolRun result = RunInit(
      root, "--flagfile=seq/seq.flags --output_dir=out --max_points=600");
  ASSERT_EQ(result.exit_status, 0) << result.err;
  const std::string out = JoinPath(root, "out");
  const std::string poses_path = JoinPath(out, "init_poses.npz");
  const PoseSequence fitted = ReadPoseSequence(poses_path);
  ASSERT_EQ(fitted.num_frames(), 2);
  EXPECT_EQ(fitted.betas.size(), 10);
  const NpzArchive arrays = ReadNpz(poses_path);
  ASSERT_EQ(arrays.count("valid"), 1u);
  EXPECT_EQ(arrays.at("valid").shape, std::vector<int64_t>({2}));
  EXPECT_EQ(arrays.at("valid").values, std::vector<double>({1.0, 1.0}));
  ASSERT_EQ(arrays.count("fit_rms"), 1u);
  EXPECT_LT(arrays.at("fit_rms").values[1], 0.01);

  const PoseSequence truth = ReadPoseSequence(JoinPath(seq, "gt_poses.npz"));
  for (int f = 0; f < 2; ++f) {
    const TriangleMesh mesh = ReadMesh(
        JoinPath(out, f == 0 ? "meshes/000000.ply" : "meshes/000001.ply"));
    ASSERT_EQ(mesh.num_vertices(), Body().num_vertices());
    const Eigen::MatrixXd true_vertices =
        BodyPoser(Body(), Eigen::VectorXd())
            .PoseVertices(truth.poses[f], truth.translations[f]);
    double error = 0;
    for (int v = 0; v < mesh.num_vertices(); ++v) {
      error += (mesh.vertices[v] - true_vertices.row(v).transpose()).norm();
    }
    EXPECT_LT(error / mesh.num_vertices(), 0.025) << "frame " << f;
  }
  EXPECT_TRUE(fs::exists(JoinPath(out, "pina_init.log")));
  EXPECT_NE(ReadFileToString(JoinPath(out, "pina_init.log"))
                .find("frame 0 starts from"),
            std::string::npos);
}

TEST(InitTool, FrameWithoutPointsFailsWithOneLine) {
  const std::string root = MakeTestDir();
  const std::string seq = MakeSequence(root);
  WriteDepthPng(JoinPath(seq, "depth/000001.png"), Image<uint16_t>(160, 144));
  const ToolRun result =
      RunInit(root, "--flagfile=seq/seq.flags --output_dir=out");
  ExpectOneLineErrorAndNoOutput(result, JoinPath(root, "out"), "000001.png");
}

TEST(InitTool, BadKeypointFilesFailWithOneLine) {
  const std::string root = MakeTestDir();
  MakeSequence(root);
  const std::string keypoints = JoinPath(root, "keypoints");
  CreateDirectories(keypoints);
  std::string values;
  for (int i = 0; i < 74; ++i) values += (i > 0 ? ",0.5" : "0.5");
  std::ofstream(JoinPath(keypoints, "000000_keypoints.json"))
      << "{\"version\":1.3,\"people\":[{\"pose_keypoints_2d\":[" << values
      << "]}]}\n";
  std::ofstream(JoinPath(keypoints, "000001_keypoints.json"))
      << "{\"version\":1.3,\"people\":[]}\n";
  ExpectOneLineErrorAndNoOutput(
      RunInit(root,
              "--flagfile=seq/seq.flags --output_dir=out "
              "--keypoints_dir=keypoints"),
      JoinPath(root, "out"),
      "000000_keypoints.json: pose_keypoints_2d has 74 values but expected 75");
  fs::remove(JoinPath(keypoints, "000000_keypoints.json"));
  ExpectOneLineErrorAndNoOutput(
      RunInit(root,
              "--flagfile=seq/seq.flags --output_dir=out "
              "--keypoints_dir=keypoints"),
      JoinPath(root, "out"),
      "000000_keypoints.json' does not exist");
}

TEST(InitTool, BadCameraPoseFailsWithOneLine) {
  const std::string root = MakeTestDir();
  MakeSequence(root);
  ExpectOneLineErrorAndNoOutput(
      RunInit(root,
              "--flagfile=seq/seq.flags --output_dir=out "
              "--cam_from_world=1,0,0,0,0,1,0,0,0,0,1"),
      JoinPath(root, "out"),
      "--cam_from_world: expected 12 values, got 11");
}

}  // namespace
}  // namespace pina
