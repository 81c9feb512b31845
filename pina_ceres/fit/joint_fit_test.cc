// Stage 2 (fit/joint_fit.h) on frames sampled from a known posed body: the
// pose step brings perturbed poses back towards the truth with the networks
// untouched, the network step makes a body-pretrained avatar grow into a
// thicker subject with the poses untouched, a fit continued from the state
// after a round is the fit that ran through (bit for bit), a stop request
// ends the fit after the running step, the paper's ablations (skinning held
// at stage 1, no pose conditioning) run, a long sequence is worked on in
// batches whose cost does not grow with its length, and bad input is
// reported.
#include "pina_ceres/fit/joint_fit.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <set>

#include "pina_ceres/fit/fit_test_util.h"
#include "pina_ceres/util/error.h"

namespace pina {
namespace {

using fit_testing::Body;
using fit_testing::ExpectSameFit;
using fit_testing::kNumFrames;
using fit_testing::Observations;
using fit_testing::PretrainedAvatar;
using fit_testing::PretrainSmallAvatar;
using fit_testing::TinyRoundOptions;
using fit_testing::TruePoses;

// Mean distance between the posed joints of `a` and `b` (metres).
double Mpjpe(const PoseSequence& a, const PoseSequence& b) {
  const BodyPoser poser(Body(), Eigen::VectorXd());
  double sum = 0;
  for (int f = 0; f < a.num_frames(); ++f) {
    BoneTransforms<double> bones_a, bones_b;
    poser.PoseVertices(a.poses[f], a.translations[f], &bones_a);
    poser.PoseVertices(b.poses[f], b.translations[f], &bones_b);
    for (int j = 0; j < kNumJoints; ++j) {
      const Eigen::Vector4d joint =
          poser.rest_joints().row(j).transpose().homogeneous();
      sum += (bones_a[j] * joint - bones_b[j] * joint).norm();
    }
  }
  return sum / (a.num_frames() * kNumJoints);
}

double MeanError(const std::vector<FrameSurfaceError>& errors) {
  double sum = 0;
  for (const FrameSurfaceError& error : errors) sum += error.mean_abs_sdf;
  return sum / errors.size();
}

JointFitOptions FastOptions() {
  JointFitOptions options;
  options.surface_points = 600;
  options.normal_points = 150;
  options.off_surface_points = 200;
  options.eikonal_points = 100;
  options.num_evaluation_points = 600;
  options.time_limit_seconds = 60.0;  // The round limits below end it.
  return options;
}

TEST(JointFit, PoseStepRecoversPerturbedPosesAndKeepsTheNetworks) {
  const PoseSequence truth = TruePoses();
  const std::vector<FitObservation> frames = Observations(truth, 0.0);
  PoseSequence initial = truth;
  std::mt19937_64 random(3);
  std::normal_distribution<double> angle(0.0, 0.08);
  for (int f = 0; f < kNumFrames; ++f) {
    for (int joint : {1, 2, 4, 5, 16, 17, 18, 19}) {
      for (int k = 0; k < 3; ++k)
        initial.poses[f][3 * joint + k] += angle(random);
    }
    initial.translations[f] += Eigen::Vector3d(0.02, -0.015, 0.02);
  }
  JointFitOptions options = FastOptions();
  options.optimize_networks = false;
  options.max_rounds = 3;
  options.initial_pose_rotation_weight = 0.0;  // Nothing to hold back here.
  int calls = 0;
  JointFitCallbacks callbacks;
  callbacks.progress = [&](const JointFitIteration& row) {
    EXPECT_EQ(row.stage, "poses");
    ++calls;
  };
  const JointFitResult result = FitAvatarToFrames(
      Body(), PretrainedAvatar(), frames, initial, options, callbacks);
  const double before = Mpjpe(initial, truth);
  const double after = Mpjpe(result.poses, truth);
  EXPECT_GT(before, 0.02);
  EXPECT_LT(after, 0.5 * before) << before << " -> " << after;
  EXPECT_LT(MeanError(result.final_errors), MeanError(result.initial_errors));
  EXPECT_EQ(result.rounds, 3);
  EXPECT_GT(calls, 3);
  EXPECT_EQ(result.avatar.shape_parameters,
            PretrainedAvatar().shape_parameters);
  EXPECT_EQ(result.avatar.skinning_parameters,
            PretrainedAvatar().skinning_parameters);
}

TEST(JointFit, NetworkStepLearnsAThickerSubjectAndKeepsThePoses) {
  const PoseSequence truth = TruePoses();
  constexpr double kOffset = 0.015;
  const std::vector<FitObservation> frames = Observations(truth, kOffset);
  JointFitOptions options = FastOptions();
  options.optimize_poses = false;
  options.max_rounds = 2;
  options.network_iterations = 40;
  const JointFitResult result =
      FitAvatarToFrames(Body(), PretrainedAvatar(), frames, truth, options);
  const double before = MeanError(result.initial_errors);
  const double after = MeanError(result.final_errors);
  // The body-shaped avatar starts about the offset away from the points.
  EXPECT_GT(before, 0.6 * kOffset);
  EXPECT_LT(after, 0.5 * before) << before << " -> " << after;
  for (int f = 0; f < kNumFrames; ++f) {
    EXPECT_EQ(result.poses.poses[f], truth.poses[f]);
    EXPECT_EQ(result.poses.translations[f], truth.translations[f]);
    EXPECT_LT(result.final_errors[f].without_root_fraction, 0.02);
  }
}

// A thicker subject seen from slightly shifted initial poses: both steps
// have work in every round.
struct ThickerSubject {
  std::vector<FitObservation> frames = Observations(TruePoses(), 0.01);
  PoseSequence initial = [] {
    PoseSequence poses = TruePoses();
    for (Eigen::Vector3d& translation : poses.translations) {
      translation += Eigen::Vector3d(0.01, 0.0, -0.01);
    }
    return poses;
  }();
};

TEST(JointFit, ContinuingFromTheStateAfterARoundRunsTheSameRounds) {
  const ThickerSubject subject;
  const JointFitOptions options = TinyRoundOptions();  // 2 rounds.
  std::vector<JointFitState> states;
  JointFitCallbacks callbacks;
  callbacks.round_done = [&](const JointFitState& state) {
    states.push_back(state);
  };
  const JointFitResult through = FitAvatarToFrames(Body(),
                                                   PretrainedAvatar(),
                                                   subject.frames,
                                                   subject.initial,
                                                   options,
                                                   callbacks);
  EXPECT_EQ(through.rounds, 2);
  EXPECT_NE(through.avatar.shape_parameters,
            PretrainedAvatar().shape_parameters);
  ASSERT_EQ(states.size(), 2u);
  EXPECT_EQ(states[0].rounds, 1);
  EXPECT_GT(states[0].seconds, 0.0);
  // Round 1 draws the samples it drew in the fit that ran through.
  const JointFitResult continued = ContinueJointFit(
      Body(), subject.frames, subject.initial, options, states[0]);
  ExpectSameFit(continued, through);
  EXPECT_GT(continued.seconds, states[0].seconds);
}

// The paper's ablation of learned skinning: held, the skinning network keeps
// its stage-1 weights bit for bit while the shape network learns.
TEST(JointFit, WithoutSkinningOptimisationOnlyTheShapeNetworkLearns) {
  const ThickerSubject subject;
  JointFitOptions options = TinyRoundOptions();
  options.max_rounds = 1;
  for (bool optimize_skinning : {true, false}) {
    SCOPED_TRACE(optimize_skinning);
    options.optimize_skinning = optimize_skinning;
    const JointFitResult result = FitAvatarToFrames(
        Body(), PretrainedAvatar(), subject.frames, subject.initial, options);
    EXPECT_EQ(result.rounds, 1);
    EXPECT_NE(result.avatar.shape_parameters,
              PretrainedAvatar().shape_parameters);
    EXPECT_EQ(result.avatar.skinning_parameters ==
                  PretrainedAvatar().skinning_parameters,
              !optimize_skinning);
  }
}

// The paper's ablation of pose conditioning: an avatar whose shape network
// has no pose input goes through stage 2 and learns the thicker subject.
TEST(JointFit, AnAvatarWithoutPoseConditioningLearnsTheFrames) {
  const ThickerSubject subject;
  const Avatar initial = PretrainSmallAvatar(/*pose_conditioning=*/false);
  ASSERT_LT(initial.shape_parameters.size(),
            PretrainedAvatar().shape_parameters.size());
  const JointFitResult result = FitAvatarToFrames(
      Body(), initial, subject.frames, subject.initial, TinyRoundOptions());
  EXPECT_EQ(result.rounds, 2);
  EXPECT_FALSE(result.avatar.shape_options.pose_conditioning);
  EXPECT_EQ(result.avatar.shape_parameters.size(),
            initial.shape_parameters.size());
  EXPECT_LT(MeanError(result.final_errors), MeanError(result.initial_errors));
}

// Stops in round 0, so that the state to compare with is the start.
JointFitResult FitStoppedAt(const ThickerSubject& subject,
                            const std::string& stage,
                            int iteration) {
  bool stop = false;
  JointFitCallbacks callbacks;
  callbacks.progress = [&](const JointFitIteration& row) {
    stop = row.stage == stage && row.iteration == iteration;
  };
  callbacks.should_stop = [&] { return stop; };
  callbacks.round_done = [](const JointFitState&) {
    ADD_FAILURE() << "a round completed";
  };
  return FitAvatarToFrames(Body(),
                           PretrainedAvatar(),
                           subject.frames,
                           subject.initial,
                           TinyRoundOptions(),
                           callbacks);
}

TEST(JointFit, AStopDuringThePoseStepEndsTheFitAfterThatStep) {
  const ThickerSubject subject;
  const JointFitResult stopped = FitStoppedAt(subject, "poses", 1);
  EXPECT_TRUE(stopped.interrupted);
  EXPECT_EQ(stopped.rounds, 0);  // Round 0 did not complete.
  // The pose step ended after the iteration that asked, with the poses it
  // had reached, and no network step ran.
  const JointFitIteration& last = stopped.iterations.back();
  EXPECT_EQ(last.round, 0);
  EXPECT_EQ(last.stage, "poses");
  EXPECT_EQ(last.iteration, 1);
  EXPECT_EQ(stopped.avatar.shape_parameters,
            PretrainedAvatar().shape_parameters);
  EXPECT_EQ(stopped.avatar.skinning_parameters,
            PretrainedAvatar().skinning_parameters);
  EXPECT_NE(stopped.poses.translations, subject.initial.translations);
  ASSERT_EQ(stopped.final_errors.size(), static_cast<size_t>(kNumFrames));
  // Continuing runs round 0 again from there.
  JointFitOptions one_round = TinyRoundOptions();
  one_round.max_rounds = 1;
  const JointFitResult continued = ContinueJointFit(
      Body(), subject.frames, subject.initial, one_round, stopped);
  EXPECT_FALSE(continued.interrupted);
  EXPECT_EQ(continued.rounds, 1);
  EXPECT_EQ(continued.iterations[stopped.iterations.size()].round, 0);
}

TEST(JointFit, AStopDuringTheNetworkStepEndsTheFitAfterThatStep) {
  const ThickerSubject subject;
  const JointFitResult stopped = FitStoppedAt(subject, "networks", 1);
  EXPECT_TRUE(stopped.interrupted);
  EXPECT_EQ(stopped.rounds, 0);
  // L-BFGS kept its iteration 1 (of 3) and stopped there.
  const JointFitIteration& last = stopped.iterations.back();
  EXPECT_EQ(last.round, 0);
  EXPECT_EQ(last.stage, "networks");
  EXPECT_EQ(last.iteration, 1);
  EXPECT_NE(stopped.avatar.shape_parameters,
            PretrainedAvatar().shape_parameters);
  for (const FrameSurfaceError& error : stopped.final_errors) {
    EXPECT_TRUE(std::isfinite(error.mean_abs_sdf));
  }
}

TEST(JointFit, RoundFramesTakeOneFrameOfEveryStretchAndVisitEveryFrame) {
  for (const auto& [num_frames, batch_size] :
       std::vector<std::pair<int, int>>{{300, 20}, {103, 20}, {21, 20}}) {
    const int cycle = (num_frames + batch_size - 1) / batch_size;
    std::set<int> visited;
    for (int round = 0; round < cycle; ++round) {
      const std::vector<int> batch = RoundFrames(num_frames, batch_size, round);
      ASSERT_EQ(static_cast<int>(batch.size()), batch_size);
      for (int s = 0; s < batch_size; ++s) {
        // Frame batch[s] lies in stretch s.
        EXPECT_GE(batch[s], s * num_frames / batch_size) << num_frames;
        EXPECT_LT(batch[s], (s + 1) * num_frames / batch_size) << num_frames;
        visited.insert(batch[s]);
      }
    }
    EXPECT_EQ(static_cast<int>(visited.size()), num_frames) << num_frames;
  }
  // A sequence no longer than the batch, or batch 0: every frame.
  EXPECT_EQ(RoundFrames(5, 20, 7), (std::vector<int>{0, 1, 2, 3, 4}));
  EXPECT_EQ(RoundFrames(5, 0, 3), (std::vector<int>{0, 1, 2, 3, 4}));
  EXPECT_EQ(RoundFrames(5, 5, 3), (std::vector<int>{0, 1, 2, 3, 4}));
}

// The frames of the walk, `num_frames` of them cycling through its poses.
PoseSequence CyclingPoses(int num_frames) {
  const PoseSequence walk = TruePoses();
  PoseSequence poses;
  for (int f = 0; f < num_frames; ++f) {
    poses.poses.push_back(walk.poses[f % walk.num_frames()]);
    poses.translations.push_back(walk.translations[f % walk.num_frames()]);
  }
  return poses;
}

TEST(JointFit, ARoundEvaluatesAsManySamplesForALongSequenceAsForAShortOne) {
  // Samples drawn per round, without running the steps (what each step's
  // evaluations then go through).
  const auto round_samples = [](int num_frames, int frames_per_round) {
    const PoseSequence poses = CyclingPoses(num_frames);
    const std::vector<FitObservation> frames = Observations(poses, 0.0);
    JointFitOptions options = TinyRoundOptions();
    options.frames_per_round = frames_per_round;
    options.optimize_poses = false;
    options.optimize_networks = false;
    std::vector<JointFitRound> rounds;
    JointFitCallbacks callbacks;
    callbacks.round_started = [&](const JointFitRound& round) {
      rounds.push_back(round);
    };
    FitAvatarToFrames(
        Body(), PretrainedAvatar(), frames, poses, options, callbacks);
    EXPECT_EQ(rounds.size(), 2u);
    return rounds;
  };
  const JointFitOptions options = TinyRoundOptions();
  const int per_frame = options.surface_points + options.normal_points +
                        options.off_surface_points + options.eikonal_points;
  const std::vector<JointFitRound> short_run = round_samples(4, 2);
  const std::vector<JointFitRound> long_run = round_samples(12, 2);
  for (int r = 0; r < 2; ++r) {
    EXPECT_EQ(short_run[r].round, r);
    EXPECT_EQ(short_run[r].frames, RoundFrames(4, 2, r));
    EXPECT_EQ(long_run[r].frames, RoundFrames(12, 2, r));
    EXPECT_EQ(short_run[r].num_samples, 2 * per_frame);
    EXPECT_EQ(long_run[r].num_samples, short_run[r].num_samples);
  }
  // Without batches the count grows with the frames.
  EXPECT_EQ(round_samples(12, 0)[0].num_samples, 12 * per_frame);
}

TEST(JointFit, ABatchedRoundMovesOnlyItsFramesPoses) {
  PoseSequence truth = CyclingPoses(4);
  const std::vector<FitObservation> frames = Observations(truth, 0.0);
  // Every frame's pose off the truth, so that the pose step moves it.
  PoseSequence initial = truth;
  for (int f = 0; f < initial.num_frames(); ++f) {
    initial.translations[f].x() += 0.02;
  }
  JointFitOptions options = TinyRoundOptions();
  options.frames_per_round = 2;
  options.max_rounds = 1;
  options.optimize_networks = false;
  const JointFitResult result =
      FitAvatarToFrames(Body(), PretrainedAvatar(), frames, initial, options);
  const std::vector<int> batch = RoundFrames(4, 2, 0);
  ASSERT_EQ(batch, (std::vector<int>{0, 2}));
  for (int f = 0; f < 4; ++f) {
    const bool in_batch = f == 0 || f == 2;
    const double moved =
        (result.poses.translations[f] - initial.translations[f]).norm();
    if (in_batch) {
      EXPECT_GT(moved, 1e-4) << f;
    } else {
      EXPECT_EQ(result.poses.poses[f], initial.poses[f]) << f;
      EXPECT_EQ(result.poses.translations[f], initial.translations[f]) << f;
    }
  }
  // The final errors cover every frame, not just the batch.
  EXPECT_EQ(result.final_errors.size(), 4u);
}

TEST(JointFit, BadInputIsReported) {
  const PoseSequence truth = TruePoses();
  std::vector<FitObservation> frames = Observations(truth, 0.0);
  PoseSequence two = truth;
  two.poses.pop_back();
  two.translations.pop_back();
  EXPECT_THROW(
      FitAvatarToFrames(Body(), PretrainedAvatar(), frames, two, FastOptions()),
      InputError);
  EXPECT_THROW(
      ObservationInWorld("empty.png", {}, {}, Eigen::Isometry3d::Identity()),
      InputError);
  EXPECT_THROW(ObservationInWorld("uneven.png",
                                  {Eigen::Vector3d::Zero()},
                                  {},
                                  Eigen::Isometry3d::Identity()),
               InputError);
}

}  // namespace
}  // namespace pina
