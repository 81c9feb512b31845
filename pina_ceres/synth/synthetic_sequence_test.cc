#include "pina_ceres/synth/synthetic_sequence.h"

#include <gflags/gflags.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <filesystem>
#include <vector>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/data/sequence.h"
#include "pina_ceres/data/sequence_flags.h"
#include "pina_ceres/geometry/mesh_distance.h"
#include "pina_ceres/io/image_io.h"
#include "pina_ceres/io/npz.h"
#include "pina_ceres/synth/subject_albedo.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

namespace pina {
namespace {

const BodyModel& Body() {
  static const BodyModel body = MakeDefaultBody();
  return body;
}

// Small images keep the tests fast: the binned Azure Kinect NFOV.
const CameraIntrinsics kSmallCamera{320, 288, 252.0, 252.0, 159.5, 143.5};

TEST(SyntheticSequence, WritesAllFilesAndDepthLiesOnTheBody) {
  SyntheticSequenceOptions options;
  options.num_frames = 3;
  options.subject = ClothedSubjectPreset("naked");
  options.noise = SensorNoisePreset("clean");  // Only quantisation.
  options.camera = kSmallCamera;
  const std::string dir = MakeTestDir();
  WriteSyntheticSequence(Body(), options, dir);
  for (const char* name : {"seq.flags",
                           "intrinsics.json",
                           "init_poses.npz",
                           "gt_poses.npz",
                           "depth/000002.png",
                           "mask/000002.png",
                           "gt/canonical.ply",
                           "gt/train/000002.ply"}) {
    EXPECT_TRUE(std::filesystem::exists(JoinPath(dir, name))) << name;
  }

  // Back-project frame 1 and measure the distance to the true posed body.
  const PoseSequence truth = ReadPoseSequence(JoinPath(dir, "gt_poses.npz"));
  ASSERT_EQ(truth.num_frames(), 3);
  const BodyPoser poser(Body(), Eigen::VectorXd());
  const MeshDistanceField body_distance(
      poser.PosedMesh(truth.poses[1], truth.translations[1]));
  const Image<uint16_t> depth = ReadDepthPng(JoinPath(dir, "depth/000001.png"));
  const Image<uint8_t> mask = ReadMaskPng(JoinPath(dir, "mask/000001.png"));
  const Eigen::Isometry3d world_from_cam =
      SyntheticCamFromWorld(options).inverse();
  int num_points = 0;
  double max_distance = 0;
  for (int y = 0; y < depth.height; ++y) {
    for (int x = 0; x < depth.width; ++x) {
      if (depth.at(x, y) == 0) {
        EXPECT_EQ(mask.at(x, y), 0);
        continue;
      }
      EXPECT_EQ(mask.at(x, y), 255);
      const Eigen::Vector3d point =
          world_from_cam *
          options.camera.BackProject(x, y, depth.at(x, y) * 0.001);
      max_distance =
          std::max(max_distance, body_distance.ClosestPoint(point).distance);
      ++num_points;
    }
  }
  EXPECT_GT(num_points, 3000);  // The whole body is in view.
  // Half a depth unit along a ray at a grazing angle can move a point a little
  // more than 0.5 mm from the surface; 2 mm bounds it with margin.
  EXPECT_LT(max_distance, 2e-3);
}

TEST(SyntheticSequence, PerturbedPosesHaveTheRequestedNoise) {
  const PoseSequence truth = MakeProceduralMotion("walk", 200);
  const PoseSequence noisy = PerturbPoses(truth, 3.0, 0.01, 7);
  double angle_sum_sq = 0, trans_sum_sq = 0;
  int count = 0;
  for (int frame = 0; frame < truth.num_frames(); ++frame) {
    for (int joint = 0; joint < kNumJoints; ++joint) {
      const auto rotation = [](const Eigen::Vector3d& v) {
        return v.norm() > 0 ? Eigen::AngleAxisd(v.norm(), v.normalized())
                                  .toRotationMatrix()
                            : Eigen::Matrix3d::Identity();
      };
      const Eigen::AngleAxisd difference(
          rotation(noisy.poses[frame].segment<3>(3 * joint)) *
          rotation(truth.poses[frame].segment<3>(3 * joint)).transpose());
      angle_sum_sq += difference.angle() * difference.angle();
      ++count;
    }
    trans_sum_sq +=
        (noisy.translations[frame] - truth.translations[frame]).squaredNorm();
  }
  // The angle of a rotation with N(0, s) axis-angle components has RMS sqrt(3)
  // s.
  const double rms_degrees = std::sqrt(angle_sum_sq / count) * 180.0 / M_PI;
  EXPECT_NEAR(rms_degrees, std::sqrt(3.0) * 3.0, 0.3);
  EXPECT_NEAR(std::sqrt(trans_sum_sq / truth.num_frames()),
              std::sqrt(3.0) * 0.01,
              0.002);
}

TEST(SyntheticSequence, PoseNoiseIsTemporallyCorrelated) {
  const PoseSequence truth = MakeProceduralMotion("turn", 3000);
  const double rho = 0.8;
  const PoseSequence noisy = PerturbPoses(truth, 2.0, 0.01, 3, rho);
  // Translation noise: AR(1) with the configured variance and lag-1
  // correlation.
  double sum_sq = 0, lag1 = 0;
  for (int frame = 0; frame < truth.num_frames(); ++frame) {
    const Eigen::Vector3d e =
        noisy.translations[frame] - truth.translations[frame];
    sum_sq += e.squaredNorm();
    if (frame > 0) {
      lag1 +=
          e.dot(noisy.translations[frame - 1] - truth.translations[frame - 1]);
    }
  }
  const int n = truth.num_frames();
  EXPECT_NEAR(std::sqrt(sum_sq / (3.0 * n)), 0.01, 0.001);
  EXPECT_NEAR(lag1 / sum_sq, rho, 0.05);
  // Consecutive frames' rotation noise is close, white noise is not.
  const PoseSequence white = PerturbPoses(truth, 2.0, 0.01, 3, 0.0);
  const auto frame_change = [&](const PoseSequence& poses) {
    double change = 0;
    for (int frame = 1; frame < n; ++frame) {
      change += (poses.poses[frame] - truth.poses[frame] -
                 poses.poses[frame - 1] + truth.poses[frame - 1])
                    .tail<69>()
                    .squaredNorm();
    }
    return change;
  };
  // E|n_t - n_(t-1)|^2 = 2 (1 - rho) sigma^2 against 2 sigma^2.
  EXPECT_NEAR(frame_change(noisy) / frame_change(white), 1 - rho, 0.05);
  EXPECT_THROW(PerturbPoses(truth, 2.0, 0.01, 3, 1.0), InputError);
}

// A clothed subject on a coarse lattice (fast), clean depth.
SyntheticSequenceOptions SmallClothedOptions() {
  SyntheticSequenceOptions options;
  options.num_frames = 2;
  options.subject = ClothedSubjectPreset("skirt");
  options.subject.voxel_size = 0.02;
  options.noise = SensorNoisePreset("clean");
  options.camera = kSmallCamera;
  options.test_motion = "squat";
  options.num_test_frames = 2;
  return options;
}

TEST(SyntheticSequence, ClothedDepthBackProjectsOntoTheGroundTruthMesh) {
  const SyntheticSequenceOptions options = SmallClothedOptions();
  const std::string dir = MakeTestDir();
  WriteSyntheticSequence(Body(), options, dir);
  for (const char* name : {"gt/canonical.ply",
                           "gt/train/000000.ply",
                           "gt/train/000001.ply",
                           "gt/test/000000.ply",
                           "gt/test/000001.ply",
                           "gt/test_poses.npz"}) {
    EXPECT_TRUE(std::filesystem::exists(JoinPath(dir, name))) << name;
  }
  const TriangleMesh truth = ReadMesh(JoinPath(dir, "gt/train/000001.ply"));
  const TriangleMesh canonical = ReadMesh(JoinPath(dir, "gt/canonical.ply"));
  EXPECT_EQ(truth.num_faces(), canonical.num_faces());
  const MeshDistanceField distance(truth);
  const Image<uint16_t> depth = ReadDepthPng(JoinPath(dir, "depth/000001.png"));
  const Eigen::Isometry3d world_from_cam =
      SyntheticCamFromWorld(options).inverse();
  int num_points = 0;
  double max_distance = 0;
  for (int y = 0; y < depth.height; ++y) {
    for (int x = 0; x < depth.width; ++x) {
      if (depth.at(x, y) == 0) continue;
      const Eigen::Vector3d point =
          world_from_cam *
          options.camera.BackProject(x, y, depth.at(x, y) * 0.001);
      max_distance =
          std::max(max_distance, distance.ClosestPoint(point).distance);
      ++num_points;
    }
  }
  EXPECT_GT(num_points, 3000);
  EXPECT_LT(max_distance, 2e-3);  // Quantisation only (see above).

  // The test motion is another motion: its meshes differ from the training
  // ones, and its poses are the squat's.
  const PoseSequence test_poses =
      ReadPoseSequence(JoinPath(dir, "gt/test_poses.npz"));
  ASSERT_EQ(test_poses.num_frames(), 2);
  const PoseSequence squat = MakeProceduralMotion("squat", 2, 90.0);
  EXPECT_LT((test_poses.poses[1] - squat.poses[1]).norm(), 1e-12);
  const TriangleMesh test_mesh = ReadMesh(JoinPath(dir, "gt/test/000001.ply"));
  ASSERT_EQ(test_mesh.num_vertices(), truth.num_vertices());
  double difference = 0;
  for (int v = 0; v < truth.num_vertices(); ++v) {
    difference = std::max(difference,
                          (test_mesh.vertices[v] - truth.vertices[v]).norm());
  }
  EXPECT_GT(difference, 0.1);
}

TEST(SyntheticSequence, NoisySequenceLoadsThroughTheInputPath) {
  SyntheticSequenceOptions options = SmallClothedOptions();
  options.noise = SensorNoisePreset("kinect");
  options.num_test_frames = 0;
  options.write_gt_meshes = false;
  const std::string dir = MakeTestDir();
  WriteSyntheticSequence(Body(), options, dir);
  EXPECT_FALSE(std::filesystem::exists(JoinPath(dir, "gt/train")));
  // As a tool does with --flagfile=DIR/seq.flags.
  const std::string flagfile = JoinPath(dir, "seq.flags");
  ASSERT_FALSE(
      gflags::SetCommandLineOption("flagfile", flagfile.c_str()).empty());
  const Sequence sequence = OpenSequence(SequenceOptionsFromFlags());
  EXPECT_EQ(sequence.frames.size(), 2u);
  EXPECT_EQ(sequence.camera.width, kSmallCamera.width);
  EXPECT_EQ(sequence.camera.fx, kSmallCamera.fx);
  ASSERT_EQ(sequence.initial_poses.num_frames(), 2);
  // The noisy depth still lies near the truth: most pixels within 4 sigma.
  const Image<uint16_t> depth = ReadDepthPng(sequence.frames[0].depth_path);
  const Image<uint8_t> mask = ReadMaskPng(sequence.frames[0].mask_path);
  int person = 0, valid = 0;
  for (size_t i = 0; i < depth.pixels.size(); ++i) {
    person += mask.pixels[i] != 0;
    valid += mask.pixels[i] != 0 && depth.pixels[i] != 0;
  }
  EXPECT_GT(person, 3000);
  EXPECT_GT(valid, 0.8 * person);
  EXPECT_LT(valid, person);  // Some pixels are missing.
}

TEST(SyntheticSequence, RendersGivenPoses) {
  SyntheticSequenceOptions options;
  options.subject = ClothedSubjectPreset("naked");
  options.camera = kSmallCamera;
  options.poses = MakeProceduralMotion("reach", 2, 45.0);
  options.motion = "moonwalk";  // Ignored with poses.
  const std::string dir = MakeTestDir();
  WriteSyntheticSequence(Body(), options, dir);
  const PoseSequence truth = ReadPoseSequence(JoinPath(dir, "gt_poses.npz"));
  ASSERT_EQ(truth.num_frames(), 2);
  EXPECT_EQ(truth.poses[1], options.poses.poses[1]);
  EXPECT_TRUE(std::filesystem::exists(JoinPath(dir, "depth/000001.png")));
  EXPECT_FALSE(std::filesystem::exists(JoinPath(dir, "depth/000002.png")));
}

// For every frame, whether all `joints` are (or are not) in view.
bool AllFrames(const std::vector<std::array<bool, kNumJoints>>& in_view,
               const std::vector<int>& joints,
               bool expected) {
  for (const std::array<bool, kNumJoints>& frame : in_view) {
    for (int joint : joints) {
      if (frame[joint] != expected) return false;
    }
  }
  return true;
}

TEST(SyntheticSequence, CloseCameraSeesTheUpperBodyOnly) {
  // A full turn in place in front of a camera 1 m away (Azure Kinect NFOV,
  // binned: the same field of view as 640 x 576).
  const PoseSequence turn = MakeProceduralMotion("turn_in_place", 30, 360.0);
  SyntheticSequenceOptions options;
  options.camera_distance = 1.0;
  options.camera_height = 0.3;
  std::vector<std::array<bool, kNumJoints>> in_view = JointsInView(
      Body(), turn, options.camera, SyntheticCamFromWorld(options));
  ASSERT_EQ(in_view.size(), 30u);
  // At chest height: head, neck, shoulders and pelvis in view in every frame;
  // hips, knees and ankles in none.
  EXPECT_TRUE(AllFrames(
      in_view, {kHead, kNeck, kLeftShoulder, kRightShoulder, kPelvis}, true));
  EXPECT_TRUE(AllFrames(
      in_view,
      {kLeftHip, kRightHip, kLeftKnee, kRightKnee, kLeftAnkle, kRightAnkle},
      false));
  // 20 cm lower the image cuts the thighs: hips in, knees out.
  options.camera_height = 0.1;
  in_view = JointsInView(
      Body(), turn, options.camera, SyntheticCamFromWorld(options));
  EXPECT_TRUE(AllFrames(in_view, {kHead, kLeftHip, kRightHip}, true));
  EXPECT_TRUE(AllFrames(in_view, {kLeftKnee, kRightKnee}, false));
  // The default camera (2.5 m) sees every joint of a walk.
  in_view = JointsInView(Body(),
                         MakeProceduralMotion("walk", 10, 90.0),
                         options.camera,
                         SyntheticCamFromWorld(SyntheticSequenceOptions()));
  std::vector<int> all(kNumJoints);
  for (int j = 0; j < kNumJoints; ++j) all[j] = j;
  EXPECT_TRUE(AllFrames(in_view, all, true));
}

// A tiny naked sequence: fast to write.
// The albedo has every colour of its design on the skirt subject (the pattern
// has detail: stripes, a print, tartan, skin, hair, shoes).
TEST(SyntheticSequence, SubjectAlbedoHasTheDesignsColours) {
  ClothedSubjectOptions subject_options = ClothedSubjectPreset("skirt");
  subject_options.voxel_size = 0.02;
  const ClothedSubject subject(Body(), Eigen::VectorXd(), subject_options);
  const std::vector<Eigen::Vector3f> albedo = SubjectAlbedo(subject);
  ASSERT_EQ(static_cast<int>(albedo.size()),
            subject.canonical_mesh().num_vertices());
  // Navy and white stripes, the print's yellow, tartan red, hair, skin.
  const std::vector<Eigen::Vector3f> palette = {{0.12f, 0.17f, 0.45f},
                                                {0.93f, 0.92f, 0.88f},
                                                {0.96f, 0.80f, 0.15f},
                                                {0.66f, 0.10f, 0.12f},
                                                {0.87f, 0.67f, 0.55f}};
  for (const Eigen::Vector3f& color : palette) {
    int count = 0;
    for (const Eigen::Vector3f& a : albedo) count += (a - color).norm() < 1e-6;
    EXPECT_GT(count, 20) << color.transpose();
  }
  int hair = 0;
  for (const Eigen::Vector3f& a : albedo) {
    hair += a.x() < 0.25f && a.x() > 0.19f && a.z() < 0.08f;
  }
  EXPECT_GT(hair, 20);
}

// Colour images: aligned with the depth (same size), the background outside
// the person, several albedo colours on it; seq.flags names the folder, and
// the unseen motion's frames have colour images too.
TEST(SyntheticSequence, WritesColourImagesOfTheAlbedo) {
  SyntheticSequenceOptions options = SmallClothedOptions();
  options.write_color = true;
  const std::string dir = MakeTestDir();
  WriteSyntheticSequence(Body(), options, dir);
  EXPECT_TRUE(
      std::filesystem::exists(JoinPath(dir, "gt/test_color/000001.png")));
  SequenceOptions sequence_options;
  sequence_options.depth_dir = JoinPath(dir, "depth");
  sequence_options.color_dir = JoinPath(dir, "color");
  sequence_options.intrinsics_path = JoinPath(dir, "intrinsics.json");
  const Sequence sequence = OpenSequence(sequence_options);
  ASSERT_EQ(sequence.frames.size(), 2u);
  EXPECT_EQ(sequence.frames[1].color_path, JoinPath(dir, "color/000001.png"));
  EXPECT_NE(
      ReadFileToString(JoinPath(dir, "seq.flags")).find("--color_dir=color\n"),
      std::string::npos);

  const Image<uint8_t> color =
      ReadColorImage(JoinPath(dir, "color/000001.png"));
  const Image<uint8_t> mask = ReadMaskPng(JoinPath(dir, "mask/000001.png"));
  ASSERT_EQ(color.width, options.camera.width);
  ASSERT_EQ(color.height, options.camera.height);
  int background = 0, outside = 0, inside = 0, navy = 0, red = 0, skin = 0;
  for (int y = 0; y < color.height; ++y) {
    for (int x = 0; x < color.width; ++x) {
      const Eigen::Vector3f rgb(
          color.at(x, y, 0), color.at(x, y, 1), color.at(x, y, 2));
      if (mask.at(x, y) == 0) {
        ++outside;
        background += (rgb - 255.0f * options.color_background).norm() < 1.0f;
        continue;
      }
      ++inside;
      navy += (rgb - 255.0f * Eigen::Vector3f(0.12f, 0.17f, 0.45f)).norm() < 3;
      red += (rgb - 255.0f * Eigen::Vector3f(0.66f, 0.10f, 0.12f)).norm() < 3;
      skin += (rgb - 255.0f * Eigen::Vector3f(0.87f, 0.67f, 0.55f)).norm() < 3;
    }
  }
  EXPECT_GT(inside, 1000);
  EXPECT_GT(background, 0.99 * outside);
  EXPECT_GT(navy, 0.03 * inside);
  EXPECT_GT(red, 0.03 * inside);
  EXPECT_GT(skin, 0.03 * inside);
}

SyntheticSequenceOptions TinyNakedOptions() {
  SyntheticSequenceOptions options;
  options.num_frames = 3;
  options.subject = ClothedSubjectPreset("naked");
  options.noise = SensorNoisePreset("clean");
  options.camera = CameraIntrinsics{80, 72, 63.0, 63.0, 39.5, 35.5};
  options.write_gt_meshes = false;
  return options;
}

TEST(SyntheticSequence, EmptyFramesHaveNoPersonAndJointsInViewAreWritten) {
  SyntheticSequenceOptions options = TinyNakedOptions();
  options.empty_frames = {1};
  options.write_gt_joints = true;
  const std::string dir = MakeTestDir();
  WriteSyntheticSequence(Body(), options, dir);
  for (int frame = 0; frame < 3; ++frame) {
    const std::string name = StrCat("00000", frame, ".png");
    const Image<uint16_t> depth = ReadDepthPng(JoinPath(dir, "depth/" + name));
    const Image<uint8_t> mask = ReadMaskPng(JoinPath(dir, "mask/" + name));
    ASSERT_EQ(depth.width, 80);
    int person = 0, masked = 0;
    for (uint16_t d : depth.pixels) person += d > 0;
    for (uint8_t m : mask.pixels) masked += m > 0;
    if (frame == 1) {
      EXPECT_EQ(person, 0);
      EXPECT_EQ(masked, 0);
    } else {
      EXPECT_GT(person, 200) << frame;
      EXPECT_GT(masked, 200) << frame;
    }
  }
  // The poses of the empty frame are written like any other.
  EXPECT_EQ(ReadPoseSequence(JoinPath(dir, "gt_poses.npz")).num_frames(), 3);
  EXPECT_EQ(ReadPoseSequence(JoinPath(dir, "init_poses.npz")).num_frames(), 3);
  const std::string flags = ReadFileToString(JoinPath(dir, "seq.flags"));
  EXPECT_NE(flags.find("frames without the person: 1"), std::string::npos);
  // The comment names the presets the options came from.
  EXPECT_NE(flags.find("subject 'naked', noise 'clean'"), std::string::npos)
      << flags;
  // gt/joints_in_view.npz without the meshes: every joint in view but in the
  // empty frame, and the joints where the body's kinematics put them.
  EXPECT_FALSE(std::filesystem::exists(JoinPath(dir, "gt/train")));
  EXPECT_FALSE(std::filesystem::exists(JoinPath(dir, "gt/body.npz")));
  const NpzArchive joints = ReadNpz(JoinPath(dir, "gt/joints_in_view.npz"));
  const NpyArray& in_view = joints.at("in_view");
  EXPECT_EQ(in_view.dtype, "|u1");
  ASSERT_EQ(in_view.shape, std::vector<int64_t>({3, kNumJoints}));
  for (int frame = 0; frame < 3; ++frame) {
    for (int j = 0; j < kNumJoints; ++j) {
      EXPECT_EQ(in_view.values[frame * kNumJoints + j], frame == 1 ? 0 : 1);
    }
  }
  const NpyArray& positions = joints.at("joints");
  ASSERT_EQ(positions.shape, std::vector<int64_t>({3, kNumJoints, 3}));
  const std::vector<std::array<Eigen::Vector3d, kNumJoints>> expected =
      PosedJointPositions(BodyPoser(Body(), Eigen::VectorXd()),
                          MakeProceduralMotion("walk", 3, 90.0));
  for (int frame = 0; frame < 3; ++frame) {
    for (int j = 0; j < kNumJoints; ++j) {
      for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR(positions.values[(frame * kNumJoints + j) * 3 + k],
                    expected[frame][j][k],
                    1e-12);
      }
    }
  }
  // The head of a walking body is higher than its pelvis.
  EXPECT_GT(expected[0][kHead].y(), expected[0][kPelvis].y() + 0.4);

