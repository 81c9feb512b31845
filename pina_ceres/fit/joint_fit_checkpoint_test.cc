// Stage-2 checkpoints (fit/joint_fit_checkpoint.h): what is written reads
// back bit for bit and replaces the previous checkpoint, a fit continued from
// a checkpoint on disk is the fit that ran through, a checkpoint of other
// inputs or options is refused, and a missing or damaged one is an
// InputError naming the file.
#include "pina_ceres/fit/joint_fit_checkpoint.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <limits>
#include <random>

#include "pina_ceres/fit/fit_test_util.h"
#include "pina_ceres/util/file.h"
#include "pina_ceres/util/random.h"
#include "tests/test_util.h"

namespace pina {
namespace {

namespace fs = std::filesystem;
using fit_testing::Body;
using fit_testing::ExpectSameFit;
using fit_testing::Observations;
using fit_testing::PretrainedAvatar;
using fit_testing::TinyRoundOptions;
using fit_testing::TruePoses;

// A state with arbitrary values (no fit): small networks with random
// weights, shifted poses, a few history rows with awkward numbers.
JointFitState ArbitraryState(uint64_t seed) {
  std::mt19937_64 random(seed);
  JointFitState state;
  Avatar& avatar = state.avatar;
  avatar.shape_options.hidden_widths = {8, 8};
  avatar.shape_options.skip_layers = {};
  avatar.shape_options.num_frequencies = 1;
  avatar.skinning_options.hidden_widths = {8};
  avatar.shape_parameters.resize(
      ShapeNetwork(avatar.shape_options).num_parameters());
  avatar.skinning_parameters.resize(
      SkinningNetwork(avatar.skinning_options).num_parameters());
  for (double& weight : avatar.shape_parameters)
    weight = StandardNormal(&random);
  for (double& weight : avatar.skinning_parameters) {
    weight = StandardNormal(&random);
  }
  state.poses = TruePoses();
  for (PoseVector& pose : state.poses.poses) pose[5] += Uniform01(&random);
  state.rounds = 7;
  state.seconds = 1.0 / 3.0 + seed;
  for (int f = 0; f < state.poses.num_frames(); ++f) {
    state.initial_errors.push_back({Uniform01(&random) * 1e-2, 0.25});
  }
  // A frame without any root has an infinite error.
  state.initial_errors[1].mean_abs_sdf =
      std::numeric_limits<double>::infinity();
  state.iterations = {{0, "poses", 0, 0.1, 1.0 / 7.0},
                      {0, "networks", 12, 2.5, 1e-300},
                      {6, "poses", 3, 123.456789012345678, 0.0}};
  return state;
}

void ExpectSameState(const JointFitState& actual,
                     const JointFitState& expected) {
  EXPECT_EQ(actual.avatar.shape_parameters, expected.avatar.shape_parameters);
  EXPECT_EQ(actual.avatar.skinning_parameters,
            expected.avatar.skinning_parameters);
  EXPECT_EQ(actual.poses.poses, expected.poses.poses);
  EXPECT_EQ(actual.poses.translations, expected.poses.translations);
  EXPECT_EQ(actual.rounds, expected.rounds);
  EXPECT_EQ(actual.seconds, expected.seconds);
  ASSERT_EQ(actual.initial_errors.size(), expected.initial_errors.size());
  for (size_t f = 0; f < expected.initial_errors.size(); ++f) {
    EXPECT_EQ(actual.initial_errors[f].mean_abs_sdf,
              expected.initial_errors[f].mean_abs_sdf);
    EXPECT_EQ(actual.initial_errors[f].without_root_fraction,
              expected.initial_errors[f].without_root_fraction);
  }
  ASSERT_EQ(actual.iterations.size(), expected.iterations.size());
  for (size_t i = 0; i < expected.iterations.size(); ++i) {
    const JointFitIteration& a = actual.iterations[i];
    const JointFitIteration& e = expected.iterations[i];
    EXPECT_EQ(a.round, e.round);
    EXPECT_EQ(a.stage, e.stage);
    EXPECT_EQ(a.iteration, e.iteration);
    EXPECT_EQ(a.seconds, e.seconds);
    EXPECT_EQ(a.cost, e.cost);
  }
}

JointFitCheckpoint ArbitraryCheckpoint(uint64_t seed) {
  const JointFitState state = ArbitraryState(seed);
  PoseSequence initial = TruePoses();
  initial.translations[0].x() += 0.01;
  JointFitCheckpoint checkpoint = MakeJointFitCheckpoint(
      state, Observations(TruePoses(), 0.0), initial, TinyRoundOptions());
  checkpoint.info["body_model"] = "/some folder/body.npz";
  checkpoint.info["fitted_frames"] = "0,1,3";
  return checkpoint;
}

TEST(JointFitCheckpoint, ReadsBackEveryBitAndReplacesThePreviousOne) {
  const std::string dir = JoinPath(MakeTestDir(), "checkpoint");
  WriteJointFitCheckpoint(dir, ArbitraryCheckpoint(1));
  const JointFitCheckpoint second = ArbitraryCheckpoint(2);
  WriteJointFitCheckpoint(dir, second);
  const JointFitCheckpoint read = ReadJointFitCheckpoint(dir);
  ExpectSameState(read.state, second.state);
  EXPECT_EQ(read.initial_poses.translations, second.initial_poses.translations);
  EXPECT_EQ(read.observations_fingerprint, second.observations_fingerprint);
  EXPECT_EQ(read.options, second.options);
  EXPECT_EQ(read.info, second.info);
  // The first checkpoint's files are gone: the manifest and four files.
  int num_files = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    ++num_files;
    EXPECT_EQ(entry.path().filename().string().find("000001"),
              std::string::npos)
        << entry.path();
  }
  EXPECT_EQ(num_files, 5);
  // A fit stopped before its first iteration has no history yet.
  JointFitCheckpoint empty = ArbitraryCheckpoint(3);
  empty.state.iterations.clear();
  empty.state.rounds = 0;
  WriteJointFitCheckpoint(dir, empty);
  ExpectSameState(ReadJointFitCheckpoint(dir).state, empty.state);
  WriteJointFitCheckpoint(dir, second);
  // A writer stopped before its manifest leaves files the manifest does not
  // name; the checkpoint is still the last complete one.
  WriteStringAtomically(JoinPath(dir, "000005.avatar"), "half written");
  ExpectSameState(ReadJointFitCheckpoint(dir).state, second.state);
}

TEST(JointFitCheckpoint, AFitContinuedFromDiskIsTheFitThatRanThrough) {
  const std::vector<FitObservation> frames = Observations(TruePoses(), 0.01);
  PoseSequence initial = TruePoses();
  initial.translations[1] += Eigen::Vector3d(0.01, 0.0, -0.01);
  const JointFitOptions options = TinyRoundOptions();  // 2 rounds.
  const std::string dir = JoinPath(MakeTestDir(), "checkpoint");
  JointFitCallbacks callbacks;
  callbacks.round_done = [&](const JointFitState& state) {
    if (state.rounds == 1) {
      WriteJointFitCheckpoint(
          dir, MakeJointFitCheckpoint(state, frames, initial, options));
    }
  };
  const JointFitResult through = FitAvatarToFrames(
      Body(), PretrainedAvatar(), frames, initial, options, callbacks);
  ASSERT_EQ(through.rounds, 2);

  const JointFitCheckpoint checkpoint = ReadJointFitCheckpoint(dir);
  EXPECT_EQ(checkpoint.state.rounds, 1);
  CheckJointFitCheckpoint(checkpoint, dir, frames, initial, options);
  const JointFitResult continued = ContinueJointFit(
      Body(), frames, checkpoint.initial_poses, options, checkpoint.state);
  ExpectSameFit(continued, through);
}

TEST(JointFitCheckpoint, ACheckpointOfOtherInputsOrOptionsIsRefused) {
  const std::vector<FitObservation> frames = Observations(TruePoses(), 0.0);
  const PoseSequence initial = TruePoses();
  const JointFitOptions options = TinyRoundOptions();
  const JointFitCheckpoint checkpoint =
      MakeJointFitCheckpoint(ArbitraryState(1), frames, initial, options);
  // A continued fit may run longer.
  JointFitOptions longer = options;
  longer.max_rounds = 50;
  longer.time_limit_seconds = 10.0;
  CheckJointFitCheckpoint(checkpoint, "ckpt", frames, initial, longer);

  const auto message = [&](const std::vector<FitObservation>& other_frames,
                           const PoseSequence& other_initial,
                           const JointFitOptions& other_options) {
    return InputErrorMessage([&] {
      CheckJointFitCheckpoint(
          checkpoint, "ckpt", other_frames, other_initial, other_options);
    });
  };
  std::vector<FitObservation> fewer = frames;
  fewer.pop_back();
  EXPECT_EQ(message(fewer, initial, options),
            "ckpt: made for a fit of 3 frames, but this one has 2");
  std::vector<FitObservation> moved = frames;
  moved[2].points(1, 100) += 1e-9;
  EXPECT_NE(message(moved, initial, options).find("other observed points"),
            std::string::npos);
  PoseSequence other_initial = initial;
  other_initial.poses[0][10] += 1e-12;
  EXPECT_EQ(message(frames, other_initial, options),
            "ckpt: made from other initial poses");
  JointFitOptions other_options = options;
  other_options.surface_points = 61;
  EXPECT_EQ(message(frames, initial, other_options),
            "ckpt: made with surface_points = 60, but this fit has "
            "surface_points = 61");
  other_options = options;
  other_options.optimize_skinning = false;
  EXPECT_EQ(message(frames, initial, other_options),
            "ckpt: made with optimize_skinning = 1, but this fit has "
            "optimize_skinning = 0");
  // A checkpoint from before optimize_skinning existed was made with the
  // skinning learned.
  JointFitCheckpoint older = checkpoint;
  older.options.erase(
      std::remove_if(
          older.options.begin(),
          older.options.end(),
          [](const auto& entry) { return entry.first == "optimize_skinning"; }),
      older.options.end());
  ASSERT_EQ(older.options.size() + 1, checkpoint.options.size());
  CheckJointFitCheckpoint(older, "ckpt", frames, initial, options);
  EXPECT_EQ(InputErrorMessage([&] {
              CheckJointFitCheckpoint(
                  older, "ckpt", frames, initial, other_options);
            }),
            "ckpt: made with optimize_skinning = 1, but this fit has "
            "optimize_skinning = 0");
  other_options = options;
  other_options.seed = 2;
  EXPECT_NE(message(frames, initial, other_options).find("seed = 1"),
            std::string::npos);
}

TEST(JointFitCheckpoint, AMissingOrDamagedCheckpointIsAnInputError) {
  const std::string dir = JoinPath(MakeTestDir(), "checkpoint");
  const auto read_error = [&] {
    return InputErrorMessage([&] { ReadJointFitCheckpoint(dir); });
  };
  EXPECT_NE(read_error().find(JoinPath(dir, "checkpoint.txt")),
            std::string::npos);

  WriteJointFitCheckpoint(dir, ArbitraryCheckpoint(1));
  const std::string manifest_path = JointFitCheckpointManifest(dir);
  const std::string manifest = ReadFileToString(manifest_path);
  // Cut before its last line.
  WriteStringAtomically(manifest_path, manifest.substr(0, manifest.size() - 4));
  EXPECT_NE(read_error().find("truncated"), std::string::npos) << read_error();
  WriteStringAtomically(manifest_path, "something else\n" + manifest);
  EXPECT_NE(read_error().find("not a stage-2 checkpoint"), std::string::npos);
  // A data file lost or cut short.
  WriteStringAtomically(manifest_path, manifest);
  fs::remove(JoinPath(dir, "000001_poses.npz"));
  EXPECT_NE(read_error().find("000001_poses.npz"), std::string::npos);
  WriteJointFitCheckpoint(dir, ArbitraryCheckpoint(1));
  const std::string avatar = JoinPath(dir, "000002.avatar");
  const std::string bytes = ReadFileToString(avatar);
  WriteStringAtomically(avatar, bytes.substr(0, bytes.size() - 8));
  EXPECT_NE(read_error().find("000002.avatar"), std::string::npos);
}

}  // namespace
}  // namespace pina
