// Shared by the fit module's stage-2 tests (joint_fit_test,
// joint_fit_checkpoint_test): a small avatar pretrained on the default body,
// frames sampled from the body posed by a known walk, the comparison of two
// fits (header only; not part of the library's API).
#ifndef PINA_CERES_FIT_FIT_TEST_UTIL_H_
#define PINA_CERES_FIT_FIT_TEST_UTIL_H_

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/default_body.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/fit/avatar.h"
#include "pina_ceres/fit/joint_fit.h"
#include "pina_ceres/fit/pretrain.h"
#include "pina_ceres/geometry/surface_sampling.h"

namespace pina {
namespace fit_testing {

inline constexpr int kNumFrames = 3;

inline const BodyModel& Body() {
  static const BodyModel* body = new BodyModel(MakeDefaultBody());
  return *body;
}

// A small avatar pretrained on the default body (a few seconds), its shape
// network conditioned on the pose or not.
inline Avatar PretrainSmallAvatar(bool pose_conditioning) {
  Avatar initial;
  initial.shape_options.hidden_widths = {32, 32, 32};
  initial.shape_options.skip_layers = {};
  initial.shape_options.num_frequencies = 4;
  initial.shape_options.pose_conditioning = pose_conditioning;
  initial.skinning_options.hidden_widths = {32, 32};
  PretrainOptions options;
  options.num_near_surface_points = 1500;
  options.num_uniform_points = 500;
  options.num_skinning_points = 1000;
  options.num_evaluation_points = 500;
  options.max_iterations = 400;
  options.time_limit_seconds = 8.0;
  return PretrainAvatar(Body(), initial, options).avatar;
}

// The pose-conditioned one, pretrained once per test binary.
inline const Avatar& PretrainedAvatar() {
  static const Avatar* avatar =
      new Avatar(PretrainSmallAvatar(/*pose_conditioning=*/true));
  return *avatar;
}

// kNumFrames frames of a walk.
inline PoseSequence TruePoses() {
  PoseSequence poses = MakeProceduralMotion("walk", 12);
  PoseSequence selected;
  for (int f = 0; f < kNumFrames; ++f) {
    selected.poses.push_back(poses.poses[4 * f]);
    selected.translations.push_back(poses.translations[4 * f]);
  }
  return selected;
}

// Points and normals all over the posed body, pushed `offset` metres out
// along the vertex normals (a thicker subject for offset > 0).
inline std::vector<FitObservation> Observations(const PoseSequence& poses,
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

// Few samples and iterations, two rounds: for tests of the round loop itself
// rather than of what it learns. (A network step costs a few seconds even so:
// every evaluation resamples the skinning grid.)
inline JointFitOptions TinyRoundOptions() {
  JointFitOptions options;
  options.surface_points = 60;
  options.normal_points = 15;
  options.off_surface_points = 20;
  options.eikonal_points = 20;
  options.num_evaluation_points = 60;
  options.pose_iterations = 2;
  options.network_iterations = 3;
  options.max_rounds = 2;
  // Rounds end the fits, never time: a step cut short by a time limit would
  // make them depend on the machine's speed.
  options.time_limit_seconds = 1e6;
  return options;
}

// Bit for bit: the same seed and thread count, no time limit reached.
inline void ExpectSameFit(const JointFitResult& actual,
                          const JointFitResult& expected) {
  EXPECT_EQ(actual.rounds, expected.rounds);
  EXPECT_EQ(actual.interrupted, expected.interrupted);
  EXPECT_EQ(actual.avatar.shape_parameters, expected.avatar.shape_parameters);
  EXPECT_EQ(actual.avatar.skinning_parameters,
            expected.avatar.skinning_parameters);
  ASSERT_EQ(actual.poses.num_frames(), expected.poses.num_frames());
  for (int f = 0; f < expected.poses.num_frames(); ++f) {
    EXPECT_EQ(actual.poses.poses[f], expected.poses.poses[f]) << f;
    EXPECT_EQ(actual.poses.translations[f], expected.poses.translations[f])
        << f;
    EXPECT_EQ(actual.final_errors[f].mean_abs_sdf,
              expected.final_errors[f].mean_abs_sdf)
        << f;
  }
  ASSERT_EQ(actual.iterations.size(), expected.iterations.size());
  for (size_t i = 0; i < expected.iterations.size(); ++i) {
    EXPECT_EQ(actual.iterations[i].round, expected.iterations[i].round) << i;
    EXPECT_EQ(actual.iterations[i].stage, expected.iterations[i].stage) << i;
    EXPECT_EQ(actual.iterations[i].cost, expected.iterations[i].cost) << i;
  }
}

}  // namespace fit_testing
}  // namespace pina

#endif  // PINA_CERES_FIT_FIT_TEST_UTIL_H_