  options.empty_frames = {3};  // Not a frame.
  const std::string bad_dir = JoinPath(MakeTestDir(), "out");
  EXPECT_THROW(WriteSyntheticSequence(Body(), options, bad_dir), InputError);
  EXPECT_FALSE(std::filesystem::exists(bad_dir));
}

TEST(SyntheticSequence, ScaledBodyIsTheGroundTruthAndIsWritten) {
  SyntheticSequenceOptions options = TinyNakedOptions();
  options.num_frames = 2;
  options.camera = kSmallCamera;
  options.betas = RandomBetas(10, 2.5, 4);
  options.proportions.leg_scale = 1.1;
  options.proportions.arm_scale = 0.92;
  const std::string dir = MakeTestDir();
  WriteSyntheticSequence(Body(), options, dir);
  const BodyModel truth_body = ReadBodyModel(JoinPath(dir, "gt/body.npz"));
  const PoseSequence truth = ReadPoseSequence(JoinPath(dir, "gt_poses.npz"));
  EXPECT_EQ(truth.betas, options.betas);
  EXPECT_NE(ReadFileToString(JoinPath(dir, "seq.flags")).find("gt/body.npz"),
            std::string::npos);
  // The depth lies on the scaled body with the written betas, not on the
  // input model's body.
  const BodyPoser scaled_poser(truth_body, truth.betas);
  const BodyPoser original_poser(Body(), truth.betas);
  const MeshDistanceField scaled(
      scaled_poser.PosedMesh(truth.poses[1], truth.translations[1]));
  const MeshDistanceField original(
      original_poser.PosedMesh(truth.poses[1], truth.translations[1]));
  const Image<uint16_t> depth = ReadDepthPng(JoinPath(dir, "depth/000001.png"));
  const Eigen::Isometry3d world_from_cam =
      SyntheticCamFromWorld(options).inverse();
  double max_scaled = 0, max_original = 0;
  for (int y = 0; y < depth.height; ++y) {
    for (int x = 0; x < depth.width; ++x) {
      if (depth.at(x, y) == 0) continue;
      const Eigen::Vector3d point =
          world_from_cam *
          options.camera.BackProject(x, y, depth.at(x, y) * 0.001);
      max_scaled = std::max(max_scaled, scaled.ClosestPoint(point).distance);
      max_original =
          std::max(max_original, original.ClosestPoint(point).distance);
    }
  }
  EXPECT_LT(max_scaled, 2e-3);
  EXPECT_GT(max_original, 0.03);
  // MPJPE ground truth from gt/body.npz: the scaled legs are 10 % longer.
  const std::vector<std::array<Eigen::Vector3d, kNumJoints>> joints =
      PosedJointPositions(scaled_poser, truth);
  const std::vector<std::array<Eigen::Vector3d, kNumJoints>> unscaled =
      PosedJointPositions(original_poser, truth);
  EXPECT_NEAR((joints[0][kLeftAnkle] - joints[0][kLeftHip]).norm() /
                  (unscaled[0][kLeftAnkle] - unscaled[0][kLeftHip]).norm(),
              1.1,
              0.01);
}

TEST(SyntheticSequence, UnknownMotionWritesNothing) {
  SyntheticSequenceOptions options;
  options.motion = "moonwalk";
  const std::string dir = JoinPath(MakeTestDir(), "out");
  EXPECT_THROW(WriteSyntheticSequence(Body(), options, dir), InputError);
  EXPECT_FALSE(std::filesystem::exists(JoinPath(dir, "seq.flags")));
}

TEST(SyntheticSequence, TestMotionMustDifferFromTheTrainingMotion) {
  SyntheticSequenceOptions options = SmallClothedOptions();
  options.test_motion = options.motion;
  const std::string dir = JoinPath(MakeTestDir(), "out");
  EXPECT_THROW(WriteSyntheticSequence(Body(), options, dir), InputError);
  EXPECT_FALSE(std::filesystem::exists(JoinPath(dir, "seq.flags")));
}

}  // namespace
}  // namespace pina
