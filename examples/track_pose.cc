// track_pose: tracks the body pose of one depth frame with a learned avatar
// held fixed. It shows how to embed PINA's residuals in a ceres::Problem of
// one's own: the avatar's networks are parameter blocks held constant, the
// frame's pose and translation are the variables, and every observed depth
// point adds one on-surface residual SDF(x) (PINA eq. 9). Any other residual a
// pipeline has (priors, keypoints, other sensors) can join the same problem.
//
//   track_pose --avatar=A.avatar --depth=frame.png --intrinsics=camera.json
//       --init_poses=poses.npz [--frame=0] [--mask=mask.png]
//       --output=tracked.npz
//
// The poses (.npz: poses (N, 72), trans (N, 3)) are in world coordinates;
// --cam_from_world gives the camera (default: the camera pina_synth renders
// with, so this runs on pina_synth's sequences as they are).
#include <ceres/ceres.h>
#include <gflags/gflags.h>
#include <glog/logging.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "cost_functions/deformed_sdf_terms.h"
#include "cost_functions/pose_residuals.h"
#include "cost_functions/residual_term_cost_function.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/data/rgbd_frame.h"
#include "pina_ceres/data/sequence.h"
#include "pina_ceres/data/sequence_flags.h"
#include "pina_ceres/fit/avatar.h"
#include "pina_ceres/fit/avatar_mesh.h"
#include "pina_ceres/fit/pretrain.h"
#include "pina_ceres/synth/synthetic_sequence.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/parallel.h"
#include "pina_ceres/util/tool_main.h"

DEFINE_string(avatar, "", "The avatar (.avatar, e.g. from pina_pretrain).");
DEFINE_string(depth, "", "16-bit depth PNG of the frame.");
DEFINE_string(mask, "", "Optional person mask PNG (nonzero = person).");
DEFINE_int32(frame, 0, "Row of --init_poses to start from.");
DEFINE_string(output, "", "Where to write the tracked pose (.npz, one row).");
DEFINE_double(camera_distance, 2.5, "pina_synth's --camera_distance (m).");
DEFINE_string(fixed_joints,
              "7,8,10,11,12,13,14,15,20,21,22,23",
              "Joints (SMPL indices) held at their initial rotation. Default: "
              "ankles, feet, neck, collars, head, wrists and hands, which a "
              "depth frame barely constrains (a few dozen pixels each; a "
              "collar trades off against its shoulder).");
DEFINE_double(prior_weight,
              0.2,
              "Weight (per radian) of the prior towards the initial pose in "
              "the first solve; 0: PINA's residuals only.");
DEFINE_bool(keep_prior,
            false,
            "Keep the prior in the final solve too: for noisy depth or an "
            "avatar that is not quite the subject, where PINA's residuals "
            "alone pull weakly seen joints astray.");
DEFINE_int32(max_points, 2000, "Depth points used at most (evenly spread).");
DEFINE_double(loss_scale,
              0.01,
              "SoftLOne loss scale (m): PINA's L1 beyond it, quadratic below.");
DEFINE_bool(search_grid,
            true,
            "Search correspondences on a voxel grid sampled from the skinning "
            "network, then Newton-refine them on the network (the roots and "
            "derivatives stay the network's; ~10x faster).");
DEFINE_int32(max_iterations, 50, "Levenberg-Marquardt iterations at most.");
// Shared with the sequence tools (defined in pina_ceres/data).
DECLARE_string(intrinsics);
DECLARE_string(init_poses);
DECLARE_double(depth_scale);

