#include "pina_ceres/init/body_fitter.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/init/init_test_util.h"
#include "pina_ceres/synth/synthetic_sequence.h"
#include "tests/test_util.h"

namespace pina {
namespace {

using init_testing::CompareFit;
using init_testing::FitErrors;
using init_testing::LoadSyntheticFrames;

constexpr double kDegree = M_PI / 180.0;

const BodyModel& Body() {
  static const BodyModel body = MakeDefaultBody();
  return body;
}

// 320 x 288 (the Kinect NFOV binned 2x2), three frames of
// a 20-frame walk cycle turning by `turn_degrees` over the 20 frames, every
// `stride`-th frame.
SyntheticSequenceOptions SmallSequence(const std::string& subject,
                                       const std::string& noise,
                                       int stride = 1,
                                       double turn_degrees = 90) {
  SyntheticSequenceOptions options;
  const PoseSequence walk = MakeProceduralMotion("walk", 20, turn_degrees);
  for (int f = 0; f < 3; ++f) {
    options.poses.poses.push_back(walk.poses[stride * f]);
    options.poses.translations.push_back(walk.translations[stride * f]);
  }
  options.camera = CameraIntrinsics{320, 288, 252.0, 252.0, 159.5, 143.5};
  options.subject_name = subject;
  options.subject = ClothedSubjectPreset(subject);
  options.noise_name = noise;
  options.noise = SensorNoisePreset(noise);
  options.write_gt_meshes = false;
  return options;
}

BodyFitOptions FastOptions() {
  BodyFitOptions options;
  options.max_points = 800;
  options.max_visible_vertices = 300;
  options.verbose = false;
  return options;
}

struct CaseResult {
  BodyFitResult fit;
  FitErrors errors;
};

CaseResult RunCase(const SyntheticSequenceOptions& sequence,
                   const BodyFitOptions& options) {
  const std::string dir = MakeTestDir();
  WriteSyntheticSequence(Body(), sequence, dir);
  const PoseSequence truth = ReadPoseSequence(JoinPath(dir, "gt_poses.npz"));
  const std::vector<FrameObservation> frames =
      LoadSyntheticFrames(dir, sequence, options.max_points);
  const BodyFitter fitter(
      Body(), sequence.camera, SyntheticCamFromWorld(sequence), options);
  CaseResult result;
  result.fit = fitter.Fit(frames, nullptr, Eigen::VectorXd());
  result.errors = CompareFit(Body(), result.fit.poses, truth, sequence.betas);
  std::printf("mpjpe %.1f mm, v2v %.1f mm, translation %.1f mm, %.2f s\n",
              1e3 * result.errors.mpjpe,
              1e3 * result.errors.vertex_error,
              1e3 * result.errors.translation_error,
              result.fit.total_seconds);
  for (int j = 0; j < kNumJoints; ++j) {
    std::printf("  %-15s mean %5.1f max %5.1f deg\n",
                kJointNames[j],
                result.errors.mean_rotation_error[j] / kDegree,
                result.errors.max_rotation_error[j] / kDegree);
  }
  std::printf("  betas:");
  for (int b = 0; b < result.fit.poses.betas.size(); ++b)
    std::printf(" %.2f", result.fit.poses.betas[b]);
  std::printf("\n  rms:");
  for (double rms : result.fit.fit_rms) std::printf(" %.1f", 1e3 * rms);
  std::printf(" mm\n");
  return result;
}

// Joints whose rotation the depth of a walk determines (pelvis, spine, neck,
// hips, knees, shoulders, elbows); hands, feet, wrists, collars and the head
// are left to the prior and get a looser bound.
const std::vector<int> kObservedJoints = {
    0, 1, 2, 3, 4, 5, 6, 9, 12, 16, 17, 18, 19};

void ExpectErrorsWithin(const FitErrors& errors,
                        double mpjpe,
                        double translation,
                        double observed_rotation,
                        double any_rotation) {
  EXPECT_LT(errors.mpjpe, mpjpe);
  EXPECT_LT(errors.translation_error, translation);
  for (int j = 0; j < kNumJoints; ++j) {
    const bool observed =
        std::find(kObservedJoints.begin(), kObservedJoints.end(), j) !=
        kObservedJoints.end();
    EXPECT_LT(errors.max_rotation_error[j],
              (observed ? observed_rotation : any_rotation) * kDegree)
        << kJointNames[j];
  }
}

// Bounds (measured values about half of them): MPJPE 20 mm, root translation
// 15 mm, rotation of the observed joints 15 degrees, of the others 25.
TEST(BodyFitter, RecoversPoseOnCleanDepthFromTheAutomaticStart) {
  const CaseResult result =
      RunCase(SmallSequence("naked", "clean"), FastOptions());
  ExpectErrorsWithin(result.errors, 0.020, 0.015, 15, 25);
  for (bool valid : result.fit.valid) EXPECT_TRUE(valid);
}

// Time-of-flight artefacts (noise growing with depth, flying pixels, grazing
// dropouts, a segmentation-like mask border).
TEST(BodyFitter, RecoversPoseOnNoisyDepth) {
  const CaseResult result =
      RunCase(SmallSequence("naked", "kinect"), FastOptions());
  ExpectErrorsWithin(result.errors, 0.030, 0.025, 20, 30);
}

TEST(BodyFitter, RecoversShapeCoefficientsOnCleanDepth) {
  // A walk turning 270 degrees over 20 frames: yaw 0, 14 and 28 degrees.
  SyntheticSequenceOptions sequence = SmallSequence("naked", "clean", 1, 270);
  sequence.betas = BetasVector::Zero();
  sequence.betas[0] = 1.0;   // Height +4%.
  sequence.betas[4] = -1.0;  // Narrower shoulders.
  sequence.betas[6] = 1.5;   // Belly.
  // A naked subject: the clothing-aware weighting (which lets the body sit
  // inside loose clothing) would bias the shape towards a thinner body, and
  // clean depth of a naked body supports a weaker shape prior.
  BodyFitOptions options = FastOptions();
  options.clothing_aware = false;
  options.shape_prior_weight = 0.001;
  const CaseResult result = RunCase(sequence, options);
  ASSERT_EQ(result.fit.poses.betas.size(), kFitBetas);
  // Coefficients with their own effect are recovered one by one.
  for (int b : {4, 6}) {
    EXPECT_NEAR(result.fit.poses.betas[b], sequence.betas[b], 0.4) << b;
  }
  // Height overlaps leg, arm and torso length (a taller body is mostly longer
  // limbs and torso), so the test compares the resulting rest shape: the
  // fitted body must be much closer to the true one than the mean shape is.
  const Eigen::MatrixXd truth = ShapedVertices(Body(), sequence.betas);
  const auto mean_distance = [&](const Eigen::MatrixXd& vertices) {
    return (vertices - truth).rowwise().norm().mean();
  };
  const double fitted_error =
      mean_distance(ShapedVertices(Body(), result.fit.poses.betas));
  const double mean_shape_error =
      mean_distance(ShapedVertices(Body(), Eigen::VectorXd()));
  std::printf("rest-shape error: fitted %.1f mm, mean shape %.1f mm\n",
              1e3 * fitted_error,
              1e3 * mean_shape_error);
  EXPECT_LT(fitted_error, 0.4 * mean_shape_error);
  EXPECT_LT(result.errors.mpjpe, 0.015);
}

// A loose garment (skirt and hair from synth/clothed_subject.h) with sensor
// noise: the body is fitted inside the clothing.
TEST(BodyFitter, RecoversPoseUnderALooseGarment) {
  const CaseResult result =
      RunCase(SmallSequence("skirt", "kinect"), FastOptions());
  EXPECT_LT(result.errors.mpjpe, 0.035);
  EXPECT_LT(result.errors.translation_error, 0.03);
  // The fit error caps distances outside the body, so clothing does not make
  // the frames invalid.
  for (bool valid : result.fit.valid) EXPECT_TRUE(valid);
}

// A person seen from the back (the automatic start prefers facing the camera)
// with BODY_25 detections: the reprojected keypoints pin the joints (measured:
// MPJPE 6.4 mm with keypoints, 12.7 mm without, so the bound fails without).
TEST(BodyFitter, KeypointsTightenTheFitOfAPersonFacingAway) {
  SyntheticSequenceOptions sequence = SmallSequence("naked", "clean");
  for (PoseVector& pose : sequence.poses.poses) {
    const Eigen::AngleAxisd facing_away(
        Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY()) *
        Eigen::AngleAxisd(pose.head<3>().norm(), pose.head<3>().normalized()));
    pose.head<3>() = facing_away.angle() * facing_away.axis();
  }
  const std::string dir = MakeTestDir();
  WriteSyntheticSequence(Body(), sequence, dir);
  const PoseSequence truth = ReadPoseSequence(JoinPath(dir, "gt_poses.npz"));
  const BodyFitOptions options = FastOptions();
  std::vector<FrameObservation> frames =
      LoadSyntheticFrames(dir, sequence, options.max_points);
  // BODY_25 detections: the true body's keypoints, projected.
  const BodyFitModel model(Body());
  const std::array<Body25Source, kNumBody25Keypoints> sources =
      Body25Mapping(Body());
  const Eigen::Isometry3d cam_from_world = SyntheticCamFromWorld(sequence);
  const BetasVector zero = BetasVector::Zero();
  for (size_t f = 0; f < frames.size(); ++f) {
    BodyState state;
    ComputeBodyState(model,
                     truth.poses[f].data(),
                     truth.translations[f].data(),
                     zero.data(),
                     false,
                     &state);
    frames[f].has_keypoints = true;
    for (int k = 0; k < kNumBody25Keypoints; ++k) {
      const BodyPoint point = sources[k].vertex >= 0
                                  ? BodyPoint::Vertex(model, sources[k].vertex)
                                  : BodyPoint::JointMix(sources[k].joints);
      Eigen::Vector3d q;
      point.Evaluate(state, &q, nullptr);
      frames[f].keypoints.pixel[k] =
          sequence.camera.Project(cam_from_world * q);
      frames[f].keypoints.confidence[k] = 0.9;
    }
  }
  const BodyFitter fitter(Body(), sequence.camera, cam_from_world, options);
  const BodyFitResult fit = fitter.Fit(frames, nullptr, Eigen::VectorXd());
  const FitErrors errors =
      CompareFit(Body(), fit.poses, truth, Eigen::VectorXd());
  std::printf("with keypoints: mpjpe %.1f mm, pelvis rotation %.1f deg\n",
              1e3 * errors.mpjpe,
              errors.max_rotation_error[0] / kDegree);
  EXPECT_LT(errors.mpjpe, 0.010);
  EXPECT_LT(errors.max_rotation_error[0], 10 * kDegree);
}

// A frame that is not a person is reported invalid; its neighbours are not.
TEST(BodyFitter, MarksAFrameThatCannotBeFittedInvalid) {
  const SyntheticSequenceOptions sequence = SmallSequence("naked", "clean");
  const std::string dir = MakeTestDir();
  WriteSyntheticSequence(Body(), sequence, dir);
  BodyFitOptions options = FastOptions();
  std::vector<FrameObservation> frames =
      LoadSyntheticFrames(dir, sequence, options.max_points);
  // Frame 1: a flat wall of points where the person was.
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : frames[1].points) center += p;
  center /= frames[1].points.size();
  const Eigen::MatrixXd noise =
      RandomMatrix(2, static_cast<int>(frames[1].points.size()), 0.4, 3);
  for (size_t i = 0; i < frames[1].points.size(); ++i) {
    frames[1].points[i] = center + Eigen::Vector3d(noise(0, i), noise(1, i), 0);
  }
  const BodyFitter fitter(
      Body(), sequence.camera, SyntheticCamFromWorld(sequence), options);
  const BodyFitResult fit = fitter.Fit(frames, nullptr, Eigen::VectorXd());
  ASSERT_EQ(fit.valid.size(), 3u);
  EXPECT_TRUE(fit.valid[0]);
  EXPECT_FALSE(fit.valid[1])
      << "fit rms " << fit.fit_rms[1] << ", inliers " << fit.inlier_fraction[1];
  EXPECT_TRUE(fit.valid[2]);
  EXPECT_LT(fit.inlier_fraction[1], options.min_inlier_fraction);
  EXPECT_GT(fit.inlier_fraction[0], 0.9);
}

TEST(MakeFrameObservation, AFrameWithoutPointsIsAnInputError) {
  Image<uint8_t> mask(16, 16);
  mask.at(3, 3) = 255;
  const CameraIntrinsics camera{16, 16, 20, 20, 7.5, 7.5};
  const std::string message = InputErrorMessage([&] {
    MakeFrameObservation("depth/000007.png",
                         {},
                         {},
                         &mask,
                         camera,
                         Eigen::Isometry3d::Identity(),
                         100,
                         1);
  });
  EXPECT_NE(message.find("depth/000007.png: the frame has no valid depth"),
            std::string::npos)
      << message;
}

}  // namespace
}  // namespace pina
