#include "pina_ceres/fit/avatar.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

namespace pina {
namespace {

Avatar SmallAvatar() {
  Avatar avatar;
  avatar.shape_options.hidden_widths = {16, 16, 16};
  avatar.shape_options.skip_layers = {2};
  avatar.shape_options.num_frequencies = 2;
  avatar.skinning_options.hidden_widths = {8, 8};
  const ShapeNetwork shape(avatar.shape_options);
  const SkinningNetwork skinning(avatar.skinning_options);
  avatar.shape_parameters.resize(shape.num_parameters());
  avatar.skinning_parameters.resize(skinning.num_parameters());
  shape.InitializeGeometric(0.4, 3, avatar.shape_parameters.data());
  skinning.Initialize(4, avatar.skinning_parameters.data());
  avatar.body_model = "/data/smpl/SMPL_NEUTRAL.npz";
  avatar.betas = Eigen::VectorXd::LinSpaced(10, -1.0, 1.0);
  return avatar;
}

TEST(Avatar, RoundTripReproducesSdfValuesBitForBit) {
  const std::string path = JoinPath(MakeTestDir(), "a.avatar");
  const Avatar avatar = SmallAvatar();
  WriteAvatar(path, avatar);
  const Avatar read = ReadAvatar(path);
  EXPECT_EQ(read.shape_parameters, avatar.shape_parameters);
  EXPECT_EQ(read.skinning_parameters, avatar.skinning_parameters);
  EXPECT_EQ(read.shape_options.hidden_widths,
            avatar.shape_options.hidden_widths);
  EXPECT_EQ(read.shape_options.skip_layers, avatar.shape_options.skip_layers);
  EXPECT_EQ(read.body_model, avatar.body_model);
  EXPECT_EQ(read.betas, avatar.betas);
  EXPECT_EQ(read.canonical_pose, avatar.canonical_pose);

  std::mt19937_64 random(5);
  std::uniform_real_distribution<double> uniform(-0.5, 0.5);
  Eigen::MatrixXd points(3, 50);
  for (int i = 0; i < points.size(); ++i) points.data()[i] = uniform(random);
  const Eigen::MatrixXd pose = Eigen::MatrixXd::Constant(kBodyPoseDim, 1, 0.1);
  Eigen::MatrixXd before, after;
  ShapeNetwork(avatar.shape_options)
      .Values(avatar.shape_parameters.data(), points, pose, &before, nullptr);
  ShapeNetwork(read.shape_options)
      .Values(read.shape_parameters.data(), points, pose, &after, nullptr);
  EXPECT_EQ(before, after);
}

TEST(Avatar, BadFilesAreInputErrorsNamingTheFile) {
  const std::string dir = MakeTestDir();
  const std::string path = JoinPath(dir, "a.avatar");
  WriteAvatar(path, SmallAvatar());
  const std::string contents = ReadFileToString(path);

  const std::string truncated = JoinPath(dir, "truncated.avatar");
  std::ofstream(truncated, std::ios::binary)
      << contents.substr(0, contents.size() - 8);
  EXPECT_NE(InputErrorMessage([&] {
              ReadAvatar(truncated);
            }).find("truncated.avatar: avatar holds"),
            std::string::npos);

  const std::string version = JoinPath(dir, "version.avatar");
  std::string changed = contents;
  const size_t at = changed.find("\"format_version\": 1");
  ASSERT_NE(at, std::string::npos) << contents.substr(0, 200);
  changed.replace(at, 19, "\"format_version\": 7");
  std::ofstream(version, std::ios::binary) << changed;
  EXPECT_NE(
      InputErrorMessage([&] { ReadAvatar(version); }).find("format version 7"),
      std::string::npos);

  const std::string other = JoinPath(dir, "other.avatar");
  std::ofstream(other) << "ply\nformat ascii 1.0\n";
  EXPECT_NE(InputErrorMessage([&] {
              ReadAvatar(other);
            }).find("not a pina avatar file"),
            std::string::npos);

  EXPECT_NE(InputErrorMessage([&] {
              ReadAvatar(JoinPath(dir, "missing.avatar"));
            }).find("missing.avatar"),
            std::string::npos);
}

// Colour is an optional block: an avatar with a colour mesh is format
// version 2 and reads back exactly (8-bit colours); one without stays
// version 1, the layout before colour, byte for byte.
TEST(Avatar, ColourMeshRoundTripsAndOnlyColourChangesTheVersion) {
  const std::string dir = MakeTestDir();
  const Avatar plain = SmallAvatar();
  WriteAvatar(JoinPath(dir, "plain.avatar"), plain);
  const std::string plain_contents =
      ReadFileToString(JoinPath(dir, "plain.avatar"));
  EXPECT_NE(plain_contents.find("\"format_version\": 1"), std::string::npos);
  EXPECT_EQ(plain_contents.find("color"), std::string::npos);
  EXPECT_FALSE(ReadAvatar(JoinPath(dir, "plain.avatar")).has_color());

  Avatar colored = plain;
  colored.color_mesh = MakeIcosphere(Eigen::Vector3d(0.1, 0.2, 0.3), 0.5, 1);
  for (int v = 0; v < colored.color_mesh.num_vertices(); ++v) {
    colored.color_mesh.vertex_colors.emplace_back(
        v / 255.0f, (255 - v) / 255.0f, (3 * v % 256) / 255.0f);
  }
  const std::string path = JoinPath(dir, "colored.avatar");
  WriteAvatar(path, colored);
  const std::string contents = ReadFileToString(path);
  EXPECT_NE(contents.find("\"format_version\": 2"), std::string::npos);
  const Avatar read = ReadAvatar(path);
  ASSERT_TRUE(read.has_color());
  EXPECT_EQ(read.shape_parameters, plain.shape_parameters);
  EXPECT_EQ(read.color_mesh.vertices, colored.color_mesh.vertices);
  EXPECT_EQ(read.color_mesh.faces, colored.color_mesh.faces);
  ASSERT_EQ(read.color_mesh.vertex_colors.size(),
            colored.color_mesh.vertex_colors.size());
  for (size_t v = 0; v < read.color_mesh.vertex_colors.size(); ++v) {
    EXPECT_EQ(read.color_mesh.vertex_colors[v],
              colored.color_mesh.vertex_colors[v]);
  }
  // The weights and the header are those of the plain file.
  EXPECT_EQ(contents.substr(
                contents.find('\n', 12) + 1,
                plain_contents.size() - plain_contents.find('\n', 12) - 1),
            plain_contents.substr(plain_contents.find('\n', 12) + 1));

  const std::string truncated = JoinPath(dir, "truncated.avatar");
  std::ofstream(truncated, std::ios::binary)
      << contents.substr(0, contents.size() - 4);
  EXPECT_NE(InputErrorMessage([&] {
              ReadAvatar(truncated);
            }).find("truncated.avatar: avatar holds"),
            std::string::npos);
}

TEST(Avatar, MustMatchTheBodyItIsPosedOn) {
  const BodyModel body = MakeDefaultBody();
  Avatar avatar;
  CheckAvatarMatchesBody(avatar, "a.avatar", body);
  avatar.betas = Eigen::VectorXd::Zero(body.num_betas() + 1);
  EXPECT_NE(InputErrorMessage([&] {
              CheckAvatarMatchesBody(avatar, "a.avatar", body);
            }).find("a.avatar: 11 betas but the body model has 10"),
            std::string::npos);
  avatar.betas.resize(0);
  avatar.skinning_options.num_bones = 20;
  EXPECT_NE(InputErrorMessage([&] {
              CheckAvatarMatchesBody(avatar, "a.avatar", body);
            }).find("a.avatar: the skinning network has 20 bones, expected 24"),
            std::string::npos);
}

TEST(Avatar, BodyModelIsTheGivenOneOrTheAvatars) {
  Avatar avatar;
  EXPECT_EQ(LoadAvatarBodyModel(avatar, "a.avatar", "").source, "default");
  const std::string path = JoinPath(MakeTestDir(), "body.npz");
  WriteBodyModel(path, MakeDefaultBody());
  EXPECT_EQ(LoadAvatarBodyModel(avatar, "a.avatar", path).source, path);
  avatar.body_model = path;
  EXPECT_EQ(LoadAvatarBodyModel(avatar, "a.avatar", "").source, path);
  avatar.body_model = path + ".missing";
  EXPECT_THROW(LoadAvatarBodyModel(avatar, "a.avatar", ""), InputError);
}

}  // namespace
}  // namespace pina
