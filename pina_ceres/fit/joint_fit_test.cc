// Stage 2 (fit/joint_fit.h) on frames sampled from a known posed body: the
// pose step brings perturbed poses back towards the truth with the networks
// untouched, the network step makes a body-pretrained avatar grow into a
// thicker subject with the poses untouched, and bad input is reported.
#include "pina_ceres/fit/joint_fit.h"

#include <gtest/gtest.h>

#include <random>

#include "pina_ceres/fit/fit_test_avatar.h"
#include "pina_ceres/geometry/surface_sampling.h"
#include "pina_ceres/util/error.h"

namespace pina {
namespace {

constexpr int kNumFrames = 3;

using fit_test::Body;
using fit_test::PretrainedAvatar;

PoseSequence TruePoses() {
  PoseSequence poses = MakeProceduralMotion("walk", 12);
  PoseSequence selected;
  for (int f = 0; f < kNumFrames; ++f) {
    selected.poses.push_back(poses.poses[4 * f]);
    selected.translations.push_back(poses.translations[4 * f] +
                                    Eigen::Vector3d(0, 0, 0));
  }
  return selected;
}

// Points and normals all over the posed body, pushed `offset` metres out
// along the vertex normals (a thicker subject for offset > 0).
std::vector<FitObservation> Observations(const PoseSequence& poses,
                                         double offset) {
  const BodyPoser poser(Body(), Eigen::VectorXd());
  std::vector<FitObservation> frames;
  for (int f = 0; f < poses.num_frames(); ++f) {
    TriangleMesh mesh = poser.PosedMesh(poses.poses[f], poses.translations[f]);
    mesh.ComputeVertexNormals();
    for (size_t v = 0; v < mesh.vertices.size(); ++v) {
      mesh.vertices[v] += offset * mesh.vertex_normals[v];
    }
    const SurfaceSamples samples = SampleSurface(mesh, 3000, 10 + f);
    frames.push_back(ObservationInWorld("frame " + std::to_string(f),
                                        samples.points,
                                        samples.normals,
                                        Eigen::Isometry3d::Identity()));
  }
  return frames;
}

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
  const JointFitResult result =
      FitAvatarToFrames(Body(),
                        PretrainedAvatar(),
                        frames,
                        initial,
                        options,
                        [&](const JointFitIteration& row) {
                          EXPECT_EQ(row.stage, "poses");
                          ++calls;
                        });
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
