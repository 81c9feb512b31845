// Shared by the init module's tests and bench/init_bench.cc: synthetic
// sequences rendered from a known body, loaded as observations, and the error
// measures of a fit against the truth (header only; not part of the library's
// API).
#ifndef PINA_CERES_INIT_INIT_TEST_UTIL_H_
#define PINA_CERES_INIT_INIT_TEST_UTIL_H_

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/data/rgbd_frame.h"
#include "pina_ceres/init/body_fitter.h"
#include "pina_ceres/io/image_io.h"
#include "pina_ceres/synth/synthetic_sequence.h"
#include "pina_ceres/util/file.h"

namespace pina {
namespace init_testing {

// 320 x 288 (the Kinect NFOV binned 2x2), three frames of
// a 20-frame walk cycle turning by `turn_degrees` over the 20 frames, every
// `stride`-th frame.
inline SyntheticSequenceOptions SmallSequence(const std::string& subject,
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
  options.subject = ClothedSubjectPreset(subject);
  options.noise = SensorNoisePreset(noise);
  options.write_gt_meshes = false;
  return options;
}

// The depth frames of a sequence written by WriteSyntheticSequence, as
// observations in its world frame.
inline std::vector<FrameObservation> LoadSyntheticFrames(
    const std::string& dir,
    const SyntheticSequenceOptions& options,
    int max_points) {
  DepthConversion conversion;
  conversion.depth_scale = options.noise.depth_scale;
  conversion.min_depth = 0.3;
  conversion.max_depth = 6.0;
  const Eigen::Isometry3d cam_from_world = SyntheticCamFromWorld(options);
  std::vector<FrameObservation> frames;
  const std::vector<std::string> depth_files =
      ListFiles(JoinPath(dir, "depth"), ".png");
  for (size_t f = 0; f < depth_files.size(); ++f) {
    const std::string depth_path = depth_files[f];
    const std::string mask_path = JoinPath(
        JoinPath(dir, "mask"), depth_path.substr(depth_path.rfind('/') + 1));
    Image<uint8_t> mask;
    const BackProjectedDepth depth = LoadRgbdPoints(
        depth_path, mask_path, options.camera, conversion, &mask);
    frames.push_back(MakeFrameObservation(depth_path,
                                          depth.points,
                                          depth.pixels,
                                          &mask,
                                          options.camera,
                                          cam_from_world,
                                          max_points,
                                          f + 1));
  }
  return frames;
}

struct FitErrors {
  double mpjpe = 0;              // Metres, mean over joints and frames.
  double vertex_error = 0;       // Metres, mean vertex-to-vertex distance.
  double translation_error = 0;  // Metres, mean root translation error
                                 // (pelvis position).
  // Per joint (SMPL order): mean and max over frames of the angle (radians)
  // between the fitted and true GLOBAL rotations of the joint's bone.
  std::vector<double> mean_rotation_error;
  std::vector<double> max_rotation_error;
  // Per joint: mean position error (metres) over the scored frames.
  std::vector<double> mean_position_error;
};

inline double RotationAngle(const Eigen::Matrix3d& a,
                            const Eigen::Matrix3d& b) {
  const Eigen::AngleAxisd difference(a.transpose() * b);
  return std::abs(difference.angle());
}

// What CompareFit scores beyond the default (every joint of every frame, the
// truth posed with the fitted body model).
struct CompareScope {
  // The true body when it is not the fitted model (e.g. other proportions);
  // vertex errors need both to share the mesh topology (else 0).
  const BodyModel* truth_body = nullptr;
  // Per frame, the joints to score (e.g. those in view); null: all.
  const std::vector<std::array<bool, kNumJoints>>* joints = nullptr;
  // The frames to score; null: all.
  const std::vector<bool>* frames = nullptr;
};

// Errors of `fitted` (posed with `body` and its betas) against `truth` (with
// truth_betas).
inline FitErrors CompareFit(const BodyModel& body,
                            const PoseSequence& fitted,
                            const PoseSequence& truth,
                            const Eigen::VectorXd& truth_betas,
                            const CompareScope& scope = CompareScope()) {
  const BodyFitModel model(body);
  const BodyFitModel true_model(scope.truth_body != nullptr ? *scope.truth_body
                                                            : body);
  const bool same_mesh = true_model.num_vertices() == model.num_vertices();
  BetasVector fit_betas = BetasVector::Zero();
  BetasVector true_betas = BetasVector::Zero();
  for (int b = 0; b < std::min<int>(kFitBetas, fitted.betas.size()); ++b)
    fit_betas[b] = fitted.betas[b];
  for (int b = 0; b < std::min<int>(kFitBetas, truth_betas.size()); ++b)
    true_betas[b] = truth_betas[b];
  FitErrors errors;
  errors.mean_rotation_error.assign(kNumJoints, 0.0);
  errors.max_rotation_error.assign(kNumJoints, 0.0);
  errors.mean_position_error.assign(kNumJoints, 0.0);
  std::vector<int> joint_counts(kNumJoints, 0);
  int num_joints = 0, num_frames = 0;
  for (int f = 0; f < truth.num_frames(); ++f) {
    if (scope.frames != nullptr && !(*scope.frames)[f]) continue;
    ++num_frames;
    BodyState fit_state, true_state;
    ComputeBodyState(model,
                     fitted.poses[f].data(),
                     fitted.translations[f].data(),
                     fit_betas.data(),
                     false,
                     &fit_state);
    ComputeBodyState(true_model,
                     truth.poses[f].data(),
                     truth.translations[f].data(),
                     true_betas.data(),
                     false,
                     &true_state);
    for (int j = 0; j < kNumJoints; ++j) {
      if (scope.joints != nullptr && !(*scope.joints)[f][j]) continue;
      const double position_error =
          (fit_state.joint[j] - true_state.joint[j]).norm();
      errors.mpjpe += position_error;
      errors.mean_position_error[j] += position_error;
      ++num_joints;
      ++joint_counts[j];
      const double angle =
          RotationAngle(fit_state.rotation[j], true_state.rotation[j]);
      errors.mean_rotation_error[j] += angle;
      errors.max_rotation_error[j] =
          std::max(errors.max_rotation_error[j], angle);
    }
    errors.translation_error +=
        (fit_state.joint[0] - true_state.joint[0]).norm();
    if (same_mesh) {
      const std::vector<Eigen::Vector3d> a = PosedVertices(model, fit_state);
      const std::vector<Eigen::Vector3d> b =
          PosedVertices(true_model, true_state);
      double sum = 0;
      for (size_t v = 0; v < a.size(); ++v) sum += (a[v] - b[v]).norm();
      errors.vertex_error += sum / a.size();
    }
  }
  for (int j = 0; j < kNumJoints; ++j) {
    errors.mean_rotation_error[j] /= std::max(1, joint_counts[j]);
    errors.mean_position_error[j] /= std::max(1, joint_counts[j]);
  }
  errors.mpjpe /= std::max(1, num_joints);
  errors.translation_error /= std::max(1, num_frames);
  errors.vertex_error /= std::max(1, num_frames);
  return errors;
}

}  // namespace init_testing
}  // namespace pina

#endif  // PINA_CERES_INIT_INIT_TEST_UTIL_H_
