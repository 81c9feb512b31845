// pina_init end to end: a small synthetic sequence of the default body (two
// frames, 160 x 144) fitted from the automatic start, posed body meshes
// fitted with --mesh_dir, and bad inputs that must fail with one line on
// stderr and no output.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/geometry/triangle_mesh.h"
#include "pina_ceres/init/init_test_util.h"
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
  options.subject = ClothedSubjectPreset("naked");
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
  // Every joint of a whole body facing the camera is observed but the hands
  // and feet may not be; the pelvis and the spine always are.
  ASSERT_EQ(arrays.count("observed"), 1u);
  EXPECT_EQ(arrays.at("observed").shape, std::vector<int64_t>({2, 24}));
  for (int f = 0; f < 2; ++f) {
    for (int j : {0, 3, 6, 9, 12}) {
      EXPECT_EQ(arrays.at("observed").values[f * 24 + j], 1.0) << j;
    }
  }
  // The personal body: a complete body model of the same mesh.
  const BodyModel personal = ReadBodyModel(JoinPath(out, "body.npz"));
  EXPECT_EQ(personal.num_vertices(), Body().num_vertices());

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

  // Two passes (a first personal body from frame 0, then both frames on it):
  // the same outputs, as close to the truth. The default (6 first frames)
  // runs one pass on a sequence this short.
  EXPECT_EQ(ReadFileToString(JoinPath(out, "pina_init.log")).find("pass one"),
            std::string::npos);
  const ToolRun two_pass =
      RunInit(root,
              "--flagfile=seq/seq.flags --output_dir=out2 "
              "--max_points=600 --personal_first_frames=1");
  ASSERT_EQ(two_pass.exit_status, 0) << two_pass.err;
  const std::string out2 = JoinPath(root, "out2");
  EXPECT_NE(ReadFileToString(JoinPath(out2, "pina_init.log"))
                .find("pass one: a personal body from the first 1 frames"),
            std::string::npos);
  // The user's start (--init_poses) stands in pass two too.
  EXPECT_NE(ReadFileToString(JoinPath(out2, "pina_init.log"))
                .find("fits every frame on it from the given start"),
            std::string::npos);
  const NpzArchive arrays2 = ReadNpz(JoinPath(out2, "init_poses.npz"));
  EXPECT_EQ(arrays2.at("valid").values, std::vector<double>({1.0, 1.0}));
  const BodyModel personal2 = ReadBodyModel(JoinPath(out2, "body.npz"));
  const PoseSequence fitted2 =
      ReadPoseSequence(JoinPath(out2, "init_poses.npz"));
  const BodyPoser poser2(personal2, fitted2.betas);
  for (int f = 0; f < 2; ++f) {
    const Eigen::MatrixXd vertices =
        poser2.PoseVertices(fitted2.poses[f], fitted2.translations[f]);
    const Eigen::MatrixXd true_vertices =
        BodyPoser(Body(), Eigen::VectorXd())
            .PoseVertices(truth.poses[f], truth.translations[f]);
    const double error = (vertices - true_vertices).rowwise().norm().mean();
    EXPECT_LT(error, 0.025) << "two passes, frame " << f;
  }
}

// A frame without person points (all-zero depth) is skipped with a warning
// and marked invalid; the others are fitted. With every frame empty nothing
// is usable: one line, no output.
TEST(InitTool, SkipsAFrameWithoutPointsAndFailsWhenNoneIsLeft) {
  const std::string root = MakeTestDir();
  const std::string seq = MakeSequence(root);
  WriteDepthPng(JoinPath(seq, "depth/000001.png"), Image<uint16_t>(160, 144));
  const ToolRun result =
      RunInit(root, "--flagfile=seq/seq.flags --output_dir=out");
  ASSERT_EQ(result.exit_status, 0) << result.err;
  EXPECT_NE(result.err.find("000001.png"), std::string::npos) << result.err;
  EXPECT_NE(result.out.find("skipped frame 1"), std::string::npos)
      << result.out;
  const NpzArchive arrays = ReadNpz(JoinPath(root, "out/init_poses.npz"));
  EXPECT_EQ(arrays.at("valid").values, std::vector<double>({1.0, 0.0}));

  WriteDepthPng(JoinPath(seq, "depth/000000.png"), Image<uint16_t>(160, 144));
  ExpectOneLineErrorAndNoOutput(
      RunInit(root, "--flagfile=seq/seq.flags --output_dir=out2"),
      JoinPath(root, "out2"),
      "has person points");
}

