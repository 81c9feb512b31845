// examples/track_pose end to end: a depth frame rendered from a known avatar
// in a known walking pose is tracked from that pose perturbed by 10 degrees on
// ten joints and 5 cm of translation, and must come back to within 1 degree
// per perturbed joint and 5 mm.
//
// The avatar is a short pretraining of small networks on the default body. It
// need not be accurate: the frame is rendered from the avatar itself (its
// canonical zero level set, skinned forward by its own skinning network), so
// the true pose is a minimum of the residuals. Its shape network is not
// conditioned on the pose: pretraining sees the canonical pose only, so the
// conditioning would change the shape arbitrarily with the tracked pose.
#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "cost_functions/deformed_sdf_terms.h"
#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/default_body.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/deform/canonical_skeleton.h"
#include "pina_ceres/deform/forward_skinning.h"
#include "pina_ceres/deform/network_skinning_field.h"
#include "pina_ceres/fit/avatar.h"
#include "pina_ceres/fit/pretrain.h"
#include "pina_ceres/geometry/depth_renderer.h"
#include "pina_ceres/io/image_io.h"
#include "pina_ceres/synth/synthetic_sequence.h"
#include "pina_ceres/util/file.h"
#include "pina_ceres/util/math.h"
#include "tests/test_util.h"

#ifndef TRACK_POSE_BINARY
#error "TRACK_POSE_BINARY must name the track_pose executable"
#endif

