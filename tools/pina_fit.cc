// pina_fit: PINA on one RGB-D sequence. Stage 1 pretrains the avatar on the
// proxy body (unless --avatar gives one), stage 2 optimises the shape and
// skinning networks and every frame's pose against the depth frames
// (pina_ceres/fit/joint_fit.h).
//
//   pina_fit --flagfile=seq.flags --output_dir=OUT [--avatar=A.avatar]
//            [--init_poses=init_poses.npz] [--time_limit=600]
//
// Initial poses: the sequence's --init_poses; without one, the body is fitted
// to every frame first (pina_init's fitter; written to OUT/init_poses.npz).
// Frames an initial-poses file marks invalid (`valid` = 0) and frames without
// person points (an empty mask, no valid depth) are left out with a warning.
// Writes OUT/fitted.avatar, OUT/poses.npz (the optimised poses of every
// frame, layout of ReadPoseSequence, plus valid and mean_abs_sdf (metres)),
// OUT/canonical.ply (the avatar in canonical space), OUT/meshes/NNNNNN.ply (the
// avatar posed at every --mesh_every-th fitted frame, world coordinates),
// OUT/losses.csv (stage, round, iteration, seconds, loss), OUT/losses.png (its
// loss curves over time), OUT/preview.png (the canonical avatar and four posed
// frames), OUT/frame_errors.csv
// (mean |SDF| of each frame's observed points before and after, millimetres)
// and OUT/pina_fit.log. With colour images (--color_dir, registered by
// --color_intrinsics and --depth_to_color when not aligned with the depth)
// the avatar's colour is fused from the fitted frames after stage 2
// (fit/avatar_color.h): fitted.avatar then holds it, and canonical.ply,
// meshes/ and preview.png are coloured; without them every output is what it
// was before colour. Every input is read and checked before anything is
// written.
#include <gflags/gflags.h>
#include <glog/logging.h>
#include <malloc.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/data/prepared_frame.h"
#include "pina_ceres/data/sequence.h"
#include "pina_ceres/data/sequence_flags.h"
#include "pina_ceres/deform/canonical_skeleton.h"
#include "pina_ceres/fit/avatar.h"
#include "pina_ceres/fit/avatar_color.h"
#include "pina_ceres/fit/avatar_mesh.h"
#include "pina_ceres/fit/joint_fit.h"
#include "pina_ceres/fit/pretrain.h"
#include "pina_ceres/geometry/mesh_preview.h"
#include "pina_ceres/geometry/triangle_mesh.h"
#include "pina_ceres/init/sequence_init.h"
#include "pina_ceres/io/image_io.h"
#include "pina_ceres/io/loss_plot.h"
#include "pina_ceres/synth/synthetic_sequence.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "pina_ceres/util/parallel.h"
#include "pina_ceres/util/tool_main.h"
#include "tools/mise_flags.h"

DEFINE_string(output_dir,
              "",
              "Folder for the avatar, poses, meshes, CSVs and losses.png.");
DEFINE_string(avatar,
              "",
              "A pretrained .avatar (pina_pretrain) to start from; empty: "
              "pretrain here on the initial poses' body shape.");
DEFINE_double(pretrain_time,
              60.0,
              "Seconds of stage-1 pretraining (without --avatar).");
DEFINE_double(time_limit, 600.0, "Seconds of stage 2 (the joint fit).");
DEFINE_int32(surface_points,
             pina::JointFitOptions().surface_points,
             "Observed points per frame and round (on-surface SDF term).");
DEFINE_int32(normal_points,
             pina::JointFitOptions().normal_points,
             "Of those, points with the normal term.");
DEFINE_int32(off_surface_points,
             pina::JointFitOptions().off_surface_points,
             "Off-surface points per frame and round.");
DEFINE_int32(network_iterations,
             pina::JointFitOptions().network_iterations,
             "L-BFGS iterations of the networks per round.");
DEFINE_int32(pose_iterations,
             pina::JointFitOptions().pose_iterations,
             "Levenberg-Marquardt iterations of the poses per round.");
DEFINE_bool(optimize_poses,
            true,
            "Refine the poses (PINA); off: the initial poses are kept.");
DEFINE_int32(init_max_points,
             1000,
             "Observed points per frame for the body fit when no initial "
             "poses are given.");
DEFINE_bool(personal_body,
            true,
            "When pina_fit fits the initial poses itself: fit the subject's "
            "personal body (bone lengths, soft tissue; OUT/body.npz) and use "
            "it as the proxy body.");
