// Pose initialisation accuracy and speed on synthetic sequences
// (pina_ceres/init): renders a walk of the default body with
// WriteSyntheticSequence (640 x 576 by default), fits it from the automatic
// start with BodyFitter, and prints the mean per-joint position error (MPJPE)
// and the mean vertex-to-vertex error of the fitted body against the true
// body, and the time per frame after the first (the first includes the yaw
// search).
//
//   init_bench [--scenarios=naked:clean,naked:kinect,skirt:kinect]
//              [--num_frames=10] [--width=640] [--threads=2]
#include <gflags/gflags.h>
#include <glog/logging.h>

#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/init/body_fitter.h"
#include "pina_ceres/init/init_test_util.h"
#include "pina_ceres/synth/synthetic_sequence.h"
#include "pina_ceres/util/file.h"
#include "pina_ceres/util/parallel.h"

DEFINE_string(scenarios,
              "naked:clean,naked:kinect,skirt:kinect",
              "Comma-separated subject:noise pairs (ClothedSubjectNames, "
              "SensorNoiseNames).");
DEFINE_string(motion, "walk", "Procedural motion.");
DEFINE_int32(num_frames, 10, "Frames per sequence.");
DEFINE_double(turn_degrees,
              45,
              "Rotation about the vertical over the sequence.");
DEFINE_int32(width, 640, "Image width (height = 0.9 width, Kinect NFOV).");
DEFINE_int32(threads, 2, "Threads.");
DEFINE_string(work_dir, "/tmp/pina_init_bench", "Scratch folder.");
DEFINE_bool(verbose, false, "Per-frame progress.");
DEFINE_double(shape_prior_weight,
              pina::BodyFitOptions().shape_prior_weight,
              "BodyFitOptions::shape_prior_weight.");
DEFINE_double(outside_weight,
              pina::BodyFitOptions().outside_weight,
              "BodyFitOptions::outside_weight.");
DEFINE_double(b2o_weight,
              pina::BodyFitOptions().body_to_observation_weight,
              "BodyFitOptions::body_to_observation_weight.");
DEFINE_double(silhouette_weight,
              pina::BodyFitOptions().silhouette_weight,
              "BodyFitOptions::silhouette_weight.");
DEFINE_double(clothing_margin,
              pina::BodyFitOptions().clothing_margin,
              "BodyFitOptions::clothing_margin.");
DEFINE_double(outside_robust_scale,
              pina::BodyFitOptions().outside_robust_scale,
              "BodyFitOptions::outside_robust_scale.");
DEFINE_double(natural_pose_weight,
              pina::BodyFitOptions().pose_prior.natural,
              "BodyFitOptions::pose_prior.natural.");
DEFINE_double(temporal_rotation_weight,
              pina::BodyFitOptions().temporal_rotation_weight,
              "BodyFitOptions::temporal_rotation_weight.");
DEFINE_double(occluded_hold_weight,
              pina::BodyFitOptions().occluded_hold_weight,
              "BodyFitOptions::occluded_hold_weight (0: off).");
DEFINE_double(occluded_visible_fraction,
              pina::BodyFitOptions().occluded_visible_fraction,
              "BodyFitOptions::occluded_visible_fraction.");
DEFINE_bool(start_from_truth,
            false,
            "Start frame 0 from the true pose (diagnostics).");
DEFINE_string(betas, "", "Comma-separated true shape of the subject.");

