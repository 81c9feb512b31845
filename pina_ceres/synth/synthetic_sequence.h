// Synthetic RGB-D sequences in the project's own input format, rendered from a
// known clothed subject (synth/clothed_subject.h) and motion, with a depth
// sensor model (synth/sensor_noise.h): the shipped sample (data_samples/) and
// ground truth for tests and benchmarks.
//
// Output folder layout (every tool reads it through seq.flags):
//   depth/NNNNNN.png   16-bit depth, depth_scale metres per unit
//   mask/NNNNNN.png    8-bit person mask (255 = person)
//   color/NNNNNN.png   with write_color: 8-bit RGB colour image aligned with
//                      the depth (same camera and size): the subject's known
//                      albedo (synth/subject_albedo.h), unshaded, on a plain
//                      background, without the depth sensor's artefacts
//   intrinsics.json    {"width", "height", "fx", "fy", "cx", "cy"}
//   init_poses.npz     noisy initial poses (poses (N,72), trans (N,3), betas)
//   gt_poses.npz       the true poses, same layout
//   gt/canonical.ply   the subject's canonical (Da-pose) clothed mesh
//   gt/train/NNNNNN.ply  the true clothed mesh of every frame (world
//                      coordinates, numbered like depth/)
//   gt/test/NNNNNN.ply   the clothed mesh in the frames of the unseen test
//                      motion, and gt/test_poses.npz its poses
//   gt/joints_in_view.npz  per frame and joint: in_view (N, 24) uint8, 1 where
//                      the true joint projects inside the image (in front of
//                      the camera; self-occlusion not considered; 0 in empty
//                      frames), and joints (N, 24, 3) the true joint
//                      positions in world coordinates (with the meshes, or
//                      alone with write_gt_joints)
//   gt/body.npz        only with body proportions: the scaled body model
//                      (SMPL layout, WriteBodyModel). The true body is then
//                      this model with gt_poses.npz's betas, not the input
//                      model: compute true joints (e.g. for MPJPE) from it.
//   gt/test_color/NNNNNN.png  with write_color and a test motion: the colour
//                      images of the unseen motion's frames (same camera)
//   seq.flags          --depth_dir, --mask_dir, --intrinsics, --depth_scale,
//                      --init_poses, (--color_dir), ...
#ifndef PINA_CERES_SYNTH_SYNTHETIC_SEQUENCE_H_
#define PINA_CERES_SYNTH_SYNTHETIC_SEQUENCE_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/geometry/camera.h"
#include "pina_ceres/synth/body_proportions.h"
#include "pina_ceres/synth/clothed_subject.h"
#include "pina_ceres/synth/sensor_noise.h"

namespace pina {

// Azure Kinect NFOV depth camera, unbinned and 2x2 binned: pinhole cameras of
// about 65 x 60 degrees (the real NFOV is 75 x 65 degrees with lens
// distortion, which is not modelled).
inline constexpr CameraIntrinsics kAzureKinectNfov{
    640, 576, 504.0, 504.0, 319.5, 287.5};
inline constexpr CameraIntrinsics kAzureKinectNfovBinned{
    320, 288, 252.0, 252.0, 159.5, 143.5};

struct SyntheticSequenceOptions {
  std::string motion = "walk";  // A name from ProceduralMotionNames().
  int num_frames = 20;
  // Poses to render instead of `motion` when not empty (e.g. read from an
  // SMPL/AMASS .npz), as given (y up, facing +z at zero root rotation, no
  // turn_degrees); num_frames is then ignored.
  PoseSequence poses;
  double turn_degrees =
      90.0;               // Total rotation of the body about the vertical axis.
  Eigen::VectorXd betas;  // Shape of the subject (empty = mean shape).
  // Other bone lengths: the subject is built on
  // ScaleBodyProportions(body, proportions) (written to gt/body.npz) when
  // they are not the identity.
  BodyProportions proportions;
  // The clothed subject (ClothedSubjectPreset; seq.flags' comment names the
  // rendered subject's preset).
  ClothedSubjectOptions subject = ClothedSubjectPreset("skirt");

