#include "pina_ceres/synth/synthetic_sequence.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <random>

#include "pina_ceres/geometry/depth_renderer.h"
#include "pina_ceres/geometry/triangle_mesh.h"
#include "pina_ceres/io/image_io.h"
#include "pina_ceres/io/npz.h"
#include "pina_ceres/synth/subject_albedo.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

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

// Throws InputError for options that cannot make a sequence (before anything
// is written).
void CheckSyntheticSequenceOptions(const SyntheticSequenceOptions& options) {
  const bool from_file = options.poses.num_frames() > 0;
  PINA_INPUT_CHECK(from_file || options.num_frames > 0,
                   "num_frames must be positive, got ",
                   options.num_frames);
  if (!from_file) MakeProceduralMotion(options.motion, 1);
  PINA_INPUT_CHECK(options.noise.depth_scale > 0,
                   "depth_scale must be positive");
  PINA_INPUT_CHECK(options.color_noise >= 0,
                   "colour noise must not be negative, got ",
                   options.color_noise);
  PINA_INPUT_CHECK(options.num_test_frames >= 0,
                   "num_test_frames must not be negative");
  if (!options.test_motion.empty()) {
    MakeProceduralMotion(options.test_motion, 1);
    PINA_INPUT_CHECK(from_file || options.test_motion != options.motion,
                     "the test motion must differ from the training motion '",
                     options.motion,
                     "'");
  }
  PINA_INPUT_CHECK(
      options.pose_noise_correlation >= 0 && options.pose_noise_correlation < 1,
      "pose noise correlation must be in [0, 1), got ",
      options.pose_noise_correlation);
}

// gt/joints_in_view.npz: in_view (N, 24) uint8 and joints (N, 24, 3).
void WriteJointsInView(
    const std::string& path,
    const std::vector<std::array<bool, kNumJoints>>& in_view,
    const std::vector<std::array<Eigen::Vector3d, kNumJoints>>& joints) {
  const int64_t num_frames = static_cast<int64_t>(in_view.size());
  NpzArchive arrays;
  NpyArray& visible = arrays["in_view"];
  visible.dtype = "|u1";
  visible.shape = {num_frames, kNumJoints};
  NpyArray& positions = arrays["joints"];
  positions.shape = {num_frames, kNumJoints, 3};
  for (int64_t frame = 0; frame < num_frames; ++frame) {
    for (int j = 0; j < kNumJoints; ++j) {
      visible.values.push_back(in_view[frame][j] ? 1.0 : 0.0);
      for (int k = 0; k < 3; ++k)
        positions.values.push_back(joints[frame][j][k]);
    }
  }
  WriteNpz(path, arrays);
}

// seq.flags' description of the options beyond the original ones (empty when
// none is used, so the original sequences keep their exact files).
std::string ExtraDescription(const SyntheticSequenceOptions& options) {
  std::string text;
  const BodyProportions& proportions = options.proportions;
  if (!proportions.IsIdentity()) {
    text += StrCat(", body proportions (legs ",
                   proportions.leg_scale,
                   ", arms ",
                   proportions.arm_scale,
                   ", torso ",
                   proportions.torso_scale,
                   ", head ",
                   proportions.head_scale,
                   "; the true body is gt/body.npz)");
  }
  if (!options.empty_frames.empty()) {
    text += ", frames without the person:";
    for (int frame : options.empty_frames) text += StrCat(" ", frame);
  }
  return text;
}

void WriteSequence(const ClothedSubject& subject,
                   const SyntheticSequenceOptions& options,
                   const std::string& output_dir,
                   const BodyModel* body_to_write);

// Writes the colour image of `mesh` (posed, vertex colours set; null: nobody
// in view) with the options' background and noise (its own stream per seed).
void WriteColorFrame(const std::string& path,
                     const TriangleMesh* mesh,
                     const SyntheticSequenceOptions& options,
                     const Eigen::Isometry3d& cam_from_world,
                     uint64_t seed) {
  Image<uint8_t> image;
  if (mesh != nullptr) {
    image =
        RenderVertexColors(RenderDepth(*mesh, options.camera, cam_from_world),
                           *mesh,
                           options.camera,
                           cam_from_world,
                           options.color_background);
  } else {
    image = Image<uint8_t>(options.camera.width, options.camera.height, 3);
    for (size_t i = 0; i < image.pixels.size(); ++i) {
      image.pixels[i] = static_cast<uint8_t>(
          std::lround(255.0f * options.color_background[i % 3]));
    }
  }
  if (options.color_noise > 0) {
    std::mt19937_64 random(seed);
    std::normal_distribution<double> noise(0.0, 255.0 * options.color_noise);
    for (uint8_t& value : image.pixels) {
      value = static_cast<uint8_t>(
          std::clamp(std::lround(value + noise(random)), 0L, 255L));
    }
  }
  WritePng(path, image);
}

}  // namespace

