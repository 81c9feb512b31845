#include "pina_ceres/init/body_fitter.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/init/init_test_util.h"
#include "pina_ceres/init/pose_library.h"
#include "pina_ceres/synth/synthetic_sequence.h"
#include "pina_ceres/util/math.h"
#include "tests/test_util.h"

namespace pina {
namespace {

using init_testing::CompareFit;
using init_testing::FitErrors;
using init_testing::LoadSyntheticFrames;
using init_testing::SmallSequence;

const BodyModel& Body() {
  static const BodyModel body = MakeDefaultBody();
  return body;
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

// One frame of an overhead squat (arms raised in a V) of a person the mean
// shape does not describe, from the automatic start: the natural pose at
// every yaw misses the arms, so the library's poses must be tried at the best
// yaws and placed for their own extent (a squat's pelvis is far below the
// cloud's centre). `frame` 0 stands, 6 is the deepest squat.
FitErrors FitOverheadSquatFrame(
    int frame,
    bool use_pose_library,
    double limb_robust_scale = BodyFitOptions().limb_robust_scale) {
  SyntheticSequenceOptions sequence = SmallSequence("naked", "kinect");
  const PoseSequence squat = MakeProceduralMotion("squat_arms_up", 12, 0);
  sequence.poses.poses = {squat.poses[frame]};
  sequence.poses.translations = {squat.translations[frame]};
  sequence.betas = BetasVector::Zero();
  sequence.betas[0] = 1.5;
  sequence.betas[1] = -1.5;
  sequence.betas[3] = 1.0;
  BodyFitOptions options = FastOptions();
  options.clothing_aware = false;
  options.use_pose_library = use_pose_library;
  options.limb_robust_scale = limb_robust_scale;
  return RunCase(sequence, options).errors;
}

// Measured: standing MPJPE 19.7 mm, wrists 21 / 15 mm; squat 37.9 mm, wrists
// 51 / 47 mm; without the library the standing frame keeps the arms down (MPJPE
// 260 mm). (Shoulder rotations are not compared: the twist of a raised arm
// about its own axis barely shows in depth.)
TEST(BodyFitter, FindsRaisedArmsAndASquatFromTheAutomaticStart) {
  for (const int frame : {0, 6}) {
    const FitErrors errors = FitOverheadSquatFrame(frame, true);
    EXPECT_LT(errors.mpjpe, 0.045) << "frame " << frame;
    for (const int wrist : {20, 21}) {
      EXPECT_LT(errors.mean_position_error[wrist], 0.1)
          << "frame " << frame << ", " << kJointNames[wrist];
    }
  }
  EXPECT_GT(FitOverheadSquatFrame(0, false, 0.0).mpjpe, 0.1);
}

// A tracked arm that lags far behind (the previous frame's arm, a raised arm
// still held 60 degrees lower): the arm's points, a thin part of the
// silhouette tens of centimetres from the body's arm, pull it up only with
// the limbs' long-range scale (BodyFitOptions::limb_robust_scale).
double LaggingArmWristError(double limb_robust_scale) {
  SyntheticSequenceOptions sequence = SmallSequence("naked", "kinect");
  const PoseSequence squat = MakeProceduralMotion("squat_arms_up", 12, 0);
  sequence.poses.poses = {squat.poses[0]};
  sequence.poses.translations = {squat.translations[0]};
  const std::string dir = MakeTestDir();
  WriteSyntheticSequence(Body(), sequence, dir);
  BodyFitOptions options = FastOptions();
  options.clothing_aware = false;
  options.limb_robust_scale = limb_robust_scale;
  const std::vector<FrameObservation> frames =
      LoadSyntheticFrames(dir, sequence, options.max_points);
  FramePose start;
  start.pose = squat.poses[0];
  start.translation = squat.translations[0];
  const Eigen::Vector3d shoulder = start.pose.segment<3>(3 * kLeftShoulder);
  const Eigen::Matrix3d lowered =
      Eigen::AngleAxisd(60 * kDegree, Eigen::Vector3d::UnitZ()) *
      Eigen::AngleAxisd(shoulder.norm(), shoulder.normalized())
          .toRotationMatrix();
  const Eigen::AngleAxisd axis_angle(lowered);
  start.pose.segment<3>(3 * kLeftShoulder) =
      axis_angle.angle() * axis_angle.axis();
  const BodyFitter fitter(
      Body(), sequence.camera, SyntheticCamFromWorld(sequence), options);
  const BodyFitResult fit = fitter.Fit(frames, &start, Eigen::VectorXd());
  const FitErrors errors =
      CompareFit(Body(),
                 fit.poses,
                 ReadPoseSequence(JoinPath(dir, "gt_poses.npz")),
                 Eigen::VectorXd());
  return errors.mean_position_error[20];  // Left wrist.
}

TEST(BodyFitter, LimbPointsPullALaggingArmFromFarAway) {
  const double with_limbs = LaggingArmWristError(0.05);
  const double without = LaggingArmWristError(0.0);
  std::printf(
      "lagging arm: left wrist %.1f mm with the limbs' scale, %.1f mm "
      "without\n",
      1e3 * with_limbs,
      1e3 * without);
  EXPECT_LT(with_limbs, 0.05);
  EXPECT_GT(without, 2 * with_limbs);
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

// A frame that is not a person (a segmentation that picked a box: its
// points and its mask are a 40 cm square) is reported invalid; its
// neighbours are not. (A flat surface filling the person's whole mask is not
// caught: a body behind a board explains it, as it would a long coat.)
TEST(BodyFitter, MarksAFrameThatCannotBeFittedInvalid) {
  const SyntheticSequenceOptions sequence = SmallSequence("naked", "clean");
  const std::string dir = MakeTestDir();
  WriteSyntheticSequence(Body(), sequence, dir);
  BodyFitOptions options = FastOptions();
  std::vector<FrameObservation> frames =
      LoadSyntheticFrames(dir, sequence, options.max_points);
  const Eigen::Isometry3d cam_from_world = SyntheticCamFromWorld(sequence);
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : frames[1].points) center += p;
  center /= frames[1].points.size();
  const Eigen::MatrixXd noise =
      RandomMatrix(2, static_cast<int>(frames[1].points.size()), 0.2, 3);
  Image<uint8_t> mask(sequence.camera.width, sequence.camera.height);
  for (size_t i = 0; i < frames[1].points.size(); ++i) {
    frames[1].points[i] = center + Eigen::Vector3d(noise(0, i), noise(1, i), 0);
    const Eigen::Vector2d pixel =
        sequence.camera.Project(cam_from_world * frames[1].points[i]);
    for (int dy = -2; dy <= 2; ++dy) {
      for (int dx = -2; dx <= 2; ++dx) {
        const int x = static_cast<int>(std::round(pixel.x())) + dx;
        const int y = static_cast<int>(std::round(pixel.y())) + dy;
        if (x >= 0 && y >= 0 && x < mask.width && y < mask.height) {
          mask.at(x, y) = 255;
        }
      }
    }
  }
  frames[1].mask_distance = std::make_shared<MaskDistanceMap>(mask);
  const BodyFitter fitter(Body(), sequence.camera, cam_from_world, options);
  const BodyFitResult fit = fitter.Fit(frames, nullptr, Eigen::VectorXd());
  ASSERT_EQ(fit.valid.size(), 3u);
  EXPECT_TRUE(fit.valid[0]);
  const BodyEvidence& box = fit.evidence[1];
  EXPECT_FALSE(fit.valid[1])
      << "fit rms " << fit.fit_rms[1] << ", explained "
      << box.explained_fraction() << ", in front " << box.in_front_fraction()
      << ", points near " << fit.near_fraction[1];
  EXPECT_TRUE(fit.valid[2]);
  EXPECT_GT(box.in_front_fraction(), options.max_in_front_fraction);
  EXPECT_GT(fit.evidence[0].explained_fraction(), 0.6);
  EXPECT_LT(fit.evidence[0].in_front_fraction(), 0.05);
  EXPECT_GT(fit.near_fraction[0], 0.9);
}

// Occluded-joint hold (BodyFitOptions::occluded_hold_weight) at the fitter
// level: one clean frame of the default body standing side-on to the camera
// (yaw +90 degrees, so its left side faces away) with the left arm hanging
// closer to the body than NaturalPose()'s, where the torso hides it from the
// camera. The pose prior pulls that arm towards NaturalPose() and no data
// term sees it, so without the hold it drifts.
constexpr int kHiddenArm[] = {16, 18, 20, 22};  // Left shoulder .. hand.
// Joints the side view shows plainly: spine, neck, head and the near (right)
// arm and leg.
constexpr int kVisibleJoints[] = {3, 6, 9, 12, 15, 2, 5, 17, 19, 21};

PoseVector SideOnPose(double yaw_degrees) {
  PoseVector pose = NaturalPose();
  pose.head<3>() = Eigen::Vector3d(0, yaw_degrees * kDegree, 0);
  pose[3 * 16 + 2] = -80 * kDegree;  // Left arm 20 degrees below natural.
  return pose;
}

struct SideOnFrame {
  SyntheticSequenceOptions sequence;
  FrameObservation frame;
  FramePose truth;
};

SideOnFrame MakeSideOnFrame(const BodyFitOptions& options) {
  SideOnFrame result;
  result.sequence = SmallSequence("naked", "clean");
  result.truth.pose = SideOnPose(90);
  result.sequence.poses.poses = {result.truth.pose};
  result.sequence.poses.translations = {result.truth.translation};
  const std::string dir = MakeTestDir();
  WriteSyntheticSequence(Body(), result.sequence, dir);
  result.frame =
      LoadSyntheticFrames(dir, result.sequence, options.max_points).at(0);
  return result;
}

// The angle (radians) between joint j's local rotations in two poses.
double JointAngle(const PoseVector& a, const PoseVector& b, int j) {
  const auto rotation = [](const PoseVector& pose, int j) {
    const Eigen::Vector3d v = pose.segment<3>(3 * j);
    return v.norm() < 1e-12
               ? Eigen::Matrix3d::Identity()
               : Eigen::AngleAxisd(v.norm(), v.normalized()).toRotationMatrix();
  };
  return init_testing::RotationAngle(rotation(a, j), rotation(b, j));
}

TEST(BodyFitter, HoldsTheJointsOfAnArmHiddenBehindTheTorso) {
  BodyFitOptions options = FastOptions();
  options.num_threads = 1;
  const SideOnFrame side_on = MakeSideOnFrame(options);
  const BodyFitter fitter(Body(),
                          side_on.sequence.camera,
                          SyntheticCamFromWorld(side_on.sequence),
                          options);
  const BetasVector betas = BetasVector::Zero();
  const std::array<double, kNumJoints> hidden =
      fitter.OccludedHoldWeights(side_on.frame, side_on.truth, betas);
  // The same body facing the camera: nothing of the arm is hidden.
  FramePose facing = side_on.truth;
  facing.pose = SideOnPose(0);
  const std::array<double, kNumJoints> shown =
      fitter.OccludedHoldWeights(side_on.frame, facing, betas);
  for (int j = 0; j < kNumJoints; ++j) {
    if (hidden[j] > 0 || shown[j] > 0) {
      std::printf("  %-15s hold side-on %.4f, facing %.4f\n",
                  kJointNames[j],
                  hidden[j],
                  shown[j]);
    }
  }
  // Measured: the full weight (nothing of the arm visible) for the left
  // collar, shoulder, elbow, wrist and hand, 0.014 for the left hip (the far
  // leg is partly behind the near one), 0 elsewhere and when facing.
  for (int j : kHiddenArm) {
    EXPECT_GT(hidden[j], 0.5 * options.occluded_hold_weight) << kJointNames[j];
    EXPECT_EQ(shown[j], 0.0) << kJointNames[j];
  }
  for (int j : kVisibleJoints) {
    EXPECT_EQ(hidden[j], 0.0) << kJointNames[j];
  }
}

TEST(BodyFitter, HeldArmStaysAtTheReferenceAndDriftsWithoutTheHold) {
  BodyFitOptions options = FastOptions();
  options.num_threads = 1;
  const SideOnFrame side_on = MakeSideOnFrame(options);
  // The reference (the frame's start): the truth with the visible body a
  // little off, so the fit has something to do.
  FramePose reference = side_on.truth;
  reference.translation += Eigen::Vector3d(0.02, -0.01, 0.02);
  reference.pose[3 * 6 + 0] += 6 * kDegree;   // Spine2 bent forward.
  reference.pose[3 * 17 + 2] += 8 * kDegree;  // Right (near) arm.
  const auto fit =
      [&](double hold_weight, double* hidden_drift, double* visible_error) {
        BodyFitOptions fit_options = options;
        fit_options.occluded_hold_weight = hold_weight;
        const BodyFitter fitter(Body(),
                                side_on.sequence.camera,
                                SyntheticCamFromWorld(side_on.sequence),
                                fit_options);
        FramePose pose = reference;
        BetasVector betas = BetasVector::Zero();
        fitter.FitFrame(side_on.frame,
                        {},
                        options.outer_iterations,
                        options.inner_iterations,
                        1,
                        false,
                        1,
                        &pose,
                        &betas);
        *hidden_drift = 0;
        for (int j : kHiddenArm) {
          *hidden_drift =
              std::max(*hidden_drift, JointAngle(pose.pose, reference.pose, j));
        }
        *visible_error = 0;
        for (int j : kVisibleJoints) {
          *visible_error = std::max(
              *visible_error, JointAngle(pose.pose, side_on.truth.pose, j));
        }
        std::printf(
            "hold %.3f: hidden arm drift %.2f deg, visible joints %.2f "
            "deg from the truth, translation error %.1f mm\n",
            hold_weight,
            *hidden_drift / kDegree,
            *visible_error / kDegree,
            1e3 * (pose.translation - side_on.truth.translation).norm());
      };
  double held_drift = 0, held_visible = 0, free_drift = 0, free_visible = 0;
  fit(options.occluded_hold_weight, &held_drift, &held_visible);
  fit(0.0, &free_drift, &free_visible);
  // Measured: the held arm moves 0.2 degrees; without the hold the prior
  // takes the shoulder all the way to NaturalPose() (20 degrees). The visible
  // joints, started 6-8 degrees off, are fitted to about 1.2 degrees either
  // way.
  EXPECT_LT(held_drift, 2 * kDegree);
  EXPECT_GT(free_drift, 10 * kDegree);
  EXPECT_GT(free_drift - held_drift, 8 * kDegree);
  EXPECT_LT(held_visible, 3 * kDegree);
  EXPECT_LT(free_visible, 3 * kDegree);
}

// The upright pull of unseen legs. A close camera (1 m, at chest height,
// 640 x 576) frames the upper body of a person the mean shape does not
// describe: the legs are out of view (their hold weights are full) and a fit
// from the root pitched forward by 10 degrees ends upright with the pull. A
// single frame's torso already holds the tilt (0.8 degrees without the pull,
// 0.5 with it): the free tilt the pull removes builds up over a sequence
// whose shape is fitted to half a body (BENCHMARKS.md, issue 10, stop 13). With
// the legs in view the pull is not added at all: the fit is the same bit for
// bit.
TEST(BodyFitter, UnseenLegsKeepThePelvisUprightAndSeenLegsAreUntouched) {
  BodyFitOptions options = FastOptions();
  options.num_threads = 1;
  options.unseen_legs_upright_weight = 0.02;  // Off by default.
  const auto fit = [&](const SyntheticSequenceOptions& sequence,
                       const FramePose& start,
                       double weight,
                       std::array<double, kNumJoints>* hold) {
    const std::string dir = MakeTestDir();
    WriteSyntheticSequence(Body(), sequence, dir);
    const FrameObservation frame =
        LoadSyntheticFrames(dir, sequence, options.max_points).at(0);
    BodyFitOptions fit_options = options;
    fit_options.unseen_legs_upright_weight = weight;
    const BodyFitter fitter(
        Body(), sequence.camera, SyntheticCamFromWorld(sequence), fit_options);
    *hold = fitter.OccludedHoldWeights(frame, start, BetasVector::Zero());
    FramePose pose = start;
    BetasVector betas = BetasVector::Zero();
    fitter.FitFrame(frame,
                    {},
                    options.outer_iterations,
                    options.inner_iterations,
                    1,
                    false,
                    1,
                    &pose,
                    &betas);
    return pose;
  };
  FramePose truth;
  truth.pose = NaturalPose();
  FramePose tilted = truth;
  tilted.pose.head<3>() = Eigen::Vector3d(10 * kDegree, 0, 0);

  SyntheticSequenceOptions close = SmallSequence("naked", "clean");
  close.camera = CameraIntrinsics{640, 576, 504.0, 504.0, 319.5, 287.5};
  close.camera_distance = 1.0;
  close.camera_height = 0.3;
  close.betas = Eigen::VectorXd::Zero(10);
  close.betas.head<4>() << 2.0, -1.5, 1.5, -2.0;
  close.poses.poses = {truth.pose};
  close.poses.translations = {truth.translation};
  std::array<double, kNumJoints> hold;
  const FramePose upright =
      fit(close, tilted, options.unseen_legs_upright_weight, &hold);
  EXPECT_GT(std::min(hold[1], hold[2]), 0.5 * options.occluded_hold_weight)
      << "the legs should be out of view";
  const FramePose free = fit(close, tilted, 0.0, &hold);
  const double tilt = JointAngle(upright.pose, truth.pose, 0);
  const double free_tilt = JointAngle(free.pose, truth.pose, 0);
  std::printf(
      "close camera: root %.2f deg from the truth, %.2f without the "
      "pull\n",
      tilt / kDegree,
      free_tilt / kDegree);
  // Measured: 0.46 and 0.78 degrees.
  EXPECT_LT(tilt, 1 * kDegree);
  EXPECT_LT(tilt, 0.75 * free_tilt);

  SyntheticSequenceOptions whole = SmallSequence("naked", "clean");
  whole.poses.poses = {truth.pose};
  whole.poses.translations = {truth.translation};
  const FramePose with_pull =
      fit(whole, tilted, options.unseen_legs_upright_weight, &hold);
  EXPECT_EQ(std::min(hold[1], hold[2]), 0.0) << "the legs should be in view";
  const FramePose without_pull = fit(whole, tilted, 0.0, &hold);
  EXPECT_EQ(with_pull.pose, without_pull.pose);
  EXPECT_EQ(with_pull.translation, without_pull.translation);
}

// A recovery that turns the body is weighed over the next frames against the
// best fit keeping the orientation (BodyFitOptions::recovery_front_back_frames)
// and must not hide a real turn: five frames, arms forward, the first two
// facing the camera and the last three facing away (frames lost in between).
// Frame 2's tracking is poor, its recovery turns the body, the next frames
// confirm it, and every frame ends facing its true way (measured: 8.1 mm
// turned against 16.7 keeping the orientation; roots 12-40 degrees off, the
// joint pass's temporal smoothness pulling frames 1 and 2 towards each other
// across the jump, so the bound is 60 degrees, a third of a flip).
TEST(BodyFitter, ATurnTheNextFramesConfirmIsKept) {
  BodyFitOptions options = FastOptions();
  options.use_pose_library = false;  // The yaws suffice; keeps it fast.
  PoseVector arms_forward = NaturalPose();
  for (const LibraryPose& library : PoseLibrary()) {
    if (library.name == "arms_forward") arms_forward = library.pose;
  }
  SyntheticSequenceOptions sequence = SmallSequence("naked", "clean");
  sequence.poses.poses.assign(5, arms_forward);
  sequence.poses.translations.assign(5, Eigen::Vector3d::Zero());
  for (int f = 2; f < 5; ++f) {
    sequence.poses.poses[f].head<3>() = Eigen::Vector3d(0, M_PI, 0);
  }
  const std::string dir = MakeTestDir();
  WriteSyntheticSequence(Body(), sequence, dir);
  const std::vector<FrameObservation> frames =
      LoadSyntheticFrames(dir, sequence, options.max_points);
  FramePose first;
  first.pose = arms_forward;
  const BodyFitter fitter(
      Body(), sequence.camera, SyntheticCamFromWorld(sequence), options);
  const BodyFitResult fit = fitter.Fit(frames, &first, Eigen::VectorXd());
  ASSERT_EQ(fit.turn_decisions.size(), 1u);
  const BodyFitResult::TurnDecision& decision = fit.turn_decisions[0];
  std::printf("frame %d: %.2f mm turned, %.2f mm keeping the orientation\n",
              decision.frame,
              1e3 * decision.turned_score,
              1e3 * decision.kept_score);
  EXPECT_EQ(decision.frame, 2);
  EXPECT_TRUE(decision.turned);
  EXPECT_LT(decision.turned_score, decision.kept_score);
  for (int f = 0; f < 5; ++f) {
    const double error =
        JointAngle(fit.poses.poses[f], sequence.poses.poses[f], 0);
    std::printf("frame %d: root %.1f deg from the truth\n", f, error / kDegree);
    EXPECT_LT(error, 60 * kDegree) << "frame " << f;
  }
}

// The joint pass's safeguard (RepairFrames): a frame that was valid and that
// the pass left invalid (here frame 2 turned half a turn away) is fitted again
// from its pose before the pass and recovers; frames still valid, and a frame
// that was invalid before, are left as they are.
TEST(BodyFitter, RepairFramesRefitsAFrameTheJointPassBrokeFromItsPoseBefore) {
  const BodyFitOptions options = FastOptions();
  const SyntheticSequenceOptions sequence = SmallSequence("naked", "clean");
  const std::string dir = MakeTestDir();
  WriteSyntheticSequence(Body(), sequence, dir);
  // Frames 0, 2 and 3 are the sequence's; frame 1 has nothing to fit, so
  // that the usable index u and the frame index differ.
  std::vector<FrameObservation> frames =
      LoadSyntheticFrames(dir, sequence, options.max_points);
  frames.insert(frames.begin() + 1,
                UnusableFrameObservation("empty", "no points"));
  const std::vector<int> usable = {0, 2, 3};
  const std::vector<int> truth_of = {0, -1, 1, 2};  // Frame -> sequence pose.
  const BodyFitter fitter(
      Body(), sequence.camera, SyntheticCamFromWorld(sequence), options);
  const BetasVector betas = BetasVector::Zero();
  const int num_frames = static_cast<int>(frames.size());
  std::vector<FramePose> before(num_frames);
  for (int f = 0; f < num_frames; ++f) {
    const int t = std::max(0, truth_of[f]);
    before[f].pose = sequence.poses.poses[t];
    before[f].translation = sequence.poses.translations[t];
  }
  // Frame 3 before the pass: 12 degrees off about the vertical, the elbows
  // bent by 20 more, so that its repair has to fit, not just copy.
  const Eigen::Vector3d root = before[3].pose.head<3>();
  const Eigen::AngleAxisd turned(
      Eigen::AngleAxisd(12 * kDegree, Eigen::Vector3d::UnitY()) *
      Eigen::AngleAxisd(
          root.norm(),
          root.norm() > 0 ? root.normalized() : Eigen::Vector3d::UnitY()));
  before[3].pose.head<3>() = turned.angle() * turned.axis();
  before[3].pose[3 * kLeftElbow + 1] += 20 * kDegree;
  before[3].pose[3 * kRightElbow + 1] -= 20 * kDegree;
  std::vector<FramePose> after = before;
  after[3].pose = sequence.poses.poses[2];
  after[3].pose.head<3>() = Eigen::Vector3d(0, M_PI, 0);
  std::vector<FrameAssessment> assessed(num_frames);
  for (int f : usable) assessed[f] = fitter.Assess(frames[f], after[f], betas);
  ASSERT_TRUE(assessed[0].valid);
  ASSERT_TRUE(assessed[2].valid);
  ASSERT_FALSE(assessed[3].valid);

  // Frame 3 was invalid before the pass too: nothing to repair.
  std::vector<FramePose> untouched = after;
  std::vector<FrameAssessment> untouched_assessed = assessed;
  EXPECT_EQ(fitter.RepairFrames(frames,
                                usable,
                                before,
                                {true, false, true, false},
                                betas,
                                1,
                                &untouched,
                                &untouched_assessed),
            0);
  EXPECT_FALSE(untouched_assessed[3].valid);

  const double broken_score = assessed[3].score;
  const std::vector<FramePose> broken = after;
  const std::vector<FrameAssessment> broken_assessed = assessed;
  EXPECT_EQ(fitter.RepairFrames(frames,
                                usable,
                                before,
                                {true, false, true, true},
                                betas,
                                1,
                                &after,
                                &assessed),
            1);
  const double start_error =
      JointAngle(before[3].pose, sequence.poses.poses[2], 0);
  const double repaired_error =
      JointAngle(after[3].pose, sequence.poses.poses[2], 0);
  std::printf(
      "frame 3: score %.2f mm broken, %.2f mm repaired; root %.1f deg off "
      "at the start, %.1f deg after the repair\n",
      1e3 * broken_score,
      1e3 * assessed[3].score,
      start_error / kDegree,
      repaired_error / kDegree);
  EXPECT_TRUE(assessed[3].valid);
  EXPECT_LT(assessed[3].score, broken_score);
  EXPECT_LT(repaired_error, 0.5 * start_error);
  for (int f : {0, 2}) {
    EXPECT_EQ(after[f].pose, before[f].pose) << "frame " << f;
  }

  // Validity first: a valid repair replaces the broken frame even when the
  // broken frame scores better (its assessment here claims 0 mm), and an
  // invalid one does not (the start half a turn away and 1.5 m to the side,
  // from which the short refit cannot come back).
  std::vector<FrameAssessment> low_score = broken_assessed;
  low_score[3].score = 0;
  std::vector<FramePose> poses = broken;
  EXPECT_EQ(fitter.RepairFrames(frames,
                                usable,
                                before,
                                {true, false, true, true},
                                betas,
                                1,
                                &poses,
                                &low_score),
            1);
  EXPECT_TRUE(low_score[3].valid);
  EXPECT_GT(low_score[3].score, 0);
  std::vector<FramePose> hopeless = before;
  hopeless[3] = broken[3];
  hopeless[3].translation += Eigen::Vector3d(1.5, 0, 0);
  low_score = broken_assessed;
  low_score[3].score = 0;
  poses = broken;
  EXPECT_EQ(fitter.RepairFrames(frames,
                                usable,
                                hopeless,
                                {true, false, true, true},
                                betas,
                                1,
                                &poses,
                                &low_score),
            0);
  EXPECT_FALSE(low_score[3].valid);
  EXPECT_EQ(poses[3].pose, broken[3].pose);
}

// A body that has sunk into a wide dress (legs folded under it, so that every
// observed point outside it passes for clothing) leaves the mask's rows above
// and below it uncovered: the frame is invalid, while the true body under the
// dress spans the mask from head to foot
// (measured: 99 % of the rows for the truth, 74 % for the body squatting
// 45 cm lower).
TEST(BodyFitter, ABodySunkIntoADressLeavesTheMasksRowsUncoveredAndIsInvalid) {
  BodyFitOptions options = FastOptions();
  options.clothing_aware = true;
  SyntheticSequenceOptions sequence = SmallSequence("dress", "kinect");
  sequence.poses.poses.resize(1);
  sequence.poses.translations.resize(1);
  const std::string dir = MakeTestDir();
  WriteSyntheticSequence(Body(), sequence, dir);
  const FrameObservation frame =
      LoadSyntheticFrames(dir, sequence, options.max_points).at(0);
  const BodyFitter fitter(
      Body(), sequence.camera, SyntheticCamFromWorld(sequence), options);
  FramePose truth;
  truth.pose = sequence.poses.poses[0];
  truth.translation = sequence.poses.translations[0];
  FramePose sunk = truth;
  PoseVector squat = NaturalPose();
  for (const LibraryPose& library : PoseLibrary()) {
    if (library.name == "squat") squat = library.pose;
  }
  sunk.pose.tail<kNumBodyPoseParameters>() =
      squat.tail<kNumBodyPoseParameters>();
  sunk.translation.y() -= 0.45;
  const FrameAssessment true_fit =
      fitter.Assess(frame, truth, BetasVector::Zero());
  const FrameAssessment sunk_fit =
      fitter.Assess(frame, sunk, BetasVector::Zero());
  std::printf("rows covered: %.0f %% by the truth, %.0f %% by the sunk body\n",
              100 * true_fit.row_coverage,
              100 * sunk_fit.row_coverage);
  EXPECT_GT(true_fit.row_coverage, 0.95);
  EXPECT_TRUE(true_fit.valid);
  EXPECT_LT(sunk_fit.row_coverage, options.min_row_coverage);
  EXPECT_FALSE(sunk_fit.valid);
}

}  // namespace
}  // namespace pina
