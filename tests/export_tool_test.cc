// pina_export end to end on a tiny avatar (small networks, sphere-initialised
// shape, untrained skinning): the .glb of a procedural motion and of the bare
// rig loads back with tinygltf, a coloured avatar's has COLOR_0, and bad
// inputs fail with one line on stderr
// and no output. The file's contents are tested in
// pina_ceres/fit/gltf_export_test.cc.
#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <algorithm>
#include <filesystem>
#include <string>

#include "pina_ceres/body/skeleton.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"
#include "tests/tiny_avatar.h"

#ifndef PINA_EXPORT_BINARY
#error "PINA_EXPORT_BINARY must name the pina_export executable"
#endif

namespace pina {
namespace {

namespace fs = std::filesystem;

const char kSmallMise[] = " --mise_base_resolution=8 --mise_upsampling_steps=2";

ToolRun RunExport(const std::string& cwd, const std::string& arguments) {
  return RunTool(PINA_EXPORT_BINARY, cwd, arguments, "OMP_NUM_THREADS=1");
}

tinygltf::Model LoadGlb(const std::string& path) {
  tinygltf::Model model;
  std::string error, warning;
  tinygltf::TinyGLTF loader;
  EXPECT_TRUE(loader.LoadBinaryFromFile(&model, &error, &warning, path))
      << error;
  EXPECT_EQ(error, "");
  EXPECT_EQ(warning, "");
  return model;
}

TEST(ExportTool, WritesARiggedAvatarWithAnAnimation) {
  const std::string root = MakeTestDir();
  WriteTinyAvatar(JoinPath(root, "tiny.avatar"));
  const ToolRun result = RunExport(
      root,
      std::string("--avatar=tiny.avatar --motion=squat --num_frames=3 "
                  "--output=out/avatar.glb") +
          kSmallMise);
  ASSERT_EQ(result.exit_status, 0) << result.err;
  const tinygltf::Model model = LoadGlb(JoinPath(root, "out/avatar.glb"));
  ASSERT_EQ(model.nodes.size(), static_cast<size_t>(kNumJoints + 1));
  ASSERT_EQ(model.skins.size(), 1u);
  EXPECT_EQ(model.skins[0].joints.size(), static_cast<size_t>(kNumJoints));
  ASSERT_EQ(model.meshes.size(), 1u);
  const tinygltf::Primitive& primitive = model.meshes[0].primitives.at(0);
  EXPECT_GT(model.accessors.at(primitive.attributes.at("POSITION")).count,
            100u);
  ASSERT_EQ(model.animations.size(), 1u);
  EXPECT_EQ(model.animations[0].name, "squat");
  EXPECT_EQ(model.accessors.at(model.animations[0].samplers.at(0).input).count,
            3u);
}

TEST(ExportTool, WritesTheBareRigWithoutAMotion) {
  const std::string root = MakeTestDir();
  WriteTinyAvatar(JoinPath(root, "tiny.avatar"));
  const ToolRun result = RunExport(
      root,
      std::string("--avatar=tiny.avatar --output=avatar.glb") + kSmallMise);
  ASSERT_EQ(result.exit_status, 0) << result.err;
  const tinygltf::Model model = LoadGlb(JoinPath(root, "avatar.glb"));
  EXPECT_EQ(model.skins.size(), 1u);
  EXPECT_TRUE(model.animations.empty());
}

TEST(ExportTool, AColouredAvatarExportsItsColours) {
  const std::string root = MakeTestDir();
  WriteTinyAvatar(JoinPath(root, "colored.avatar"), /*colored=*/true);
  ASSERT_EQ(RunExport(root,
                      std::string("--avatar=colored.avatar --output=a.glb") +
                          kSmallMise)
                .exit_status,
            0);
  const tinygltf::Model model = LoadGlb(JoinPath(root, "a.glb"));
  const tinygltf::Primitive& primitive = model.meshes.at(0).primitives.at(0);
  ASSERT_EQ(primitive.attributes.count("COLOR_0"), 1u);
  EXPECT_EQ(model.accessors.at(primitive.attributes.at("COLOR_0")).count,
            model.accessors.at(primitive.attributes.at("POSITION")).count);
  // The uncoloured avatar has none.
  WriteTinyAvatar(JoinPath(root, "tiny.avatar"));
  ASSERT_EQ(
      RunExport(root,
                std::string("--avatar=tiny.avatar --output=b.glb") + kSmallMise)
          .exit_status,
      0);
  EXPECT_EQ(LoadGlb(JoinPath(root, "b.glb"))
                .meshes.at(0)
                .primitives.at(0)
                .attributes.count("COLOR_0"),
            0u);
}

TEST(ExportTool, BadInputsFailWithOneLineAndNoOutput) {
  const std::string root = MakeTestDir();
  WriteTinyAvatar(JoinPath(root, "tiny.avatar"));
  const std::string output = JoinPath(root, "avatar.glb");
  ExpectOneLineError(
      RunExport(root, "--avatar=missing.avatar --output=avatar.glb"),
      "missing.avatar");
  EXPECT_FALSE(fs::exists(output));
  ExpectOneLineError(
      RunExport(root,
                "--avatar=tiny.avatar --motion=moonwalk --output=avatar.glb"),
      "unknown motion 'moonwalk'");
  EXPECT_FALSE(fs::exists(output));
  ExpectOneLineError(RunExport(root, "--avatar=tiny.avatar"),
                     "no output file given (--output=X.glb)");
  ExpectOneLineError(
      RunExport(root,
                "--avatar=tiny.avatar --num_frames=3 --output=avatar.glb"),
      "--num_frames needs a --motion");
  EXPECT_FALSE(fs::exists(output));
}

TEST(ExportTool, HelpSaysWhatIsLost) {
  const ToolRun help = RunExport(MakeTestDir(), "--help");
  EXPECT_EQ(help.exit_status, 0) << help.err;
  std::string unwrapped = help.out;
  std::replace(unwrapped.begin(), unwrapped.end(), '\n', ' ');
  EXPECT_NE(unwrapped.find("linear blend skinning only: the shape network's "
                           "pose-dependent detail is lost"),
            std::string::npos)
      << help.out;
  EXPECT_NE(help.out.find("  --mise_upsampling_steps (int32, default 2)"),
            std::string::npos)
      << help.out;
}

}  // namespace
}  // namespace pina