std::vector<std::array<Eigen::Vector3d, kNumJoints>> PosedJointPositions(
    const BodyPoser& poser, const PoseSequence& sequence) {
  std::vector<std::array<Eigen::Vector3d, kNumJoints>> positions(
      sequence.num_frames());
  for (int frame = 0; frame < sequence.num_frames(); ++frame) {
    BoneTransforms<double> bones;
    ComputeBoneTransforms(poser.model().parents,
                          poser.rest_joints(),
                          sequence.poses[frame].data(),
                          sequence.translations[frame].data(),
                          &bones);
    for (int j = 0; j < kNumJoints; ++j) {
      positions[frame][j] =
          bones[j].leftCols<3>() * poser.rest_joints().row(j).transpose() +
          bones[j].col(3);
    }
  }
  return positions;
}

std::vector<std::array<bool, kNumJoints>> JointsInView(
    const BodyPoser& poser,
    const PoseSequence& sequence,
    const CameraIntrinsics& camera,
    const Eigen::Isometry3d& cam_from_world) {
  const std::vector<std::array<Eigen::Vector3d, kNumJoints>> positions =
      PosedJointPositions(poser, sequence);
  std::vector<std::array<bool, kNumJoints>> in_view(positions.size());
  for (size_t frame = 0; frame < positions.size(); ++frame) {
    for (int j = 0; j < kNumJoints; ++j) {
      const Eigen::Vector3d point = cam_from_world * positions[frame][j];
      bool inside = point.z() > 0.05;
      if (inside) {
        const Eigen::Vector2d pixel = camera.Project(point);
        inside = pixel.x() >= -0.5 && pixel.x() < camera.width - 0.5 &&
                 pixel.y() >= -0.5 && pixel.y() < camera.height - 0.5;
      }
      in_view[frame][j] = inside;
    }
  }
  return in_view;
}

std::vector<std::array<bool, kNumJoints>> JointsInView(
    const BodyModel& body,
    const PoseSequence& sequence,
    const CameraIntrinsics& camera,
    const Eigen::Isometry3d& cam_from_world) {
  const BodyPoser poser(body, sequence.betas);
  return JointsInView(poser, sequence, camera, cam_from_world);
}

namespace {

// seq.flags' --cam_from_world line when the camera is not the default one
// (which the tools assume without the flag), so that poses fitted to the
// sequence are in the world of its ground truth; empty otherwise.
std::string CamFromWorldFlag(const SyntheticSequenceOptions& options) {
  const SyntheticSequenceOptions defaults;
  if (options.camera_distance == defaults.camera_distance &&
      options.camera_height == defaults.camera_height) {
    return "";
  }
  const Eigen::Isometry3d cam_from_world = SyntheticCamFromWorld(options);
  std::string values;
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 4; ++k) {
      const double value = k < 3 ? cam_from_world.linear()(r, k)
                                 : cam_from_world.translation()[r];
      values += StrCat(values.empty() ? "" : ",", value);
    }
  }
  return StrCat("--cam_from_world=", values, "\n");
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
                          uint64_t seed,
                          double temporal_correlation) {
  PINA_INPUT_CHECK(temporal_correlation >= 0 && temporal_correlation < 1,
                   "pose noise correlation must be in [0, 1), got ",
                   temporal_correlation);
  std::mt19937_64 random(seed);
  std::normal_distribution<double> unit_noise(0.0, 1.0);
  // AR(1): n_t = rho n_(t-1) + sqrt(1 - rho^2) e_t keeps the variance of e.
  const double rho = temporal_correlation;
  const double innovation = std::sqrt(1.0 - rho * rho);
  const double angle_sigma = pose_noise_degrees * M_PI / 180.0;
  Eigen::Matrix<double, kNumPoseParameters + 3, 1> noise;
  PoseSequence perturbed = sequence;
  for (int frame = 0; frame < sequence.num_frames(); ++frame) {
    for (int k = 0; k < noise.size(); ++k) {
      const double e = unit_noise(random);
      noise[k] = frame == 0 ? e : rho * noise[k] + innovation * e;
    }
    for (int joint = 0; joint < kNumJoints; ++joint) {
      const Eigen::Vector3d delta = angle_sigma * noise.segment<3>(3 * joint);
      const Eigen::Vector3d axis_angle =
          sequence.poses[frame].segment<3>(3 * joint);
      const Eigen::Matrix3d rotation = AxisAngleToRotation(delta.data()) *
                                       AxisAngleToRotation(axis_angle.data());
      const Eigen::AngleAxisd noisy(rotation);
      perturbed.poses[frame].segment<3>(3 * joint) =
          noisy.angle() * noisy.axis();
    }
    perturbed.translations[frame] += trans_noise * noise.tail<3>();
  }
  return perturbed;
}

