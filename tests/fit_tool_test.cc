// pina_fit end to end on a small synthetic sequence of the default body (two
// frames, 160 x 144): without initial poses it fits the body first and uses
// those poses; frames an initial-poses file marks invalid are left out; bad
// input fails with one line and no output; colour images colour the avatar
// and its meshes, and without them the outputs are the uncoloured ones of
// before. Short time limits: what is tested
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
std::string MakeSequence(const std::string& root, bool color = false) {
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
  options.write_color = color;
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

  // Without colour images the outputs are those of before colour: the same
  // files, meshes without vertex colours, a version-1 avatar file.
  std::vector<std::string> files;
  for (const auto& entry : fs::recursive_directory_iterator(out)) {
    if (entry.is_regular_file()) {
      files.push_back(fs::relative(entry.path(), out).string());
    }
  }
  std::sort(files.begin(), files.end());
  EXPECT_EQ(files,
            std::vector<std::string>({"body.npz",
                                      "canonical.ply",
                                      "fitted.avatar",
                                      "frame_errors.csv",
                                      "init_poses.npz",
                                      "losses.csv",
                                      "losses.png",
                                      "meshes/000000.ply",
                                      "meshes/000001.ply",
                                      "pina_fit.log",
                                      "poses.npz",
                                      "preview.png"}));
  EXPECT_FALSE(avatar.has_color());
  EXPECT_NE(ReadFileToString(JoinPath(out, "fitted.avatar"))
                .find("\"format_version\": 1"),
            std::string::npos);
  for (const char* mesh : {"canonical.ply", "meshes/000001.ply"}) {
    EXPECT_TRUE(ReadMesh(JoinPath(out, mesh)).vertex_colors.empty()) << mesh;
  }
  EXPECT_EQ(log.find("colour"), std::string::npos);
}

// With colour images (--color_dir in seq.flags) the colour is fused after
// stage 2: the avatar holds it, the canonical and posed meshes and the
// preview are coloured, and the log says how long it took.
TEST(FitTool, ColourImagesColourTheAvatarAndItsMeshes) {
  const std::string root = MakeTestDir();
  MakeSequence(root, /*color=*/true);
  const ToolRun result =
      RunFit(root, "--flagfile=seq/seq.flags --output_dir=out");
  ASSERT_EQ(result.exit_status, 0) << result.err;
  const std::string out = JoinPath(root, "out");
  const std::string log = ReadFileToString(JoinPath(out, "pina_fit.log"));
  EXPECT_NE(log.find("colour: fused from 2 frames in"), std::string::npos);
  const Avatar avatar = ReadAvatar(JoinPath(out, "fitted.avatar"));
  ASSERT_TRUE(avatar.has_color());
  const TriangleMesh canonical = ReadMesh(JoinPath(out, "canonical.ply"));
  ASSERT_EQ(canonical.vertex_colors.size(), canonical.vertices.size());
  EXPECT_EQ(avatar.color_mesh.num_vertices(), canonical.num_vertices());
  // The naked default body's albedo is mostly skin, shirt and trousers, none
  // of them the grey-green background: the mean is not the background.
  Eigen::Vector3f mean = Eigen::Vector3f::Zero();
  for (const Eigen::Vector3f& color : canonical.vertex_colors) mean += color;
  mean /= static_cast<float>(canonical.num_vertices());
  EXPECT_GT((mean - SyntheticSequenceOptions().color_background).norm(), 0.05)
      << mean.transpose();
  const TriangleMesh posed = ReadMesh(JoinPath(out, "meshes/000001.ply"));
  EXPECT_EQ(posed.vertex_colors.size(), posed.vertices.size());
  // The preview is no longer clay only: some pixel is clearly blue (shirt or
  // trousers), which clay never is.
  const Image<uint8_t> preview = ReadColorImage(JoinPath(out, "preview.png"));
  int blue = 0;
  for (int i = 0; i < preview.width * preview.height; ++i) {
    blue += preview.pixels[3 * i + 2] > preview.pixels[3 * i] + 30;
  }
  EXPECT_GT(blue, 50);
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
  // A colour image that does not decode names the file.
  CreateDirectories(JoinPath(root, "color"));
  for (const char* name : {"000000.png", "000001.jpg"}) {
    WriteStringAtomically(JoinPath(root, "color/" + std::string(name)),
                          "not an image");
  }
  ExpectOneLineError(
      RunFit(root,
             "--flagfile=seq/seq.flags --output_dir=out --color_dir=color"),
      "000000.png: not a PNG file");
  fs::remove(JoinPath(root, "color/000000.png"));
  WritePng(JoinPath(root, "color/000000.png"), Image<uint8_t>(160, 144, 3));
  ExpectOneLineError(
      RunFit(root,
             "--flagfile=seq/seq.flags --output_dir=out --color_dir=color"),
      "000001.jpg: cannot decode the colour image");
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