namespace pina {
namespace {

using Clock = std::chrono::steady_clock;
double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

Eigen::Matrix3d Rotation(const Eigen::Vector3d& axis_angle) {
  const double angle = axis_angle.norm();
  if (angle == 0) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, axis_angle / angle).toRotationMatrix();
}
Eigen::Vector3d AxisAngle(const Eigen::Matrix3d& rotation) {
  const Eigen::AngleAxisd angle_axis(rotation);
  return angle_axis.angle() * angle_axis.axis();
}
// Angle between joint `joint`'s rotations in two poses, in degrees.
double JointErrorDegrees(const PoseVector& a, const PoseVector& b, int joint) {
  return Eigen::AngleAxisd(Rotation(a.segment<3>(3 * joint)).transpose() *
                           Rotation(b.segment<3>(3 * joint)))
             .angle() /
         kDegree;
}

// The perturbed joints: the body's yaw (about the world's vertical), and hips,
// knees, spine, shoulders and elbows, each turned about a world axis across
// its bone (`axis` without its component along the bone): a twist about the
// bone would hardly move a limb's surface, so no depth frame could recover it.
// x flexes legs, spine and elbows forward, z swings in the frontal plane.
struct Perturbation {
  int joint;
  int child;  // The bone runs from `joint` to `child`; -1 for the root.
  Eigen::Vector3d axis;
};
const std::vector<Perturbation>& Perturbations() {
  static const std::vector<Perturbation> perturbations = {
      {0, -1, Eigen::Vector3d::UnitY()},
      {1, 4, Eigen::Vector3d::UnitX()},
      {2, 5, Eigen::Vector3d::UnitZ()},
      {3, 6, Eigen::Vector3d::UnitX()},
      {4, 7, Eigen::Vector3d::UnitX()},
      {5, 8, Eigen::Vector3d::UnitX()},
      {16, 18, Eigen::Vector3d::UnitZ()},
      {17, 19, Eigen::Vector3d::UnitX()},
      {18, 20, Eigen::Vector3d::UnitZ()},
      {19, 21, Eigen::Vector3d::UnitX()},
  };
  return perturbations;
}

// `pose` with every perturbed joint turned by `degrees`.
PoseVector PerturbPose(const BodyPoser& poser,
                       const PoseVector& pose,
                       double degrees) {
  BoneTransforms<double> bones;
  poser.PoseVertices(pose, Eigen::Vector3d::Zero(), &bones);
  const auto joint_position = [&](int j) -> Eigen::Vector3d {
    return bones[j].leftCols<3>() * poser.rest_joints().row(j).transpose() +
           bones[j].col(3);
  };
  PoseVector perturbed = pose;
  for (const Perturbation& p : Perturbations()) {
    Eigen::Vector3d axis = p.axis;  // World frame.
    Eigen::Matrix3d parent = Eigen::Matrix3d::Identity();
    if (p.child >= 0) {
      const Eigen::Vector3d bone =
          (joint_position(p.child) - joint_position(p.joint)).normalized();
      axis = (axis - axis.dot(bone) * bone).normalized();
      parent = bones[kSmplParents[p.joint]].leftCols<3>();
    }
    // Local rotations act in the parent's frame: R_parent R_noise R_local
    // turns the bone about R_parent axis_local = axis.
    const Eigen::Vector3d local_axis = parent.transpose() * axis;
    perturbed.segment<3>(3 * p.joint) =
        AxisAngle(Rotation(degrees * kDegree * local_axis) *
                  Rotation(pose.segment<3>(3 * p.joint)));
  }
  return perturbed;
}

ToolRun RunTrackPose(const std::string& dir, const std::string& arguments) {
  return RunTool(TRACK_POSE_BINARY, dir, arguments);
}

class TrackPoseTest : public ::testing::Test {
 protected:
  // Writes avatar.avatar, depth.png, mask.png, camera.json and init.npz (row 0
  // the true pose, row 1 the perturbed one) into a fresh folder, once.
  static void SetUpTestSuite() {
    const Clock::time_point start = Clock::now();
    // Not MakeTestDir(): there is no current test in SetUpTestSuite. One per
    // process, so that builds running the test at once do not collide.
    dir_ = new std::string(
        (std::filesystem::temp_directory_path() /
         ("pina_test_TrackPoseTest_" + std::to_string(getpid())))
            .string());
    std::filesystem::remove_all(*dir_);
    std::filesystem::create_directories(*dir_);
    const BodyModel body = MakeDefaultBody();

    // A known avatar: a short pretraining of small networks.
    Avatar initial;
    initial.shape_options.hidden_widths = {32, 32, 32};
    initial.shape_options.skip_layers = {};
    initial.shape_options.num_frequencies = 4;
    initial.shape_options.pose_conditioning = false;
    initial.skinning_options.hidden_widths = {32, 32, 32};
    PretrainOptions pretrain;
    pretrain.num_near_surface_points = 1500;
    pretrain.num_uniform_points = 500;
    pretrain.num_eikonal_points = 500;
    pretrain.num_skinning_points = 1000;
    pretrain.num_evaluation_points = 200;
    pretrain.max_iterations = 200;
    pretrain.time_limit_seconds = 1e6;  // The iteration count decides.
    const PretrainResult pretrained = PretrainAvatar(body, initial, pretrain);
    const Avatar& avatar = pretrained.avatar;
    pretrain_errors_ = pretrained.final_errors;
    WriteAvatar(JoinPath(*dir_, "avatar.avatar"), avatar);
    pretrain_seconds_ = SecondsSince(start);

    // The true pose: a walking frame, turned 16 degrees from the camera.
    const PoseSequence walk = MakeProceduralMotion("walk", 20, 60.0);
    truth_pose_ = walk.poses[5];
    truth_translation_ = walk.translations[5];
    const BodyPoser poser(body, avatar.betas);
    init_pose_ = PerturbPose(poser, truth_pose_, 10.0);
    init_translation_ =
        truth_translation_ + 0.05 * Eigen::Vector3d(0.6, -0.48, 0.64);

    // The avatar's surface in the true pose: its canonical zero level set,
    // skinned forward by its skinning network. 256 samples along the box's
    // height (8 mm) keep the mesh's chords within ~0.1 mm of the zero set:
    // coarser meshes bias the pose of thin limbs by tenths of a degree.
    const TriangleMesh canonical_body =
        CanonicalBodyMesh(body, avatar.betas, avatar.canonical_pose);
    Eigen::Vector3d box_min, box_max;
    canonical_body.BoundingBox(&box_min, &box_max);
    const Eigen::Vector3d padding = Eigen::Vector3d::Constant(0.05);
    TriangleMesh mesh =
        ExtractCanonicalMesh(avatar, box_min - padding, box_max + padding, 256);
    const CanonicalSkeleton skeleton(poser, avatar.canonical_pose);
    const SkinningNetwork skinning(avatar.skinning_options);
    const NetworkSkinningField field(skinning,
                                     avatar.skinning_parameters.data());
    const FieldSkinning skin(field,
                             skeleton.Bones(truth_pose_, truth_translation_));
    Eigen::Matrix3Xd canonical(3, mesh.num_vertices());
    for (int v = 0; v < mesh.num_vertices(); ++v) {
      canonical.col(v) = mesh.vertices[v];
    }
    const Eigen::Matrix3Xd posed = skin.Deform(canonical);
    for (int v = 0; v < mesh.num_vertices(); ++v) {
      mesh.vertices[v] = posed.col(v);
    }

    // Rendered as pina_synth does: 320 x 288, 2.5 m away, 1 mm depth units.
    const SyntheticSequenceOptions synthetic;
    const CameraIntrinsics& camera = synthetic.camera;
    const Eigen::Isometry3d cam_from_world = SyntheticCamFromWorld(synthetic);
    const DepthRender render = RenderDepth(mesh, camera, cam_from_world);
    const Image<uint16_t> depth = DepthToImage(render);
    WriteDepthPng(JoinPath(*dir_, "depth.png"), depth);
    WritePng(JoinPath(*dir_, "mask.png"), DepthMask(render));
    std::ofstream(JoinPath(*dir_, "camera.json"))
        << "{\"width\": " << camera.width << ", \"height\": " << camera.height
        << ", \"fx\": " << camera.fx << ", \"fy\": " << camera.fy
        << ", \"cx\": " << camera.cx << ", \"cy\": " << camera.cy << "}\n";
    PoseSequence init;
    init.poses = {truth_pose_, init_pose_};
    init.translations = {truth_translation_, init_translation_};
    init.betas = avatar.betas;
    WritePoseSequence(JoinPath(*dir_, "init.npz"), init);

    // What PINA sees of the frame at the true pose: the signed distance of
    // every back-projected pixel (the rendered mesh is the avatar's surface
    // only where the skinning is one to one and the search finds the root).
    std::vector<Eigen::Vector3d> points;
    for (int y = 0; y < depth.height; ++y) {
      for (int x = 0; x < depth.width; ++x) {
        if (depth.at(x, y) == 0) continue;
        points.push_back(cam_from_world.inverse() *
                         camera.BackProject(x, y, 1e-3 * depth.at(x, y)));
      }
    }
    const ShapeNetwork shape(avatar.shape_options);
    DeformedAvatarModel model;
    model.shape = &shape;
    model.skinning = &skinning;
    model.skeleton = &skeleton;
    const Eigen::Vector3d margin = Eigen::Vector3d::Constant(0.1);
    model.search.canonical_box =  // As track_pose.
        Eigen::AlignedBox3d(box_min - margin, box_max + margin);
    Eigen::Matrix3Xd point_matrix(3, points.size());
    for (size_t i = 0; i < points.size(); ++i) point_matrix.col(i) = points[i];
    const OnSurfaceSdfTerm on_surface(model, point_matrix, 1.0);
    std::vector<double> shape_weights = avatar.shape_parameters;
    std::vector<double> skinning_weights = avatar.skinning_parameters;
    PoseVector pose = truth_pose_;
    Eigen::Vector3d translation = truth_translation_;
    const std::vector<double*> blocks = {shape_weights.data(),
                                         skinning_weights.data(),
                                         pose.data(),
                                         translation.data()};
    std::vector<double> sdf(points.size());
    on_surface.Evaluate(blocks.data(),
                        0,
                        on_surface.num_samples(),
                        sdf.data(),
                        nullptr,
                        nullptr);
    num_pixels_ = static_cast<int>(points.size());
    num_off_surface_ = on_surface.num_without_root();
    for (double value : sdf) num_off_surface_ += std::abs(value) > 0.003;
    setup_seconds_ = SecondsSince(start);
  }
  static void TearDownTestSuite() {
    std::error_code ignored;
    std::filesystem::remove_all(*dir_, ignored);
    delete dir_;
    dir_ = nullptr;
  }