  // Azure Kinect NFOV 2x2 binned (320 x 288) by default, which keeps tests and
  // the shipped sample small; pina_synth defaults to the unbinned
  // kAzureKinectNfov (640 x 576).
  CameraIntrinsics camera = kAzureKinectNfovBinned;
  double camera_distance =
      2.5;  // Metres from the camera to the body's vertical axis.
  // World y of the camera centre (pelvis is near -0.22, the shoulders near
  // 0.24, the top of the head near 0.55 for the default body); the camera
  // looks horizontally. A close camera, camera_distance = 1 with the Azure
  // Kinect NFOV's 60 degrees of height (640 x 576 or 320 x 288), measured
  // with JointsInView over a full turn of turn_in_place: camera_height = 0.3
  // sees the head, torso and pelvis joint, never the hips, knees or ankles;
  // camera_height = 0.1 cuts the image at the thighs (hips in view, knees
  // not). A 640 x 480 image is 20 degrees less tall: 0.2 keeps the hips out.
  double camera_height = -0.3;
  // Depth artefacts and quantisation (noise.depth_scale metres per unit;
  // seq.flags' comment names noise.preset).
  SensorNoiseOptions noise = SensorNoisePreset("kinect");

  // Initial-pose noise: every joint's rotation is composed with a random
  // rotation whose axis-angle components are N(0, pose_noise_degrees);
  // translation gets N(0, trans_noise). The noise is an AR(1) process over
  // the frames with lag-1 correlation pose_noise_correlation (0 = white), like
  // a tracker's slowly drifting errors.
  double pose_noise_degrees = 3.0;
  double trans_noise = 0.01;
  double pose_noise_correlation = 0.9;

  // Unseen-test motion (empty = none): its frames' clothed meshes are written
  // to gt/test/ (no depth). Must differ from `motion`.
  std::string test_motion;
  int num_test_frames = 0;
  // Write gt/ meshes (off for tiny samples).
  bool write_gt_meshes = true;
  // Write gt/joints_in_view.npz even without the meshes (it always comes with
  // them).
  bool write_gt_joints = false;
  // Colour images (color/, and gt/test_color/ for the test motion) of the
  // subject's albedo, and --color_dir in seq.flags.
  bool write_color = false;
  // Gaussian noise added to every colour channel (standard deviation in
  // [0, 1] units, i.e. 255 * color_noise grey levels), per frame seeded.
  double color_noise = 0.0;
  // What the colour camera sees behind the person.
  Eigen::Vector3f color_background = Eigen::Vector3f(0.42f, 0.45f, 0.40f);
  // Frames (indices into the sequence) rendered without the person: all-zero
  // depth and mask, as if the person had left the view. Their poses, initial
  // poses and ground-truth meshes are written as for any frame.
  std::vector<int> empty_frames;
  uint64_t seed = 1;
};

// The camera looking at the body from +z (the direction the body faces at yaw
// 0).
Eigen::Isometry3d SyntheticCamFromWorld(
    const SyntheticSequenceOptions& options);

// World positions of the 24 joints in every frame of `sequence` posed on
// `poser`'s body (its shape; sequence.betas are ignored).
std::vector<std::array<Eigen::Vector3d, kNumJoints>> PosedJointPositions(
    const BodyPoser& poser, const PoseSequence& sequence);

// Per frame and joint: whether the joint projects inside the image of
// `camera` at `cam_from_world` (pixel centres at integer coordinates, so
// inside means u in [-0.5, width - 0.5) and v likewise) and lies in front of
// it (depth > 0.05 m). Self-occlusion is not considered. The body is `body`
// with sequence.betas.
std::vector<std::array<bool, kNumJoints>> JointsInView(
    const BodyModel& body,
    const PoseSequence& sequence,
    const CameraIntrinsics& camera,
    const Eigen::Isometry3d& cam_from_world);
// The same for the body of `poser`.
std::vector<std::array<bool, kNumJoints>> JointsInView(
    const BodyPoser& poser,
    const PoseSequence& sequence,
    const CameraIntrinsics& camera,
    const Eigen::Isometry3d& cam_from_world);

// `sequence` perturbed as SyntheticSequenceOptions describes (deterministic for
// a seed).
// `temporal_correlation` in [0, 1) is the AR(1) coefficient of the noise
// between consecutive frames; the per-frame (marginal) noise is the same for
// every value.
PoseSequence PerturbPoses(const PoseSequence& sequence,
                          double pose_noise_degrees,
                          double trans_noise,
                          uint64_t seed,
                          double temporal_correlation = 0.0);

// Renders and writes the whole sequence into `output_dir` (created if needed).
// Every file is written atomically; seq.flags is written last, so a folder with
// seq.flags is complete.
void WriteSyntheticSequence(const BodyModel& body,
                            const SyntheticSequenceOptions& options,
                            const std::string& output_dir);
// The same with a subject built beforehand (from `body` and options.betas /
// options.subject / options.proportions, which are then ignored: gt/body.npz
// is not written).
void WriteSyntheticSequence(const ClothedSubject& subject,
                            const SyntheticSequenceOptions& options,
                            const std::string& output_dir);

}  // namespace pina

#endif  // PINA_CERES_SYNTH_SYNTHETIC_SEQUENCE_H_