DEFINE_string(keypoints_dir,
              "",
              "OpenPose BODY_25 JSON files for that body fit (optional).");
DEFINE_int32(mesh_every,
             1,
             "Write the posed mesh of every n-th fitted frame (0: none).");
DEFINE_uint64(seed, 1, "Random seed.");

namespace pina {
namespace {

// Every selected frame's colour image, decoded and checked against the colour
// camera (an InputError names a bad file); empty without a colour folder.
std::vector<Image<uint8_t>> ReadColorImages(const Sequence& sequence) {
  std::vector<Image<uint8_t>> images;
  if (sequence.options.color_dir.empty()) return images;
  images.resize(sequence.frames.size());
  std::vector<std::string> errors(sequence.frames.size());
  ParallelFor(0, static_cast<int64_t>(images.size()), [&](int64_t f) {
    const std::string& path = sequence.frames[f].color_path;
    try {
      images[f] = ReadColorImage(path);
      CheckColorImageSize(sequence, path, images[f].width, images[f].height);
    } catch (const InputError& error) {
      errors[f] = error.what();
    }
  });
  for (const std::string& error : errors) {
    if (!error.empty()) throw InputError(error);
  }
  return images;
}

// The colour frames of the fitted frames: the colour image with the depth
// and mask it is checked against.
std::vector<ColorFrame> MakeColorFrames(
    const Sequence& sequence,
    const std::vector<int>& fitted_frames,
    std::vector<Image<uint8_t>>* color_images,
    const Eigen::Isometry3d& cam_from_world) {
  std::vector<ColorFrame> frames(fitted_frames.size());
  ParallelFor(0, static_cast<int64_t>(frames.size()), [&](int64_t k) {
    const SequenceFrame& source = sequence.frames[fitted_frames[k]];
    ColorFrame& frame = frames[k];
    frame.color = std::move((*color_images)[fitted_frames[k]]);
    frame.depth = ReadDepthPng(source.depth_path);
    frame.depth_scale = sequence.options.depth.depth_scale;
    if (!source.mask_path.empty()) frame.mask = ReadMaskPng(source.mask_path);
    frame.cam_from_world = cam_from_world;
  });
  return frames;
}

int Run() {
  const SequenceOptions options = SequenceOptionsFromFlags();
  PINA_INPUT_CHECK(!options.output_dir.empty(),
                   "no output folder given (--output_dir)");
  PINA_INPUT_CHECK(FLAGS_time_limit > 0 && FLAGS_pretrain_time > 0,
                   "--time_limit and --pretrain_time must be positive");
  PINA_INPUT_CHECK(FLAGS_surface_points > 0 && FLAGS_normal_points >= 0 &&
                       FLAGS_off_surface_points >= 0 &&
                       FLAGS_init_max_points > 0,
                   "point counts must be positive");
  PINA_INPUT_CHECK(FLAGS_mesh_every >= 0, "--mesh_every must be >= 0");
  // Validated before the fit, used for the outputs after it.
  const MiseOptions mise = MiseOptionsFromFlags();
  const Sequence sequence = OpenSequence(options);
  std::vector<Image<uint8_t>> color_images = ReadColorImages(sequence);
  Eigen::Isometry3d cam_from_world =
      SyntheticCamFromWorld(SyntheticSequenceOptions());
  CamFromWorldFromFlags(&cam_from_world);
  const std::string keypoints_dir = ResolveFlagPath("keypoints_dir");
  if (!keypoints_dir.empty()) {
    RequireDirectory(keypoints_dir, "keypoints folder");
  }
  // Poses from pina_init belong to its personal body (body.npz beside them)
  // unless a body model is given.
  std::string body_model_path = options.body_model_path;
  if (body_model_path.empty()) {
    body_model_path = PersonalBodyOfPoses(options.init_poses_path);
  }
  BodyModel body = LoadBodyModelOrDefault(body_model_path);
  Avatar start_avatar;
  const std::string avatar_path = ResolveFlagPath("avatar");
  if (!avatar_path.empty()) start_avatar = ReadAvatar(avatar_path);
  const std::vector<bool> valid_in_file = ReadInitPosesValidity(sequence);

  // Observations: cleaned points with PCA normals, moved to the world frame.
  // Frames without person points are kept empty and left out below.
  const std::vector<PreparedFrame> prepared =
      PrepareFrames(sequence, {}, EmptyFramePolicy::kKeep);
  const Eigen::Isometry3d world_from_cam = cam_from_world.inverse();
  const int num_frames = static_cast<int>(sequence.frames.size());
  std::vector<FitObservation> observations(num_frames);
  for (int f = 0; f < num_frames; ++f) {
    if (!prepared[f].usable()) continue;
    observations[f] = ObservationInWorld(prepared[f].source_file,
                                         prepared[f].points,
                                         prepared[f].normals,
                                         world_from_cam);
  }
  RequirePersonPoints(sequence, prepared);  // Before any output.

  CreateDirectories(options.output_dir);
  LogToFile(JoinPath(options.output_dir, "pina_fit.log"));
  LOG(INFO) << "pina_fit: " << num_frames << " frames from "
            << options.depth_dir << ", body " << body.source << ", "
            << NumThreads() << " threads";

  // Initial poses: the file's, or the body fitted to every frame.
  PoseSequence initial_poses = sequence.initial_poses;
  std::vector<bool> use = valid_in_file;
  if (initial_poses.num_frames() == 0) {
    LOG(INFO) << "no initial poses given (--init_poses): fitting the body "
                 "to every frame (pina_init)";
    const std::vector<FrameObservation> frames = LoadFrameObservations(
        sequence, cam_from_world, FLAGS_init_max_points, keypoints_dir);
    // With the personal body, the proxy body of both stages is the
    // subject's own (OUT/body.npz, betas 0).
    const std::string personal_path =
        FLAGS_personal_body ? JoinPath(options.output_dir, "body.npz") : "";
    BodyModel fitted_body;
    BodyFitOptions fit_options;
    const ClothingDetection detection = DetectLooseClothing(
        body, fit_options, frames, sequence.camera, cam_from_world, {}, {});
    fit_options.clothing_aware = detection.loose;
    const BodyFitResult fit = FitSequence(body,
                                          fit_options,
                                          frames,
                                          sequence.camera,
                                          cam_from_world,
                                          detection.first_starts,
                                          Eigen::VectorXd(),
                                          personal_path,
                                          &fitted_body);
    initial_poses = fit.poses;
    use = fit.valid;
    const bool personal =
        !personal_path.empty() && std::filesystem::exists(personal_path);
    if (personal) {
      body = fitted_body;
      body_model_path = personal_path;
    }
    WriteInitPoses(
        JoinPath(options.output_dir, "init_poses.npz"), fit, personal);
    const std::string unobserved =
        DescribeUnobservedJoints(fit.observed, fit.valid);
    if (!unobserved.empty()) {
      LOG(INFO) << "joints " << unobserved
                << "; the avatar keeps the proxy body's shape there";
    }
    LOG(INFO) << "body fit: " << fit.total_seconds << " s; wrote "
              << JoinPath(options.output_dir, "init_poses.npz");
  } else {
    const std::vector<std::array<bool, kNumJoints>> observed =
        ReadInitPosesObserved(sequence);
    const std::string unobserved =
        observed.empty() ? std::string()
                         : DescribeUnobservedJoints(observed, valid_in_file);
    if (!unobserved.empty()) {
      LOG(INFO) << "joints " << unobserved << " (" << options.init_poses_path
                << "); the avatar keeps the proxy body's shape there";
    }
  }
  // Frames with person points and a valid initial pose (a warning for each
  // one left out).
  const FitFrameSelection selection =
      SelectFramesToFit(sequence, use, prepared);
  use = selection.fitted;
  const std::vector<int>& fitted_frames = selection.frames;
  std::vector<FitObservation> fit_observations;
  PoseSequence fit_poses;
  fit_poses.betas = initial_poses.betas;
  for (int f : fitted_frames) {
    fit_observations.push_back(observations[f]);
    fit_poses.poses.push_back(initial_poses.poses[f]);
    fit_poses.translations.push_back(initial_poses.translations[f]);
  }

  // Stage 1.
  if (avatar_path.empty()) {
    Avatar layout = DefaultAvatarLayout();
    layout.body_model = body_model_path;
    layout.betas = initial_poses.betas;
    PretrainOptions pretrain_options;
    pretrain_options.time_limit_seconds = FLAGS_pretrain_time;
    pretrain_options.seed = FLAGS_seed;
    LOG(INFO) << "stage 1 (canonical pretraining on the proxy body): "
              << FLAGS_pretrain_time << " s";
    const PretrainResult pretrained = PretrainAvatar(
        body, layout, pretrain_options, [](const PretrainIteration& row) {
          if (row.iteration % 100 != 0) return;
          LOG(INFO) << "stage 1: " << row.problem << " iteration "
                    << row.iteration << ", loss " << row.cost << ", "
                    << row.seconds << " s, about "
                    << std::max(0.0, FLAGS_pretrain_time - row.seconds)
                    << " s left";
        });
    LOG(INFO) << "stage 1 done: near-surface SDF RMS "
              << 1e3 * pretrained.final_errors.near_surface_sdf_rms
              << " mm, skinning L1 " << pretrained.final_errors.skinning_l1;
    start_avatar = pretrained.avatar;
  } else if (start_avatar.betas.size() != initial_poses.betas.size() ||
             !start_avatar.betas.isApprox(initial_poses.betas, 1e-9)) {
    LOG(WARNING) << avatar_path
                 << ": its body shape (betas) differs from the initial "
                    "poses'; the avatar's is used";
  }

  // Stage 2.
  JointFitOptions fit_options;
  fit_options.surface_points = FLAGS_surface_points;
  fit_options.normal_points = FLAGS_normal_points;
  fit_options.off_surface_points = FLAGS_off_surface_points;
  fit_options.network_iterations = FLAGS_network_iterations;
  fit_options.pose_iterations = FLAGS_pose_iterations;
  fit_options.optimize_poses = FLAGS_optimize_poses;
  fit_options.time_limit_seconds = FLAGS_time_limit;
  fit_options.seed = FLAGS_seed;
  LOG(INFO) << "stage 2 (joint fit of shape, skinning and "
            << fit_observations.size() << " poses): " << FLAGS_time_limit
            << " s";
  const JointFitResult result = FitAvatarToFrames(
      body,
      start_avatar,
      fit_observations,
      fit_poses,
      fit_options,
      [](const JointFitIteration& row) {
        if (row.stage == "networks" && row.iteration % 5 != 0) return;
        LOG(INFO) << "stage 2: round " << row.round << ", " << row.stage
                  << " iteration " << row.iteration << ", loss " << row.cost
                  << ", " << row.seconds << " s, about "
                  << std::max(0.0, FLAGS_time_limit - row.seconds) << " s left";
      });
  double before = 0, after = 0;
  for (size_t k = 0; k < fitted_frames.size(); ++k) {
    before += result.initial_errors[k].mean_abs_sdf / fitted_frames.size();
    after += result.final_errors[k].mean_abs_sdf / fitted_frames.size();
  }
  LOG(INFO) << "stage 2 done: " << result.rounds << " rounds, "
            << result.seconds << " s; mean |SDF| at the observed points "
            << 1e3 * before << " mm -> " << 1e3 * after << " mm";

  // Outputs; the avatar last (its presence means the folder is complete).
  // preview.png: the canonical avatar and up to four posed frames. The
  // skeleton and the box are the same for every frame.
  const CanonicalSkeleton skeleton(BodyPoser(body, result.avatar.betas),
                                   result.avatar.canonical_pose);
  const Eigen::AlignedBox3d box = CanonicalAvatarBox(result.avatar, body);
  Avatar avatar = result.avatar;
  std::vector<TriangleMesh> preview = {
      CanonicalAvatarMesh(avatar, avatar.canonical_pose, box, mise)};
  std::unique_ptr<CanonicalColorField> color_field;
  double color_seconds = 0;  // What colour adds: fusion and colouring meshes.
  const auto seconds_since = [](std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() -
                                         start)
        .count();
  };
  if (!color_images.empty()) {
    // Colour, fused on the canonical mesh from the fitted frames.
    const auto start = std::chrono::steady_clock::now();
    const std::vector<ColorFrame> color_frames =
        MakeColorFrames(sequence, fitted_frames, &color_images, cam_from_world);
    ColorRegistration registration;
    registration.depth_camera = sequence.camera;
    registration.color_camera = sequence.color_camera;
    registration.color_from_depth = options.color_from_depth;
    const ColorFusionResult fused = FuseAvatarColors(avatar,
                                                     skeleton,
                                                     preview[0],
                                                     result.poses.poses,
                                                     result.poses.translations,
                                                     color_frames,
                                                     registration);
    preview[0].vertex_colors = fused.colors;
    avatar.color_mesh = preview[0];
    avatar.color_mesh.vertex_normals.clear();
    color_field = std::make_unique<CanonicalColorField>(avatar.color_mesh);
    color_seconds = seconds_since(start);
    LOG(INFO) << "colour: fused from " << color_frames.size() << " frames in "
              << color_seconds << " s; " << fused.num_unseen << " of "
              << preview[0].num_vertices()
              << " canonical vertices unseen (coloured from their "
                 "neighbours)";
  }
  WriteMesh(JoinPath(options.output_dir, "canonical.ply"), preview[0]);
  const int num_fitted = static_cast<int>(fitted_frames.size());
  const int preview_step = std::max(1, (num_fitted + 3) / 4);
  const std::string mesh_dir = JoinPath(options.output_dir, "meshes");
  if (FLAGS_mesh_every > 0) CreateDirectories(mesh_dir);
  for (int k = 0; k < num_fitted; ++k) {
    const bool write = FLAGS_mesh_every > 0 && k % FLAGS_mesh_every == 0;
    if (!write && k % preview_step != 0) continue;
    const PoseVector& pose = result.poses.poses[k];
    TriangleMesh canonical = CanonicalAvatarMesh(avatar, pose, box, mise);
    if (color_field != nullptr) {
      const auto start = std::chrono::steady_clock::now();
      color_field->ColorMesh(&canonical);
      color_seconds += seconds_since(start);
    }
    const TriangleMesh posed = SkinCanonicalMesh(
        avatar, skeleton, canonical, pose, result.poses.translations[k]);
    if (write) {
      const int index = sequence.frames[fitted_frames[k]].index;
      WriteMesh(JoinPath(mesh_dir, FrameFileName(index, ".ply")), posed);
      LOG(INFO) << "mesh " << k + 1 << "/" << num_fitted;
    }
    if (k % preview_step == 0) preview.push_back(posed);
  }
  if (color_field != nullptr) {
    LOG(INFO) << "colour: " << color_seconds
              << " s in all (fusion and colouring the posed meshes)";
  }
  WriteMeshPreview(JoinPath(options.output_dir, "preview.png"),
                   preview,
                   MeshPreviewOptions());
  std::ostringstream losses;
  losses << "stage,round,iteration,seconds,loss\n";
  for (const JointFitIteration& row : result.iterations) {
    losses << row.stage << ',' << row.round << ',' << row.iteration << ','
           << row.seconds << ',' << row.cost << '\n';
  }
  WriteStringAtomically(JoinPath(options.output_dir, "losses.csv"),
                        losses.str());
  WriteLossPlot(JoinPath(options.output_dir, "losses.png"),
                ParseLossesCsv(losses.str(), "losses.csv"),
                LossPlotOptions());
  WriteFileAtomically(
      JoinPath(options.output_dir, "frame_errors.csv"),
      [&](const std::string& temp) {
        std::ofstream csv(temp);
        csv << "frame,depth_file,mean_abs_sdf_before_mm,mean_abs_sdf_after_mm,"
               "without_root_after\n";
        for (size_t k = 0; k < fitted_frames.size(); ++k) {
          const SequenceFrame& frame = sequence.frames[fitted_frames[k]];
          csv << frame.index << ',' << frame.depth_path << ','
              << 1e3 * result.initial_errors[k].mean_abs_sdf << ','
              << 1e3 * result.final_errors[k].mean_abs_sdf << ','
              << result.final_errors[k].without_root_fraction << '\n';
        }
        PINA_INPUT_CHECK(csv.good(), temp, ": cannot write");
      });
  // Every frame of the sequence; left-out frames keep their initial pose and
  // are marked invalid.
  PoseSequence all_poses = initial_poses;
  all_poses.betas = result.poses.betas;
  std::vector<double> errors(num_frames,
                             std::numeric_limits<double>::quiet_NaN());
  for (size_t k = 0; k < fitted_frames.size(); ++k) {
    all_poses.poses[fitted_frames[k]] = result.poses.poses[k];
    all_poses.translations[fitted_frames[k]] = result.poses.translations[k];
    errors[fitted_frames[k]] = result.final_errors[k].mean_abs_sdf;
  }
  WritePosesWithValidity(JoinPath(options.output_dir, "poses.npz"),
                         all_poses,
                         use,
                         "mean_abs_sdf",
                         errors);
  WriteAvatar(JoinPath(options.output_dir, "fitted.avatar"), avatar);
  LOG(INFO) << "wrote " << JoinPath(options.output_dir, "fitted.avatar")
            << ", poses.npz, canonical.ply and meshes/; "
            << selection.ToString();
  return 0;
}

}  // namespace
}  // namespace pina

int main(int argc, char** argv) {
  // Keep freed network workspaces in the heap (see pina_pretrain).
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  return pina::RunTool(
      argc,
      argv,
      "pina_fit --flagfile=seq.flags --output_dir=OUT [--avatar=A.avatar]\n"
      "Learns the avatar of the sequence (PINA stages 1 and 2).",
      pina::Run);
}
