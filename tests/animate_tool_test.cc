// pina_animate end to end on a tiny avatar (small networks, sphere-initialised
// shape, untrained skinning): two frames of an unseen procedural motion and of
// a pose-sequence file, the colour of an avatar that has one, and bad inputs
// that must fail with one line on stderr and no output.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>

#include "pina_ceres/body/motion.h"
#include "pina_ceres/geometry/mesh_io.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"
#include "tests/tiny_avatar.h"

#ifndef PINA_ANIMATE_BINARY
#error "PINA_ANIMATE_BINARY must name the pina_animate executable"
#endif

namespace pina {
namespace {

namespace fs = std::filesystem;

ToolRun RunAnimate(const std::string& cwd, const std::string& arguments) {
  return RunTool(PINA_ANIMATE_BINARY, cwd, arguments, "OMP_NUM_THREADS=1");
}

const char kSmallMise[] = " --mise_base_resolution=8 --mise_upsampling_steps=2";

void ExpectTwoMeshes(const std::string& out) {
  for (const char* name : {"000000.ply", "000001.ply"}) {
    const TriangleMesh mesh =
        ReadMesh(JoinPath(out, "meshes/" + std::string(name)));
    EXPECT_GT(mesh.num_faces(), 100) << name;
  }
  EXPECT_FALSE(fs::exists(JoinPath(out, "meshes/000002.ply")));
  std::ifstream log(JoinPath(out, "pina_animate.log"));
  const std::string text((std::istreambuf_iterator<char>(log)),
                         std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("frame 2/2"), std::string::npos) << text;
}

void ExpectOneLineErrorAndNoOutput(const ToolRun& result,
                                   const std::string& out,
                                   const std::string& expected) {
  ExpectOneLineError(result, expected);
  EXPECT_FALSE(fs::exists(out));
}

TEST(AnimateTool, WritesOneMeshPerFrameOfAProceduralMotion) {
  const std::string root = MakeTestDir();
  WriteTinyAvatar(JoinPath(root, "tiny.avatar"));
  const ToolRun result = RunAnimate(
      root,
      std::string("--avatar=tiny.avatar --motion=squat --num_frames=2 "
                  "--output_dir=out") +
          kSmallMise);
  ASSERT_EQ(result.exit_status, 0) << result.err;
  ExpectTwoMeshes(JoinPath(root, "out"));
}

// An avatar with colour gives coloured meshes (red and blue from its colour
// mesh) and a coloured preview; one without gives uncoloured meshes.
TEST(AnimateTool, AnAvatarWithColourGivesColouredMeshes) {
  const std::string root = MakeTestDir();
  WriteTinyAvatar(JoinPath(root, "colored.avatar"), /*colored=*/true);
  const ToolRun result = RunAnimate(
      root,
      std::string("--avatar=colored.avatar --motion=squat --num_frames=2 "
                  "--output_dir=out") +
          kSmallMise);
  ASSERT_EQ(result.exit_status, 0) << result.err;
  ExpectTwoMeshes(JoinPath(root, "out"));
  const TriangleMesh mesh = ReadMesh(JoinPath(root, "out/meshes/000001.ply"));
  ASSERT_EQ(mesh.vertex_colors.size(), mesh.vertices.size());
  int red = 0, blue = 0;
  for (const Eigen::Vector3f& color : mesh.vertex_colors) {
    red += color.x() > 0.8f && color.z() < 0.2f;
    blue += color.z() > 0.8f && color.x() < 0.2f;
  }
  EXPECT_GT(red, mesh.num_vertices() / 4);
  EXPECT_GT(blue, mesh.num_vertices() / 4);

  WriteTinyAvatar(JoinPath(root, "plain.avatar"));
  ASSERT_EQ(RunAnimate(root,
                       std::string("--avatar=plain.avatar --motion=squat "
                                   "--num_frames=1 --output_dir=plain") +
                           kSmallMise)
                .exit_status,
            0);
  EXPECT_TRUE(ReadMesh(JoinPath(root, "plain/meshes/000000.ply"))
                  .vertex_colors.empty());
}

TEST(AnimateTool, WritesOneMeshPerFrameOfAPoseSequence) {
  const std::string root = MakeTestDir();
  WriteTinyAvatar(JoinPath(root, "tiny.avatar"));
  WritePoseSequence(JoinPath(root, "reach.npz"),
                    MakeProceduralMotion("reach", 5));
  const ToolRun result = RunAnimate(
      root,
      std::string("--avatar=tiny.avatar --motion=reach.npz --num_frames=2 "
                  "--output_dir=out") +
          kSmallMise);
  ASSERT_EQ(result.exit_status, 0) << result.err;
  ExpectTwoMeshes(JoinPath(root, "out"));
}

TEST(AnimateTool, BadInputsFailWithOneLine) {
  const std::string root = MakeTestDir();
  WriteTinyAvatar(JoinPath(root, "tiny.avatar"));
  const std::string out = JoinPath(root, "out");
  ExpectOneLineErrorAndNoOutput(
      RunAnimate(root,
                 "--avatar=tiny.avatar --motion=moonwalk --output_dir=out"),
      out,
      "unknown motion 'moonwalk'");
  ExpectOneLineErrorAndNoOutput(
      RunAnimate(root,
                 "--avatar=missing.avatar --motion=squat --output_dir=out"),
      out,
      "missing.avatar");
  {
    std::ofstream bad(JoinPath(root, "bad.npz"));
    bad << "not a zip archive";
  }
  ExpectOneLineErrorAndNoOutput(
      RunAnimate(root,
                 "--avatar=tiny.avatar --motion=bad.npz --output_dir=out"),
      out,
      "bad.npz");
  ExpectOneLineErrorAndNoOutput(
      RunAnimate(root,
                 "--avatar=tiny.avatar --motion=reach.npz --output_dir=out"),
      out,
      "reach.npz");  // Missing file.
  ExpectOneLineErrorAndNoOutput(
      RunAnimate(root,
                 "--avatar=tiny.avatar --motion=squat --output_dir=out "
                 "--mise_upsampling_steps=9"),
      out,
      "--mise_upsampling_steps must be in 0..6, got 9");
}

// The MISE flags, defined beside the tool (tools/mise_flags.cc, shared with
// pina_fit), are listed among its own flags in name order.
TEST(AnimateTool, HelpListsTheMiseFlagsAmongItsOwn) {
  const ToolRun help = RunAnimate(MakeTestDir(), "--help");
  EXPECT_EQ(help.exit_status, 0) << help.err;
  const size_t own = help.out.find("\nFlags of pina_animate:\n");
  const size_t avatar = help.out.find("  --avatar (string");
  const size_t mise = help.out.find(
      "  --mise_base_resolution (int32, default 32)\n"
      "      MISE cells along the canonical box's longest side, coarsest.\n"
      "  --mise_upsampling_steps (int32, default 2)\n");
  const size_t motion = help.out.find("  --motion (string");
  const size_t shared = help.out.find("\nShared flags");
  ASSERT_NE(own, std::string::npos) << help.out;
  ASSERT_NE(mise, std::string::npos) << help.out;
  EXPECT_LT(own, avatar) << help.out;
  EXPECT_LT(avatar, mise) << help.out;
  EXPECT_LT(mise, motion) << help.out;
  EXPECT_LT(motion, shared) << help.out;
}

}  // namespace
}  // namespace pina