void WriteSyntheticSequence(const BodyModel& body,
                            const SyntheticSequenceOptions& options,
                            const std::string& output_dir) {
  // Check cheap inputs before the subject is built.
  CheckSyntheticSequenceOptions(options);
  PINA_INPUT_CHECK(options.betas.size() <= body.num_betas(),
                   "betas: ",
                   options.betas.size(),
                   " values but the body model has ",
                   body.num_betas(),
                   " shape coefficients");
  if (options.proportions.IsIdentity()) {
    const ClothedSubject subject(body, options.betas, options.subject);
    WriteSequence(subject, options, output_dir, nullptr);
    return;
  }
  const BodyModel scaled = ScaleBodyProportions(body, options.proportions);
  const ClothedSubject subject(scaled, options.betas, options.subject);
  WriteSequence(subject, options, output_dir, &scaled);
}

void WriteSyntheticSequence(const ClothedSubject& subject,
                            const SyntheticSequenceOptions& options,
                            const std::string& output_dir) {
  WriteSequence(subject, options, output_dir, nullptr);
}

namespace {

void WriteSequence(const ClothedSubject& subject,
                   const SyntheticSequenceOptions& options,
                   const std::string& output_dir,
                   const BodyModel* body_to_write) {
  CheckSyntheticSequenceOptions(options);
  const bool from_file = options.poses.num_frames() > 0;
  PoseSequence truth =
      from_file ? options.poses
                : MakeProceduralMotion(
                      options.motion, options.num_frames, options.turn_degrees);
  truth.betas = options.betas;
  const bool has_test =
      !options.test_motion.empty() && options.num_test_frames > 0;
  PoseSequence test_poses;
  if (has_test) {
    test_poses = MakeProceduralMotion(
        options.test_motion, options.num_test_frames, options.turn_degrees);
    test_poses.betas = options.betas;
  }
  const int num_frames = truth.num_frames();
  std::vector<bool> empty(num_frames, false);
  for (int frame : options.empty_frames) {
    PINA_INPUT_CHECK(frame >= 0 && frame < num_frames,
                     "empty frame ",
                     frame,
                     " is not a frame of the sequence (0 to ",
                     num_frames - 1,
                     ")");
    empty[frame] = true;
  }
  const PoseSequence initial = PerturbPoses(truth,
                                            options.pose_noise_degrees,
                                            options.trans_noise,
                                            options.seed,
                                            options.pose_noise_correlation);
  const Eigen::Isometry3d cam_from_world = SyntheticCamFromWorld(options);

  const std::string depth_dir = JoinPath(output_dir, "depth");
  const std::string mask_dir = JoinPath(output_dir, "mask");
  const std::string gt_dir = JoinPath(output_dir, "gt");
  const std::string color_dir = JoinPath(output_dir, "color");
  CreateDirectories(depth_dir);
  CreateDirectories(mask_dir);
  std::vector<Eigen::Vector3f> albedo;
  if (options.write_color) {
    CreateDirectories(color_dir);
    albedo = SubjectAlbedo(subject);
  }
  // Colour images have their own noise streams, apart from the depth's.
  const auto color_seed = [&](int64_t frame, bool test) {
    return options.seed * 7919ull + 2 * static_cast<uint64_t>(frame) + test;
  };
  const auto write_color =
      [&](const std::string& path, const TriangleMesh* posed, uint64_t seed) {
        if (posed == nullptr) {
          WriteColorFrame(path, nullptr, options, cam_from_world, seed);
          return;
        }
        TriangleMesh colored = *posed;
        colored.vertex_colors = albedo;
        WriteColorFrame(path, &colored, options, cam_from_world, seed);
      };
  if (options.write_gt_meshes) {
    CreateDirectories(JoinPath(gt_dir, "train"));
    if (has_test) CreateDirectories(JoinPath(gt_dir, "test"));
    WriteMesh(JoinPath(gt_dir, "canonical.ply"), subject.canonical_mesh());
  }

  // Frames are independent: render them in parallel, each with its own noise
  // stream.
  ParallelFor(0, num_frames, [&](int64_t frame) {
    const TriangleMesh mesh =
        subject.PosedMesh(truth.poses[frame], truth.translations[frame]);
    if (empty[frame]) {
      // Nobody in view: no depth, no mask.
      WriteDepthPng(
          JoinPath(depth_dir, FrameFileName(frame, ".png")),
          Image<uint16_t>(options.camera.width, options.camera.height));
      WritePng(JoinPath(mask_dir, FrameFileName(frame, ".png")),
               Image<uint8_t>(options.camera.width, options.camera.height));
      if (options.write_gt_meshes) {
        WriteMesh(JoinPath(gt_dir, "train/" + FrameFileName(frame, ".ply")),
                  mesh);
      }
      if (options.write_color) {
        write_color(JoinPath(color_dir, FrameFileName(frame, ".png")),
                    nullptr,
                    color_seed(frame, false));
      }
      return;
    }
    const DepthRender render =
        RenderDepth(mesh, options.camera, cam_from_world);
    const SensorFrame sensed = ApplySensorNoise(
        render,
        mesh,
        options.camera,
        cam_from_world,
        options.noise,
        options.seed * 1000003ull + static_cast<uint64_t>(frame));
    WriteDepthPng(JoinPath(depth_dir, FrameFileName(frame, ".png")),
                  sensed.depth);
    WritePng(JoinPath(mask_dir, FrameFileName(frame, ".png")), sensed.mask);
    if (options.write_gt_meshes) {
      WriteMesh(JoinPath(gt_dir, "train/" + FrameFileName(frame, ".ply")),
                mesh);
    }
    if (options.write_color) {
      write_color(JoinPath(color_dir, FrameFileName(frame, ".png")),
                  &mesh,
                  color_seed(frame, false));
    }
  });
  const bool test_color = has_test && options.write_color;
  if (test_color) CreateDirectories(JoinPath(gt_dir, "test_color"));
  if (has_test && (options.write_gt_meshes || test_color)) {
    ParallelFor(0, test_poses.num_frames(), [&](int64_t frame) {
      const TriangleMesh mesh = subject.PosedMesh(
          test_poses.poses[frame], test_poses.translations[frame]);
      if (options.write_gt_meshes) {
        WriteMesh(JoinPath(gt_dir, "test/" + FrameFileName(frame, ".ply")),
                  mesh);
      }
      if (test_color) {
        write_color(
            JoinPath(gt_dir, "test_color/" + FrameFileName(frame, ".png")),
            &mesh,
            color_seed(frame, true));
      }
    });
  }
  if (has_test) {
    CreateDirectories(gt_dir);
    WritePoseSequence(JoinPath(gt_dir, "test_poses.npz"), test_poses);
  }
  if (options.write_gt_meshes || options.write_gt_joints) {
    CreateDirectories(gt_dir);
    std::vector<std::array<bool, kNumJoints>> in_view =
        JointsInView(subject.poser(), truth, options.camera, cam_from_world);
    for (int frame = 0; frame < num_frames; ++frame) {
      if (empty[frame]) in_view[frame].fill(false);
    }
    WriteJointsInView(JoinPath(gt_dir, "joints_in_view.npz"),
                      in_view,
                      PosedJointPositions(subject.poser(), truth));
  }
  if (body_to_write != nullptr) {
    CreateDirectories(gt_dir);
    WriteBodyModel(JoinPath(gt_dir, "body.npz"), *body_to_write);
  }

  WriteTextFile(JoinPath(output_dir, "intrinsics.json"),
                IntrinsicsJson(options.camera));
  WritePoseSequence(JoinPath(output_dir, "gt_poses.npz"), truth);
  WritePoseSequence(JoinPath(output_dir, "init_poses.npz"), initial);
  const std::string motion = from_file ? "from file" : options.motion;
  WriteTextFile(
      JoinPath(output_dir, "seq.flags"),
      StrCat(
          "# Synthetic sequence: motion '",
          motion,
          "', ",
          num_frames,
          " frames, subject '",
          subject.options().preset,
          "', noise '",
          options.noise.preset,
          "'",
          has_test ? StrCat(", test motion '",
                            options.test_motion,
                            "' (",
                            options.num_test_frames,
                            " frames in gt/test)")
                   : std::string(),
          ExtraDescription(options),
          ".\n",
          "# Relative paths resolve against this file's folder.\n",
          "--depth_dir=depth\n--mask_dir=mask\n--intrinsics=intrinsics.json\n",
          "--depth_scale=",
          options.noise.depth_scale,
          "\n",
          "--min_depth=0.3\n--max_depth=6\n",
          "--init_poses=init_poses.npz\n",
          options.write_color ? "--color_dir=color\n" : "",
          CamFromWorldFlag(options)));
  LOG(INFO) << "wrote " << num_frames << " frames to " << output_dir;
}

}  // namespace

}  // namespace pina