namespace pina {
namespace {

int Run() {
  SetNumThreads(FLAGS_threads);
  const BodyModel body = MakeDefaultBody();
  std::stringstream list(FLAGS_scenarios);
  std::string scenario;
  std::printf("%-16s %6s %9s %9s %9s %9s %11s %11s\n",
              "scenario",
              "frames",
              "MPJPE_mm",
              "V2V_mm",
              "trans_mm",
              "valid",
              "first_s",
              "per_frame_s");
  while (std::getline(list, scenario, ',')) {
    const size_t colon = scenario.find(':');
    CHECK_NE(colon, std::string::npos) << "expected subject:noise";
    SyntheticSequenceOptions options;
    options.motion = FLAGS_motion;
    options.num_frames = FLAGS_num_frames;
    options.turn_degrees = FLAGS_turn_degrees;
    const double scale = FLAGS_width / 640.0;
    options.camera = CameraIntrinsics{FLAGS_width,
                                      static_cast<int>(std::round(576 * scale)),
                                      504.0 * scale,
                                      504.0 * scale,
                                      (640 * scale - 1) / 2,
                                      (576 * scale - 1) / 2};
    options.subject = ClothedSubjectPreset(scenario.substr(0, colon));
    options.noise = SensorNoisePreset(scenario.substr(colon + 1));
    options.write_gt_meshes = false;
    if (!FLAGS_betas.empty()) {
      std::vector<double> betas;
      std::stringstream values(FLAGS_betas);
      std::string value;
      while (std::getline(values, value, ','))
        betas.push_back(std::stod(value));
      options.betas = Eigen::Map<Eigen::VectorXd>(betas.data(), betas.size());
    }
    const std::string dir = JoinPath(
        FLAGS_work_dir, options.subject.preset + "_" + options.noise.preset);
    std::filesystem::remove_all(dir);
    WriteSyntheticSequence(body, options, dir);
    const PoseSequence truth = ReadPoseSequence(JoinPath(dir, "gt_poses.npz"));

    BodyFitOptions fit_options;
    fit_options.verbose = FLAGS_verbose;
    fit_options.shape_prior_weight = FLAGS_shape_prior_weight;
    fit_options.outside_weight = FLAGS_outside_weight;
    fit_options.body_to_observation_weight = FLAGS_b2o_weight;
    fit_options.silhouette_weight = FLAGS_silhouette_weight;
    fit_options.clothing_margin = FLAGS_clothing_margin;
    fit_options.pose_prior.natural = FLAGS_natural_pose_weight;
    fit_options.temporal_rotation_weight = FLAGS_temporal_rotation_weight;
    fit_options.outside_robust_scale = FLAGS_outside_robust_scale;
    fit_options.occluded_hold_weight = FLAGS_occluded_hold_weight;
    fit_options.occluded_visible_fraction = FLAGS_occluded_visible_fraction;
    const auto load_start = std::chrono::steady_clock::now();
    const std::vector<FrameObservation> frames =
        init_testing::LoadSyntheticFrames(dir, options, fit_options.max_points);
    const double load_seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() -
                                      load_start)
            .count();
    const BodyFitter fitter(
        body, options.camera, SyntheticCamFromWorld(options), fit_options);
    FramePose true_first;
    true_first.pose = truth.poses[0];
    true_first.translation = truth.translations[0];
    const BodyFitResult fit =
        fitter.Fit(frames,
                   FLAGS_start_from_truth ? &true_first : nullptr,
                   Eigen::VectorXd());
    const init_testing::FitErrors errors =
        init_testing::CompareFit(body, fit.poses, truth, options.betas);
    int valid = 0;
    for (bool v : fit.valid) valid += v;
    // Loading (PNG decoding, back-projection, distance transform) counts
    // towards the time per frame too.
    const double per_frame =
        (fit.total_seconds - fit.first_frame_seconds +
         load_seconds * (frames.size() - 1) / frames.size()) /
        std::max<size_t>(1, frames.size() - 1);
    std::printf("%-16s %6zu %9.1f %9.1f %9.1f %6d/%-2zu %11.2f %11.3f\n",
                scenario.c_str(),
                frames.size(),
                1e3 * errors.mpjpe,
                1e3 * errors.vertex_error,
                1e3 * errors.translation_error,
                valid,
                frames.size(),
                fit.first_frame_seconds + load_seconds / frames.size(),
                per_frame);
    std::printf("  fitted betas:");
    for (int b = 0; b < fit.poses.betas.size(); ++b) {
      std::printf(" %.2f", fit.poses.betas[b]);
    }
    Eigen::Vector3d mean_offset = Eigen::Vector3d::Zero();
    for (int f = 0; f < truth.num_frames(); ++f) {
      mean_offset += fit.poses.translations[f] - truth.translations[f];
    }
    mean_offset /= truth.num_frames();
    std::printf("\n  mean translation offset (world, mm): %.1f %.1f %.1f\n",
                1e3 * mean_offset.x(),
                1e3 * mean_offset.y(),
                1e3 * mean_offset.z());
    if (FLAGS_verbose) {
      for (int j = 0; j < kNumJoints; ++j) {
        std::printf("  %-15s rotation error mean %5.1f max %5.1f deg\n",
                    kJointNames[j],
                    errors.mean_rotation_error[j] * 180 / M_PI,
                    errors.max_rotation_error[j] * 180 / M_PI);
      }
      for (int f = 0; f < truth.num_frames(); ++f) {
        std::printf(
            "  frame %d: fit rms %.1f mm, valid %d, trans error %.1f mm\n",
            f,
            1e3 * fit.fit_rms[f],
            static_cast<int>(fit.valid[f]),
            1e3 * (fit.poses.translations[f] - truth.translations[f]).norm());
      }
    }
    std::fflush(stdout);
  }
  return 0;
}

}  // namespace
}  // namespace pina

int main(int argc, char** argv) {
  google::InitGoogleLogging(argv[0]);
  gflags::ParseCommandLineFlags(&argc, &argv, true);
  FLAGS_logtostderr = true;
  return pina::Run();
}