// A keypoint file of the wrong length or a missing one: a warning naming
// the file, and that frame is fitted without keypoints.
TEST(InitTool, BadKeypointFilesAreReportedAndTheFramesFittedWithoutThem) {
  const std::string root = MakeTestDir();
  MakeSequence(root);
  const std::string keypoints = JoinPath(root, "keypoints");
  CreateDirectories(keypoints);
  std::string values;
  for (int i = 0; i < 74; ++i) values += (i > 0 ? ",0.5" : "0.5");
  std::ofstream(JoinPath(keypoints, "000000_keypoints.json"))
      << "{\"version\":1.3,\"people\":[{\"pose_keypoints_2d\":[" << values
      << "]}]}\n";
  const ToolRun result = RunInit(root,
                                 "--flagfile=seq/seq.flags --output_dir=out "
                                 "--keypoints_dir=keypoints");
  ASSERT_EQ(result.exit_status, 0) << result.err;
  EXPECT_NE(result.err.find("000000_keypoints.json"), std::string::npos)
      << result.err;
  EXPECT_NE(result.err.find("000001_keypoints.json"), std::string::npos)
      << result.err;
  const NpzArchive arrays = ReadNpz(JoinPath(root, "out/init_poses.npz"));
  EXPECT_EQ(arrays.at("valid").values, std::vector<double>({1.0, 1.0}));
  // A missing keypoints folder stays an error.
  ExpectOneLineErrorAndNoOutput(
      RunInit(root,
              "--flagfile=seq/seq.flags --output_dir=out2 "
              "--keypoints_dir=no_such_folder"),
      JoinPath(root, "out2"),
      "no_such_folder");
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

// root/meshes: the default body posed in frames 0, 3 and 6 of a 20-frame walk
// that turns by 30 degrees, the whole walk turned by a further 120 degrees
// about the vertical (away from pina_synth's camera, which a whole surface
// does not need), as 000000.ply, 000003.ply and 000006.ply (metres, y up).
// Returns the true poses of those frames.
PoseSequence WriteBodyMeshes(const std::string& root) {
  const PoseSequence walk = MakeProceduralMotion("walk", 20, 30);
  const BodyPoser poser(Body(), Eigen::VectorXd());
  const Eigen::Matrix3d turn =
      Eigen::AngleAxisd(120 * M_PI / 180, Eigen::Vector3d::UnitY())
          .toRotationMatrix();
  // The body turns about its root joint: the translation moves that joint
  // on the turn about the world's origin.
  const Eigen::Vector3d root_joint = poser.rest_joints().row(0).transpose();
  CreateDirectories(JoinPath(root, "meshes"));
  PoseSequence truth;
  for (int f = 0; f <= 6; f += 3) {
    PoseVector pose = walk.poses[f];
    const Eigen::AngleAxisd orientation(turn *
                                        AxisAngleToRotation(pose.data()));
    pose.head<3>() = orientation.angle() * orientation.axis();
    const Eigen::Vector3d translation =
        turn * (walk.translations[f] + root_joint) - root_joint;
    WriteMesh(JoinPath(root, JoinPath("meshes", FrameFileName(f, ".ply"))),
              poser.PosedMesh(pose, translation));
    truth.poses.push_back(pose);
    truth.translations.push_back(translation);
  }
  return truth;
}

// Exact body meshes are a naked subject: --clothing_aware=false, as the
// README advises (with it, the fit of these meshes is biased thinner, MPJPE
// 10-15 mm). Measured: MPJPE 5.3 mm, vertex error 6.2 mm (per frame 4.9-6.0
// mm; the temporal smoothness across these 3-frame gaps costs ~2 mm of it),
// so the 10 mm bounds leave about a factor of two. A fourth mesh without
// faces is skipped and marked invalid.
TEST(InitTool, FitsMeshesOfKnownPoses) {
  const std::string root = MakeTestDir();
  const PoseSequence truth = WriteBodyMeshes(root);
  TriangleMesh no_faces = MakeIcosphere(Eigen::Vector3d::Zero(), 1.0, 1);
  no_faces.faces.clear();
  WriteMesh(JoinPath(root, "meshes/000009.ply"), no_faces);
  const ToolRun result = RunInit(root,
                                 "--mesh_dir=meshes --output_dir=out "
                                 "--max_points=400 --clothing_aware=false");
  ASSERT_EQ(result.exit_status, 0) << result.err;
  const std::string out = JoinPath(root, "out");
  const std::string poses_path = JoinPath(out, "init_poses.npz");
  const PoseSequence fitted = ReadPoseSequence(poses_path);
  ASSERT_EQ(fitted.num_frames(), 4);
  const NpzArchive arrays = ReadNpz(poses_path);
  // Element by element: Debian's GCC 12.2 with -march=native (AVX-512)
  // compiles the literal std::vector<double>({1.0, 1.0, 1.0, 0.0}) to four
  // ones (SLP vectorizer).
  const std::vector<double>& valid = arrays.at("valid").values;
  ASSERT_EQ(valid.size(), 4u);
  for (int f = 0; f < 3; ++f) {
    EXPECT_EQ(valid[f], 1.0) << "frame " << f;
    EXPECT_LT(arrays.at("fit_rms").values[f], 0.004) << "frame " << f;
  }
  EXPECT_EQ(valid[3], 0.0);
  // Output meshes are named by the input files' numbers.
  for (const char* name :
       {"000000.ply", "000003.ply", "000006.ply", "000009.ply"}) {
    EXPECT_EQ(ReadMesh(JoinPath(out, JoinPath("meshes", name))).num_vertices(),
              Body().num_vertices())
        << name;
  }
  EXPECT_FALSE(fs::exists(JoinPath(out, "meshes/000001.ply")));
  // The first three frames (CompareFit scores truth's frames).
  const init_testing::FitErrors errors =
      init_testing::CompareFit(Body(), fitted, truth, Eigen::VectorXd());
  std::printf("mesh fit: MPJPE %.1f mm, vertex error %.1f mm, root %.1f mm\n",
              1e3 * errors.mpjpe,
              1e3 * errors.vertex_error,
              1e3 * errors.translation_error);
  EXPECT_LT(errors.mpjpe, 0.010);
  EXPECT_LT(errors.vertex_error, 0.010);
  EXPECT_NE(ReadFileToString(JoinPath(out, "pina_init.log"))
                .find("4 frames from meshes in meshes (scale 1 m per unit)"),
            std::string::npos);
}

TEST(InitTool, BadMeshFoldersFailWithOneLine) {
  const std::string root = MakeTestDir();
  const std::string out = JoinPath(root, "out");
  ExpectOneLineErrorAndNoOutput(
      RunInit(root, "--mesh_dir=missing --output_dir=out"),
      out,
      "mesh folder 'missing' does not exist");
  CreateDirectories(JoinPath(root, "empty"));
  std::ofstream(JoinPath(root, "empty/000000.png")) << "x";
  ExpectOneLineErrorAndNoOutput(
      RunInit(root, "--mesh_dir=empty --output_dir=out"),
      out,
      "mesh folder 'empty' has no .ply or .obj files");
  WriteBodyMeshes(root);
  std::ofstream(JoinPath(root, "meshes/000003.ply")) << "ply\nformat ascii\n";
  ExpectOneLineErrorAndNoOutput(
      RunInit(root, "--mesh_dir=meshes --output_dir=out"),
      out,
      "meshes/000003.ply");
  WriteBodyMeshes(root);
  ExpectOneLineErrorAndNoOutput(
      RunInit(root,
              "--mesh_dir=meshes --output_dir=out --keypoints_dir=meshes"),
      out,
      "--keypoints_dir (pixels of a depth camera) does not apply");
  ExpectOneLineErrorAndNoOutput(
      RunInit(root, "--mesh_dir=meshes --output_dir=out --mesh_scale=-1"),
      out,
      "the mesh scale must be positive, got -1");
}

}  // namespace
}  // namespace pina
