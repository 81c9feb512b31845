// Synthetic RGB-D sequences in the project's own input format, rendered from a
// known body and motion: the shipped sample (data_samples/) and ground truth
// for tests and benchmarks.
//
// Output folder layout (every tool reads it through seq.flags):
//   depth/NNNNNN.png   16-bit depth, depth_scale metres per unit
//   mask/NNNNNN.png    8-bit person mask (255 = person)
//   intrinsics.json    {"width", "height", "fx", "fy", "cx", "cy"}
//   init_poses.npz     noisy initial poses (poses (N,72), trans (N,3), betas)
//   gt_poses.npz       the true poses, same layout
//   seq.flags          --depth_dir, --mask_dir, --intrinsics, --depth_scale,
//   --init_poses, ...
#ifndef PINA_CERES_SYNTH_SYNTHETIC_SEQUENCE_H_
#define PINA_CERES_SYNTH_SYNTHETIC_SEQUENCE_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <string>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/geometry/camera.h"

namespace pina {

struct SyntheticSequenceOptions {
  std::string motion = "walk";  // A name from ProceduralMotionNames().
  int num_frames = 20;
  double turn_degrees =
      90.0;               // Total rotation of the body about the vertical axis.
  Eigen::VectorXd betas;  // Shape of the subject (empty = mean shape).

  // Azure Kinect NFOV 2x2-binned-like camera.
  CameraIntrinsics camera{320, 288, 252.0, 252.0, 159.5, 143.5};
  double camera_distance =
      2.5;  // Metres from the camera to the body's vertical axis.
  double camera_height =
      -0.3;  // World y of the camera centre (pelvis is near -0.22).
  double depth_scale = 0.001;  // Metres per depth unit.

  // Depth noise: Gaussian with sigma = depth_sigma_at_1m * z^2 (time-of-flight
  // sensors' noise grows with distance), then quantisation to depth_scale.
  double depth_sigma_at_1m = 0.0015;
  // Initial-pose noise: every joint's rotation is composed with a random
  // rotation whose axis-angle components are N(0, pose_noise_degrees);
  // translation gets N(0, trans_noise).
  double pose_noise_degrees = 3.0;
  double trans_noise = 0.01;
  uint64_t seed = 1;
};

// The camera looking at the body from +z (the direction the body faces at yaw
// 0).
Eigen::Isometry3d SyntheticCamFromWorld(
    const SyntheticSequenceOptions& options);

// `sequence` perturbed as SyntheticSequenceOptions describes (deterministic for
// a seed).
PoseSequence PerturbPoses(const PoseSequence& sequence,
                          double pose_noise_degrees,
                          double trans_noise,
                          uint64_t seed);

// Renders and writes the whole sequence into `output_dir` (created if needed).
// Every file is written atomically; seq.flags is written last, so a folder with
// seq.flags is complete.
void WriteSyntheticSequence(const BodyModel& body,
                            const SyntheticSequenceOptions& options,
                            const std::string& output_dir);

}  // namespace pina

#endif  // PINA_CERES_SYNTH_SYNTHETIC_SEQUENCE_H_