namespace pina {
namespace {

std::vector<double> ParseNumbers(const std::string& flag,
                                 const std::string& text) {
  std::vector<double> values;
  std::stringstream stream(text);
  for (std::string item; std::getline(stream, item, ',');) {
    char* end = nullptr;
    values.push_back(std::strtod(item.c_str(), &end));
    PINA_INPUT_CHECK(!item.empty() && *end == '\0',
                     "--",
                     flag,
                     ": '",
                     item,
                     "' is not a number");
  }
  return values;
}

// --cam_from_world (shared with the sequence tools), or pina_synth's camera
// at --camera_distance.
Eigen::Isometry3d CamFromWorld() {
  SyntheticSequenceOptions synthetic;
  synthetic.camera_distance = FLAGS_camera_distance;
  Eigen::Isometry3d cam_from_world = SyntheticCamFromWorld(synthetic);
  CamFromWorldFromFlags(&cam_from_world);
  return cam_from_world;
}

int Run() {
  PINA_INPUT_CHECK(!FLAGS_avatar.empty() && !FLAGS_depth.empty() &&
                       !FLAGS_intrinsics.empty() && !FLAGS_init_poses.empty() &&
                       !FLAGS_output.empty(),
                   "--avatar, --depth, --intrinsics, --init_poses and --output "
                   "are required");
  PINA_INPUT_CHECK(FLAGS_max_points > 0, "--max_points must be positive");
  // The variables: the pose of the frame, from its initial estimate.
  const PoseSequence initial = ReadPoseSequence(FLAGS_init_poses);
  PINA_INPUT_CHECK(FLAGS_frame >= 0 && FLAGS_frame < initial.num_frames(),
                   FLAGS_init_poses,
                   ": --frame=",
                   FLAGS_frame,
                   " but the file has ",
                   initial.num_frames(),
                   " poses");
  PoseVector pose = initial.poses[FLAGS_frame];
  Eigen::Vector3d translation = initial.translations[FLAGS_frame];
  std::vector<int> fixed_pose_values;  // Indices into the 72 pose values.
  for (double joint : ParseNumbers("fixed_joints", FLAGS_fixed_joints)) {
    PINA_INPUT_CHECK(
        joint == std::floor(joint) && joint >= 0 && joint < kNumJoints,
        "--fixed_joints: ",
        joint,
        " is not a joint index 0..23");
    for (int k = 0; k < 3; ++k) {
      fixed_pose_values.push_back(3 * static_cast<int>(joint) + k);
    }
  }

  // The avatar: networks, weights, and the body it was learned on.
  const Avatar avatar = ReadAvatar(FLAGS_avatar);
  const BodyModel body = LoadBodyModelOrDefault(avatar.body_model);
  const BodyPoser poser(body, avatar.betas);
  const CanonicalSkeleton skeleton(poser, avatar.canonical_pose);
  const ShapeNetwork shape(avatar.shape_options);
  const SkinningNetwork skinning(avatar.skinning_options);
  // Ceres parameter blocks must be mutable, even those held constant.
  std::vector<double> shape_weights = avatar.shape_parameters;
  std::vector<double> skinning_weights = avatar.skinning_parameters;

  // The frame: depth back-projected (camera frame), thinned, moved to world.
  const CameraIntrinsics camera = ReadIntrinsicsJson(FLAGS_intrinsics);
  DepthConversion conversion;
  conversion.depth_scale = FLAGS_depth_scale;
  const BackProjectedDepth depth =
      LoadRgbdPoints(FLAGS_depth, FLAGS_mask, camera, conversion);
  const Eigen::Isometry3d world_from_cam = CamFromWorld().inverse();
  const int num_points = static_cast<int>(depth.points.size());
  const int stride = (num_points + FLAGS_max_points - 1) / FLAGS_max_points;
  Eigen::Matrix3Xd points(3, (num_points + stride - 1) / stride);
  for (int i = 0; i < points.cols(); ++i) {
    points.col(i) = world_from_cam * depth.points[i * stride];
  }

  // PINA's on-surface term: one sample per depth point. The correspondence
  // search drops Broyden iterates that leave the canonical body's box; it gets
  // 10 cm of margin (scaling the box by 1.2 would leave 3 cm in the body's
  // thin direction, where iterates wander on their way to a root).
  DeformedAvatarModel model;
  model.shape = &shape;
  model.skinning = &skinning;
  model.skeleton = &skeleton;
  model.search.canonical_box = CanonicalAvatarBox(avatar, body, 0.1);
  if (FLAGS_search_grid) {
    // The networks are constant here, so the grid is sampled once.
    model.search_grid =
        std::make_shared<NetworkSkinningGridCache>(model.search.canonical_box);
    model.newton_steps = 4;
  }
  const OnSurfaceSdfTerm on_surface(model, points, /*weight=*/1.0);

  // The embedding. A ResidualTermCache evaluates all samples of the term in
  // one batched call whenever Ceres moves to a new point (it is a Ceres
  // EvaluationCallback); each residual block then only copies its sample's
  // residual and Jacobian rows. It must outlive the problem.
  ResidualTermCache cache;
  ceres::Problem::Options problem_options;
  problem_options.evaluation_callback = &cache;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  // The term's blocks, in its order: shape, skinning, pose, translation.
  const std::vector<double*> blocks = {shape_weights.data(),
                                       skinning_weights.data(),
                                       pose.data(),
                                       translation.data()};
  const int term = cache.AddTerm(&on_surface, blocks);
  ceres::SoftLOneLoss loss(FLAGS_loss_scale);  // PINA's L1, smoothed.
  for (int s = 0; s < on_surface.num_samples(); ++s) {
    problem.AddResidualBlock(
        new ResidualTermCostFunction(&on_surface, s, &cache, term),
        &loss,
        blocks);
  }
  // Your own residuals share the problem. Here: a weak prior towards the
  // initial pose, because a surface hardly shows a limb's twist about its own
  // axis, and far from the solution such unseen directions drift into wrong
  // minima. It is removed for the final solve (below), so that it does not
  // bias the result towards the initial estimate.
  PoseResidualWeights prior_weights;
  prior_weights.rotation = FLAGS_prior_weight;  // Per radian.
  prior_weights.translation = 0.0;              // The surface fixes it.
  const ceres::ResidualBlockId prior =
      FLAGS_prior_weight > 0
          ? problem.AddResidualBlock(
                new InitialPoseCost(pose, translation, prior_weights),
                nullptr,
                pose.data(),
                translation.data())
          : nullptr;
  // The avatar is known: its networks stay fixed, and so do the joints the
  // frame cannot tell; the rest of the pose and the translation move.
  problem.SetParameterBlockConstant(shape_weights.data());
  problem.SetParameterBlockConstant(skinning_weights.data());
  if (!fixed_pose_values.empty()) {
    problem.SetManifold(
        pose.data(),
        new ceres::SubsetManifold(kNumPoseParameters, fixed_pose_values));
  }
  cache.SetProblem(&problem);  // No Jacobians for the constant blocks.

  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;  // At most 75 variables.
  options.max_num_iterations = FLAGS_max_iterations;
  options.num_threads = NumThreads();
  options.minimizer_progress_to_stdout = VLOG_IS_ON(1);  // --v=1.
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  LOG(INFO) << (prior ? "with the prior: " : "") << summary.BriefReport();
  if (prior != nullptr && !FLAGS_keep_prior && summary.IsSolutionUsable()) {
    problem.RemoveResidualBlock(prior);  // PINA's residuals alone, from here.
    ceres::Solve(options, &problem, &summary);
    LOG(INFO) << "without: " << summary.BriefReport();
  }
  PINA_INPUT_CHECK(
      summary.IsSolutionUsable(), "tracking failed: ", summary.message);

  // The term can be evaluated outside Ceres too: all samples at the solution.
  Eigen::VectorXd sdf(on_surface.num_samples());
  on_surface.Evaluate(
      blocks.data(), 0, on_surface.num_samples(), sdf.data(), nullptr, nullptr);
  LOG(INFO) << points.cols() << " of " << num_points << " depth points, "
            << on_surface.num_without_root()
            << " without a correspondence; RMS distance to the surface "
            << 1000 * std::sqrt(sdf.squaredNorm() / sdf.size()) << " mm";

  PoseSequence tracked;
  tracked.poses = {pose};
  tracked.translations = {translation};
  tracked.betas = avatar.betas;
  WritePoseSequence(FLAGS_output, tracked);
  LOG(INFO) << "wrote " << FLAGS_output;
  return 0;
}

}  // namespace
}  // namespace pina

int main(int argc, char** argv) {
  return pina::RunTool(
      argc,
      argv,
      "Tracks the body pose of one depth frame with a learned avatar held "
      "fixed: PINA's on-surface residuals in a ceres::Problem of one's own, "
      "the frame's pose and translation as the variables (starting from row "
      "--frame of --init_poses, world coordinates); writes the tracked pose "
      "as a one-frame .npz.\n"
      "\n"
      "Example:\n"
      "  track_pose --avatar=out/demo/fit/fitted.avatar "
      "--depth=data_samples/walk/depth/000005.png "
      "--mask=data_samples/walk/mask/000005.png "
      "--intrinsics=data_samples/walk/intrinsics.json "
      "--init_poses=data_samples/walk/init_poses.npz --frame=5 "
      "--output=out/tracked.npz",
      {"intrinsics", "init_poses", "depth_scale", "cam_from_world"},
      pina::Run);
}
