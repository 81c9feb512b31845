// pina_fit end to end on a small synthetic sequence of the default body (two
// frames, 160 x 144): without initial poses it fits the body first and uses
// those poses; frames an initial-poses file marks invalid are left out; bad
// input fails with one line and no output. Short time limits: what is tested
// is the tool's plumbing (the fit itself is tested in fit/joint_fit_test).
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <string>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/fit/avatar.h"
#include "pina_ceres/geometry/mesh_io.h"
#include "pina_ceres/io/image_io.h"
#include "pina_ceres/io/loss_plot.h"
#include "pina_ceres/io/npz.h"
#include "pina_ceres/synth/synthetic_sequence.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

#ifndef PINA_FIT_BINARY
#error "PINA_FIT_BINARY must name the pina_fit executable"
#endif

namespace pina {
namespace {

namespace fs = std::filesystem;

// Small samples and budgets: seconds, not minutes.
const char kFastFlags[] =
    " --pretrain_time=3 --time_limit=6 --surface_points=300"
    " --normal_points=60 --off_surface_points=100 --network_iterations=10"
    " --init_max_points=400 --mise_base_resolution=16"
    " --mise_upsampling_steps=1";

ToolRun RunFit(const std::string& cwd, const std::string& arguments) {
  return RunTool(PINA_FIT_BINARY, cwd, arguments + kFastFlags);
}

// root/seq: two frames of a walk, pina_synth's camera, with its perturbed
// initial poses (seq/init_poses.npz).
std::string MakeSequence(const std::string& root) {
  static const BodyModel body = MakeDefaultBody();
  SyntheticSequenceOptions options;
  const PoseSequence walk = MakeProceduralMotion("walk", 20, 90);
  for (int f = 0; f < 2; ++f) {
    options.poses.poses.push_back(walk.poses[2 * f]);
    options.poses.translations.push_back(walk.translations[2 * f]);
  }
  options.camera = CameraIntrinsics{160, 144, 126.0, 126.0, 79.5, 71.5};
  options.subject = ClothedSubjectPreset("naked");
  options.noise = SensorNoisePreset("clean");
  options.write_gt_meshes = false;
  const std::string seq = JoinPath(root, "seq");
  WriteSyntheticSequence(body, options, seq);
  return seq;
}

TEST(FitTool, WithoutInitialPosesFitsTheBodyAndWritesTheAvatar) {
  const std::string root = MakeTestDir();
  MakeSequence(root);
  const ToolRun result =
      RunFit(root, "--flagfile=seq/seq.flags --init_poses= --output_dir=out");
  ASSERT_EQ(result.exit_status, 0) << result.err;
  const std::string out = JoinPath(root, "out");
  // The body fit ran and its poses started stage 2.
  EXPECT_TRUE(fs::exists(JoinPath(out, "init_poses.npz")));
  const std::string log = ReadFileToString(JoinPath(out, "pina_fit.log"));
  EXPECT_NE(log.find("fitting the body to every frame"), std::string::npos);
  EXPECT_NE(log.find("stage 2 done"), std::string::npos);

  const PoseSequence fitted = ReadPoseSequence(JoinPath(out, "poses.npz"));
  EXPECT_EQ(fitted.num_frames(), 2);
  const NpzArchive arrays = ReadNpz(JoinPath(out, "poses.npz"));
  EXPECT_EQ(arrays.at("valid").values, std::vector<double>({1, 1}));
  const Avatar avatar = ReadAvatar(JoinPath(out, "fitted.avatar"));
  EXPECT_FALSE(avatar.shape_parameters.empty());
  for (const char* mesh :
       {"canonical.ply", "meshes/000000.ply", "meshes/000001.ply"}) {
    EXPECT_GT(ReadMesh(JoinPath(out, mesh)).faces.size(), 500u) << mesh;
  }
  const std::string losses = ReadFileToString(JoinPath(out, "losses.csv"));
  EXPECT_NE(losses.find("\nposes,0,"), std::string::npos);
  EXPECT_NE(losses.find("\nnetworks,0,"), std::string::npos);
  // Its curves beside it.
  const Image<uint8_t> plot = ReadColorImage(JoinPath(out, "losses.png"));
  EXPECT_EQ(plot.width, LossPlotOptions().width);
  EXPECT_EQ(plot.height, LossPlotOptions().height);
  EXPECT_GT(std::count(plot.pixels.begin(), plot.pixels.end(), uint8_t{255}),
            0);
  const std::string errors =
      ReadFileToString(JoinPath(out, "frame_errors.csv"));
  EXPECT_EQ(std::count(errors.begin(), errors.end(), '\n'), 3) << errors;
}

TEST(FitTool, FramesMarkedInvalidAreLeftOut) {
  const std::string root = MakeTestDir();
  const std::string seq = MakeSequence(root);
  // The sequence's initial poses with frame 1 marked invalid.
  NpzArchive arrays = ReadNpz(JoinPath(seq, "init_poses.npz"));
  NpyArray& valid = arrays["valid"];
  valid.shape = {2};
  valid.dtype = "|u1";
  valid.values = {1, 0};
  WriteNpz(JoinPath(root, "marked.npz"), arrays);
  const ToolRun result = RunFit(
      root,
      "--flagfile=seq/seq.flags --init_poses=marked.npz --output_dir=out "
      "--mesh_every=1");
  ASSERT_EQ(result.exit_status, 0) << result.err;
  const std::string out = JoinPath(root, "out");
  EXPECT_FALSE(fs::exists(JoinPath(out, "init_poses.npz")));  // No body fit.
  EXPECT_TRUE(fs::exists(JoinPath(out, "meshes/000000.ply")));
  EXPECT_FALSE(fs::exists(JoinPath(out, "meshes/000001.ply")));
  const NpzArchive written = ReadNpz(JoinPath(out, "poses.npz"));
  EXPECT_EQ(written.at("valid").values, std::vector<double>({1, 0}));
  // The left-out frame keeps its initial pose.
  const PoseSequence initial =
      ReadPoseSequence(JoinPath(seq, "init_poses.npz"));
  const PoseSequence fitted = ReadPoseSequence(JoinPath(out, "poses.npz"));
  EXPECT_EQ(fitted.poses[1], initial.poses[1]);
  EXPECT_EQ(fitted.translations[1], initial.translations[1]);
}

TEST(FitTool, BadInputFailsWithOneLineAndNoOutput) {
  const std::string root = MakeTestDir();
  const std::string seq = MakeSequence(root);
  ExpectOneLineError(
      RunFit(root,
             "--flagfile=seq/seq.flags --output_dir=out --avatar=none.avatar"),
      "none.avatar");
  NpzArchive arrays = ReadNpz(JoinPath(seq, "init_poses.npz"));
  NpyArray& valid = arrays["valid"];
  valid.shape = {3};
  valid.values = {1, 1, 1};
  WriteNpz(JoinPath(root, "three.npz"), arrays);
  ExpectOneLineError(
      RunFit(
          root,
          "--flagfile=seq/seq.flags --init_poses=three.npz --output_dir=out"),
      "three.npz: 'valid' has 3 entries");
  ExpectOneLineError(RunFit(root, "--flagfile=seq/seq.flags"), "--output_dir");
  // The MISE flags are checked before the fit, as pina_animate checks them.
  ExpectOneLineError(RunTool(PINA_FIT_BINARY,
                             root,
                             "--flagfile=seq/seq.flags --output_dir=out"
                             " --mise_upsampling_steps=9"),
                     "--mise_upsampling_steps must be in 0..6, got 9");
  EXPECT_FALSE(fs::exists(JoinPath(root, "out")));
}

}  // namespace
}  // namespace pina