  static std::string* dir_;
  static PoseVector truth_pose_, init_pose_;
  static Eigen::Vector3d truth_translation_, init_translation_;
  static int num_pixels_, num_off_surface_;
  static double pretrain_seconds_, setup_seconds_;
  static PretrainErrors pretrain_errors_;
};

std::string* TrackPoseTest::dir_ = nullptr;
PoseVector TrackPoseTest::truth_pose_, TrackPoseTest::init_pose_;
Eigen::Vector3d TrackPoseTest::truth_translation_,
    TrackPoseTest::init_translation_;
int TrackPoseTest::num_pixels_ = 0, TrackPoseTest::num_off_surface_ = 0;
double TrackPoseTest::pretrain_seconds_ = 0, TrackPoseTest::setup_seconds_ = 0;
PretrainErrors TrackPoseTest::pretrain_errors_;

TEST_F(TrackPoseTest, RecoversAPerturbedPose) {
  // The frame must show the body and be (nearly all) the avatar's surface.
  ASSERT_GT(num_pixels_, 3000);
  EXPECT_LT(num_off_surface_, 0.02 * num_pixels_);
  const Clock::time_point start = Clock::now();
  const ToolRun run =
      RunTrackPose(*dir_,
                   "--avatar=avatar.avatar --depth=depth.png --mask=mask.png "
                   "--intrinsics=camera.json --init_poses=init.npz --frame=1 "
                   "--output=tracked.npz");
  const double track_seconds = SecondsSince(start);
  ASSERT_EQ(run.exit_status, 0) << run.err;

  const PoseSequence tracked = ReadPoseSequence(JoinPath(*dir_, "tracked.npz"));
  ASSERT_EQ(tracked.num_frames(), 1);
  EXPECT_NEAR((init_translation_ - truth_translation_).norm(), 0.05, 1e-9);
  const double translation_error =
      (tracked.translations[0] - truth_translation_).norm();
  EXPECT_LE(translation_error, 0.005);
  double max_error = 0;
  for (const Perturbation& p : Perturbations()) {
    EXPECT_NEAR(
        JointErrorDegrees(init_pose_, truth_pose_, p.joint), 10.0, 1e-6);
    const double error =
        JointErrorDegrees(tracked.poses[0], truth_pose_, p.joint);
    EXPECT_LE(error, 1.0) << kJointNames[p.joint];
    max_error = std::max(max_error, error);
  }
  std::printf(
      "setup %.1f s (pretraining %.1f s: SDF RMS %.1f mm, skinning L1 %.3f), "
      "%d pixels (%d off the avatar's surface); tracking %.1f s\n",
      setup_seconds_,
      pretrain_seconds_,
      1000 * pretrain_errors_.near_surface_sdf_rms,
      pretrain_errors_.skinning_l1,
      num_pixels_,
      num_off_surface_,
      track_seconds);
  std::printf(
      "translation error %.2f mm (from 50 mm); perturbed joints: max %.3f "
      "deg (from 10 deg)\nall joints (deg):",
      1000 * translation_error,
      max_error);
  for (int joint = 0; joint < kNumJoints; ++joint) {
    std::printf(" %s %.2f",
                kJointNames[joint],
                JointErrorDegrees(tracked.poses[0], truth_pose_, joint));
  }
  std::printf("\n");
}

// A frame the pose file does not have: exit status 1 with the reason, and no
// output.
TEST_F(TrackPoseTest, RejectsAFrameOutsideThePoseFile) {
  const ToolRun run = RunTrackPose(
      *dir_,
      "--avatar=avatar.avatar --depth=depth.png --intrinsics=camera.json "
      "--init_poses=init.npz --frame=2 --output=bad.npz");
  EXPECT_EQ(run.exit_status, 1);
  EXPECT_NE(run.err.find("init.npz: --frame=2 but the file has 2 poses"),
            std::string::npos)
      << run.err;
  EXPECT_FALSE(std::filesystem::exists(JoinPath(*dir_, "bad.npz")));
}

}  // namespace
}  // namespace pina
