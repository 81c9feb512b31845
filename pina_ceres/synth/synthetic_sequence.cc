#include "pina_ceres/synth/synthetic_sequence.h"

#include <glog/logging.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>

#include "pina_ceres/geometry/depth_renderer.h"
#include "pina_ceres/io/image_io.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

std::string FrameName(int frame) {
  char name[32];
  std::snprintf(name, sizeof(name), "%06d.png", frame);
  return name;
}

void WriteTextFile(const std::string& path, const std::string& text) {
  WriteFileAtomically(path, [&](const std::string& temp_path) {
    std::ofstream stream(temp_path);
    stream << text;
    PINA_INPUT_CHECK(stream.good(), "cannot write '", path, "'");
  });
}

std::string IntrinsicsJson(const CameraIntrinsics& camera) {
  return StrCat("{\n  \"width\": ",
                camera.width,
                ",\n  \"height\": ",
                camera.height,
                ",\n  \"fx\": ",
                camera.fx,
                ",\n  \"fy\": ",
                camera.fy,
                ",\n  \"cx\": ",
                camera.cx,
                ",\n  \"cy\": ",
                camera.cy,
                "\n}\n");
}

}  // namespace

Eigen::Isometry3d SyntheticCamFromWorld(
    const SyntheticSequenceOptions& options) {
  // Camera axes (x right, y down, z forward) in world coordinates: x_world,
  // -y_world, -z_world; the camera sits at (0, camera_height, camera_distance).
  Eigen::Isometry3d cam_from_world = Eigen::Isometry3d::Identity();
  cam_from_world.linear() = Eigen::Vector3d(1, -1, -1).asDiagonal();
  const Eigen::Vector3d camera_center(
      0, options.camera_height, options.camera_distance);
  cam_from_world.translation() = -cam_from_world.linear() * camera_center;
  return cam_from_world;
}

PoseSequence PerturbPoses(const PoseSequence& sequence,
                          double pose_noise_degrees,
                          double trans_noise,
                          uint64_t seed) {
  std::mt19937_64 random(seed);
  std::normal_distribution<double> angle_noise(
      0.0, pose_noise_degrees * M_PI / 180.0);
  std::normal_distribution<double> position_noise(0.0, trans_noise);
  PoseSequence perturbed = sequence;
  for (int frame = 0; frame < sequence.num_frames(); ++frame) {
    for (int joint = 0; joint < kNumJoints; ++joint) {
      const Eigen::Vector3d noise(
          angle_noise(random), angle_noise(random), angle_noise(random));
      const Eigen::Vector3d axis_angle =
          sequence.poses[frame].segment<3>(3 * joint);
      const Eigen::Matrix3d rotation =
          Eigen::AngleAxisd(noise.norm(), noise.normalized())
              .toRotationMatrix() *
          (axis_angle.norm() > 0
               ? Eigen::AngleAxisd(axis_angle.norm(), axis_angle.normalized())
                     .toRotationMatrix()
               : Eigen::Matrix3d::Identity());
      const Eigen::AngleAxisd noisy(rotation);
      perturbed.poses[frame].segment<3>(3 * joint) =
          noisy.angle() * noisy.axis();
    }
    for (int k = 0; k < 3; ++k)
      perturbed.translations[frame][k] += position_noise(random);
  }
  return perturbed;
}

void WriteSyntheticSequence(const BodyModel& body,
                            const SyntheticSequenceOptions& options,
                            const std::string& output_dir) {
  PINA_INPUT_CHECK(options.num_frames > 0,
                   "num_frames must be positive, got ",
                   options.num_frames);
  PINA_INPUT_CHECK(options.depth_scale > 0, "depth_scale must be positive");
  PoseSequence truth = MakeProceduralMotion(
      options.motion, options.num_frames, options.turn_degrees);
  truth.betas = options.betas;
  const BodyPoser poser(body, options.betas);
  const Eigen::Isometry3d cam_from_world = SyntheticCamFromWorld(options);

  const std::string depth_dir = JoinPath(output_dir, "depth");
  const std::string mask_dir = JoinPath(output_dir, "mask");
  CreateDirectories(depth_dir);
  CreateDirectories(mask_dir);

  // Frames are independent: render them in parallel, each with its own noise
  // stream.
  ParallelFor(0, options.num_frames, [&](int64_t frame) {
    const TriangleMesh mesh =
        poser.PosedMesh(truth.poses[frame], truth.translations[frame]);
    const DepthRender render =
        RenderDepth(mesh, options.camera, cam_from_world);
    std::mt19937_64 random(options.seed * 1000003ull +
                           static_cast<uint64_t>(frame));
    std::normal_distribution<double> unit_noise(0.0, 1.0);
    Image<uint16_t> depth(render.width, render.height);
    for (size_t i = 0; i < render.depth.size(); ++i) {
      const double z = render.depth[i];
      if (z <= 0) continue;
      const double noisy =
          z + options.depth_sigma_at_1m * z * z * unit_noise(random);
      const double units = std::round(noisy / options.depth_scale);
      depth.pixels[i] =
          units > 0 && units < 65535 ? static_cast<uint16_t>(units) : 0;
    }
    WriteDepthPng(JoinPath(depth_dir, FrameName(frame)), depth);
    WritePng(JoinPath(mask_dir, FrameName(frame)), DepthMask(render));
  });

  WriteTextFile(JoinPath(output_dir, "intrinsics.json"),
                IntrinsicsJson(options.camera));
  WritePoseSequence(JoinPath(output_dir, "gt_poses.npz"), truth);
  WritePoseSequence(JoinPath(output_dir, "init_poses.npz"),
                    PerturbPoses(truth,
                                 options.pose_noise_degrees,
                                 options.trans_noise,
                                 options.seed));
  WriteTextFile(
      JoinPath(output_dir, "seq.flags"),
      StrCat(
          "# Synthetic sequence: motion '",
          options.motion,
          "', ",
          options.num_frames,
          " frames, default body.\n",
          "# Relative paths resolve against this file's folder.\n",
          "--depth_dir=depth\n--mask_dir=mask\n--intrinsics=intrinsics.json\n",
          "--depth_scale=",
          options.depth_scale,
          "\n",
          "--min_depth=0.3\n--max_depth=6\n",
          "--init_poses=init_poses.npz\n"));
  LOG(INFO) << "wrote " << options.num_frames << " frames to " << output_dir;
}

}  // namespace pina
