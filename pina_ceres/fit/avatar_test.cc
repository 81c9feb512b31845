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
