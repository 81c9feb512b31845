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
//
// Checkpoints (fit/joint_fit_checkpoint.h): every --checkpoint_every seconds
// of stage 2, and when it ends, OUT/checkpoint/ gets the fit's state after a
// round. SIGINT or SIGTERM during stage 2 ends the running solver iteration,
// writes a checkpoint and the outputs of that state, and exits with 128 + the
// signal (130, 143); a second signal ends the tool at once. The same command
// with --resume=OUT continues from the checkpoint: the rounds it runs are
// those the uninterrupted fit would have run from a periodic checkpoint
// (a checkpoint written on a signal restarts the round the signal stopped).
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
#include "pina_ceres/fit/joint_fit_checkpoint.h"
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
#include "pina_ceres/util/stop_signal.h"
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
DEFINE_int32(max_rounds,
             pina::JointFitOptions().max_rounds,
             "Stage 2 ends after this many rounds in all, if --time_limit has "
             "not ended it before.");
DEFINE_int32(surface_points,
             pina::JointFitOptions().surface_points,
             "Observed points per frame and round (on-surface SDF term).");
DEFINE_int32(normal_points,
             pina::JointFitOptions().normal_points,
             "Of those, points with the normal term.");
DEFINE_int32(off_surface_points,
             pina::JointFitOptions().off_surface_points,
             "Off-surface points per frame and round.");
DEFINE_int32(free_space_points,
             pina::JointFitOptions().free_space_points,
             "Free-space points per frame and round: points near the person "
             "that the camera saw through, where the avatar must be empty.");
DEFINE_double(free_space_weight,
              pina::JointFitOptions().free_space_weight,
              "Weight of the free-space term; 0: off.");
DEFINE_int32(network_iterations,
             pina::JointFitOptions().network_iterations,
             "L-BFGS iterations of the networks per round.");
DEFINE_int32(pose_iterations,
             pina::JointFitOptions().pose_iterations,
             "Levenberg-Marquardt iterations of the poses per round.");
DEFINE_double(skinning_prior_weight,
              pina::SkinningPriorOptions().weight,
              "Weight of the skinning network's prior towards the body's "
              "skinning weights diffused into the canonical volume (clothing "
              "off the body follows the body parts around it); 0: off.");
DEFINE_double(skinning_prior_parent_blend,
              pina::DiffusedSkinningOptions().parent_blend,
              "Off the body, the skinning prior's target passes up to this "
              "fraction of each bone's weight to its parent (2 cm out: none, "
              "10 cm out: all of it), so that a skirt hangs from the pelvis "
              "instead of following one thigh on each side; 0: off.");
DEFINE_double(skinning_smoothness_weight,
              pina::SkinningPriorOptions().smoothness_weight,
              "Weight of the spatial smoothness of the skinning weights.");
DEFINE_int32(frames_per_round,
             pina::JointFitOptions().frames_per_round,
             "Frames each stage-2 round works on (0: all): a longer sequence "
             "is fitted in batches, one frame from each of that many equal "
             "stretches of it, so that a round costs the same however long "
             "the sequence is.");
DEFINE_bool(optimize_poses,
            true,
            "Refine the poses (PINA); off: the initial poses are kept.");
DEFINE_bool(optimize_skinning,
            true,
            "Learn the skinning network in stage 2 (PINA); off: it keeps its "
            "stage-1 weights (the body model's skinning) and only the shape "
            "network learns the frames.");
DEFINE_bool(pose_conditioning,
            true,
            "Stage 1 without --avatar: condition the shape network on the "
            "body pose (PINA; as pina_pretrain's flag); off: a network "
            "without pose input. An --avatar keeps its own.");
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
DEFINE_double(checkpoint_every,
              180.0,
              "Seconds of stage 2 between checkpoints (OUT/checkpoint/: the "
              "avatar, the poses and the round, written atomically after a "
              "round); 0: only the last one, written when stage 2 ends or is "
              "interrupted.");
DEFINE_string(resume,
              "",
              "An output folder of this command: continue its stage 2 from "
              "OUT/checkpoint/ (stage 1 is not run again). Give the same "
              "inputs and flags; --time_limit counts the time already spent, "
              "so a larger one trains a finished fit on.");

namespace pina {
namespace {

// A run that a stop signal ended (after writing its checkpoint and outputs)
// exits with 128 + the signal, what a shell reports for a process the signal
// killed (130 for SIGINT, 143 for SIGTERM): scripts do not take the
// unfinished fit for a finished one.
int InterruptedExitStatus(int signal) { return 128 + signal; }

// pina_fit's own records in a checkpoint: the body model stage 2 runs on
// (empty: the default body) and the fitted frames (their depth image
// indices).
const char kBodyModelInfo[] = "body_model";
const char kFittedFramesInfo[] = "fitted_frames";

std::string CheckpointDir(const std::string& output_dir) {
  return JoinPath(output_dir, "checkpoint");
}

// The value of a pina_fit record in a checkpoint read from `dir`.
const std::string& CheckpointInfo(const JointFitCheckpoint& checkpoint,
                                  const std::string& dir,
                                  const std::string& name) {
  const auto found = checkpoint.info.find(name);
  PINA_INPUT_CHECK(found != checkpoint.info.end(),
                   JointFitCheckpointManifest(dir),
                   ": no info.",
                   name,
                   " line (not written by pina_fit)");
  return found->second;
}

// "0,1,3": the depth image indices of `frames` (indices into
// sequence.frames).
std::string FrameList(const Sequence& sequence,
                      const std::vector<int>& frames) {
  std::string list;
  for (int f : frames) {
    list +=
        (list.empty() ? "" : ",") + std::to_string(sequence.frames[f].index);
  }
  return list;
}

// This run's command line with --resume=OUT (for the log of an interrupted
// run).
std::string ResumeCommand(const std::string& output_dir) {
  std::string command = gflags::GetArgv();
  if (command.find("--resume") == std::string::npos) {
    command += " --resume=" + output_dir;
  }
  return command;
}

JointFitOptions FitOptionsFromFlags() {
  JointFitOptions options;
  options.surface_points = FLAGS_surface_points;
  options.normal_points = FLAGS_normal_points;
  options.off_surface_points = FLAGS_off_surface_points;
  options.free_space_points = FLAGS_free_space_points;
  options.free_space_weight = FLAGS_free_space_weight;
  options.network_iterations = FLAGS_network_iterations;
  options.pose_iterations = FLAGS_pose_iterations;
  options.frames_per_round = FLAGS_frames_per_round;
  options.skinning_prior.weight = FLAGS_skinning_prior_weight;
  options.skinning_prior.smoothness_weight = FLAGS_skinning_smoothness_weight;
  options.skinning_prior.diffused.parent_blend =
      FLAGS_skinning_prior_parent_blend;
  options.optimize_poses = FLAGS_optimize_poses;
  options.optimize_skinning = FLAGS_optimize_skinning;
  options.time_limit_seconds = FLAGS_time_limit;
  options.max_rounds = FLAGS_max_rounds;
  options.seed = FLAGS_seed;
  return options;
}

// The frames stage 2 fits, with their observations and initial poses.
struct FitFrames {
  FitFrameSelection selection;
  std::vector<FitObservation> observations;
  PoseSequence initial_poses;
};

// `valid_pose`, `prepared`, `observations` and `initial_poses` have one
// entry per selected frame of `sequence`.
FitFrames GatherFitFrames(const Sequence& sequence,
                          const std::vector<bool>& valid_pose,
                          const std::vector<PreparedFrame>& prepared,
                          const std::vector<FitObservation>& observations,
                          const PoseSequence& initial_poses) {
  FitFrames fit;
  // A warning for each frame left out.
  fit.selection = SelectFramesToFit(sequence, valid_pose, prepared);
  fit.initial_poses.betas = initial_poses.betas;
  for (int f : fit.selection.frames) {
    fit.observations.push_back(observations[f]);
    fit.initial_poses.poses.push_back(initial_poses.poses[f]);
    fit.initial_poses.translations.push_back(initial_poses.translations[f]);
  }
  return fit;
}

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

// The outputs of the fit's final state (interrupted or not); the avatar last
// (its presence means the folder is complete). `initial_poses` has every
// frame of the sequence; `color_images` (empty without colour) are moved
// into the fusion.
void WriteOutputs(const std::string& output_dir,
                  const Sequence& sequence,
                  const BodyModel& body,
                  const MiseOptions& mise,
                  const PoseSequence& initial_poses,
                  const FitFrameSelection& selection,
                  const JointFitResult& result,
                  const Eigen::Isometry3d& cam_from_world,
                  std::vector<Image<uint8_t>>* color_images) {
  const std::vector<int>& fitted_frames = selection.frames;
  const int num_frames = static_cast<int>(sequence.frames.size());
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
  if (!color_images->empty()) {
    // Colour, fused on the canonical mesh from the fitted frames.
    const auto start = std::chrono::steady_clock::now();
    const std::vector<ColorFrame> color_frames =
        MakeColorFrames(sequence, fitted_frames, color_images, cam_from_world);
    ColorRegistration registration;
    registration.depth_camera = sequence.camera;
    registration.color_camera = sequence.color_camera;
    registration.color_from_depth = sequence.options.color_from_depth;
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
  WriteMesh(JoinPath(output_dir, "canonical.ply"), preview[0]);
  const int num_fitted = static_cast<int>(fitted_frames.size());
  const int preview_step = std::max(1, (num_fitted + 3) / 4);
  const std::string mesh_dir = JoinPath(output_dir, "meshes");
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
  WriteMeshPreview(
      JoinPath(output_dir, "preview.png"), preview, MeshPreviewOptions());
  std::ostringstream losses;
  losses << "stage,round,iteration,seconds,loss\n";
  for (const JointFitIteration& row : result.iterations) {
    losses << row.stage << ',' << row.round << ',' << row.iteration << ','
           << row.seconds << ',' << row.cost << '\n';
  }
  WriteStringAtomically(JoinPath(output_dir, "losses.csv"), losses.str());
  WriteLossPlot(JoinPath(output_dir, "losses.png"),
                ParseLossesCsv(losses.str(), "losses.csv"),
                LossPlotOptions());
  WriteFileAtomically(
      JoinPath(output_dir, "frame_errors.csv"), [&](const std::string& temp) {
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
  WritePosesWithValidity(JoinPath(output_dir, "poses.npz"),
                         all_poses,
                         selection.fitted,
                         "mean_abs_sdf",
                         errors);
  WriteAvatar(JoinPath(output_dir, "fitted.avatar"), avatar);
  LOG(INFO) << "wrote " << JoinPath(output_dir, "fitted.avatar")
            << ", poses.npz, canonical.ply and meshes/; "
            << selection.ToString();
}

int Run() {
  SequenceOptions options = SequenceOptionsFromFlags();
  // A resumed fit writes into the folder it continues.
  const bool resume = !FLAGS_resume.empty();
  if (resume && options.output_dir.empty()) options.output_dir = FLAGS_resume;
  PINA_INPUT_CHECK(!options.output_dir.empty(),
                   "no output folder given (--output_dir)");
  const auto folder = [](const std::string& path) {
    return (std::filesystem::absolute(path) / "").lexically_normal();
  };
  PINA_INPUT_CHECK(
      !resume || folder(options.output_dir) == folder(FLAGS_resume),
      "--resume=",
      FLAGS_resume,
      " but --output_dir=",
      options.output_dir,
      ": a fit resumes in its own output folder");
  const std::string& output_dir = options.output_dir;
  PINA_INPUT_CHECK(FLAGS_time_limit > 0 && FLAGS_pretrain_time > 0,
                   "--time_limit and --pretrain_time must be positive");
  PINA_INPUT_CHECK(FLAGS_checkpoint_every >= 0 && FLAGS_max_rounds >= 0 &&
                       FLAGS_frames_per_round >= 0,
                   "--checkpoint_every, --max_rounds and --frames_per_round "
                   "must be >= 0");
  PINA_INPUT_CHECK(FLAGS_surface_points > 0 && FLAGS_normal_points >= 0 &&
                       FLAGS_off_surface_points >= 0 &&
                       FLAGS_free_space_points >= 0 &&
                       FLAGS_init_max_points > 0,
                   "point counts must be positive");
  PINA_INPUT_CHECK(FLAGS_mesh_every >= 0, "--mesh_every must be >= 0");
  PINA_INPUT_CHECK(FLAGS_skinning_prior_parent_blend >= 0 &&
                       FLAGS_skinning_prior_parent_blend <= 1,
                   "--skinning_prior_parent_blend must be in [0, 1]");
  PINA_INPUT_CHECK(FLAGS_free_space_weight >= 0,
                   "--free_space_weight must be >= 0");
  if (FLAGS_skinning_prior_parent_blend > 0 &&
      FLAGS_skinning_prior_weight <= 0) {
    LOG(WARNING) << "--skinning_prior_parent_blend has no effect without "
                    "--skinning_prior_weight (the prior it shapes is off)";
  }
  // Validated before the fit, used for the outputs after it.
  const MiseOptions mise = MiseOptionsFromFlags();
  // Resuming: the checkpoint, and the initial poses of the run it continues
  // (when the sequence has none, that run's own body fit, OUT/init_poses.npz).
  const std::string checkpoint_dir = CheckpointDir(output_dir);
  JointFitCheckpoint checkpoint;
  if (resume) {
    checkpoint = ReadJointFitCheckpoint(checkpoint_dir);
    if (options.init_poses_path.empty()) {
      options.init_poses_path = JoinPath(output_dir, "init_poses.npz");
    }
  }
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
  // unless a body model is given; a resumed fit runs on the body it ran on.
  std::string body_model_path = options.body_model_path;
  if (resume) {
    body_model_path =
        CheckpointInfo(checkpoint, checkpoint_dir, kBodyModelInfo);
  } else if (body_model_path.empty()) {
    body_model_path = PersonalBodyOfPoses(options.init_poses_path);
  }
  BodyModel body = LoadBodyModelOrDefault(body_model_path);
  Avatar start_avatar;
  const std::string avatar_path = ResolveFlagPath("avatar");
  if (!resume && !avatar_path.empty()) start_avatar = ReadAvatar(avatar_path);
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
    observations[f].camera = FitCamera{sequence.camera, cam_from_world};
  }
  RequirePersonPoints(sequence, prepared);  // Before any output.
  const JointFitOptions fit_options = FitOptionsFromFlags();
  PoseSequence initial_poses = sequence.initial_poses;
  FitFrames to_fit;
  if (resume) {
    // The same frames, points, initial poses and options as the run it
    // continues, checked before anything is written.
    to_fit = GatherFitFrames(
        sequence, valid_in_file, prepared, observations, initial_poses);
    const std::string& fitted =
        CheckpointInfo(checkpoint, checkpoint_dir, kFittedFramesInfo);
    PINA_INPUT_CHECK(FrameList(sequence, to_fit.selection.frames) == fitted,
                     checkpoint_dir,
                     ": made for a fit of frames ",
                     fitted,
                     ", but this input selects frames ",
                     FrameList(sequence, to_fit.selection.frames));
    CheckJointFitCheckpoint(checkpoint,
                            checkpoint_dir,
                            to_fit.observations,
                            to_fit.initial_poses,
                            fit_options);
  }

  CreateDirectories(output_dir);
  LogToFile(JoinPath(output_dir, "pina_fit.log"), /*append=*/resume);
  LOG(INFO) << "pina_fit: " << num_frames << " frames from "
            << options.depth_dir << ", body " << body.source << ", "
            << NumThreads() << " threads";
  if (!resume) {
    // Initial poses: the file's, or the body fitted to every frame.
    std::vector<bool> use = valid_in_file;
    if (initial_poses.num_frames() == 0) {
      LOG(INFO) << "no initial poses given (--init_poses): fitting the body "
                   "to every frame (pina_init)";
      const std::vector<FrameObservation> frames = LoadFrameObservations(
          sequence, cam_from_world, FLAGS_init_max_points, keypoints_dir);
      // With the personal body, the proxy body of both stages is the
      // subject's own (OUT/body.npz, betas 0).
      const std::string personal_path =
          FLAGS_personal_body ? JoinPath(output_dir, "body.npz") : "";
      BodyModel fitted_body;
      BodyFitOptions body_fit_options;
      const ClothingDetection detection = DetectLooseClothing(body,
                                                              body_fit_options,
                                                              frames,
                                                              sequence.camera,
                                                              cam_from_world,
                                                              {},
                                                              {});
      body_fit_options.clothing_aware = detection.loose;
      const BodyFitResult fit = FitSequence(body,
                                            body_fit_options,
                                            frames,
                                            sequence.camera,
                                            cam_from_world,
                                            detection.first_starts,
                                            Eigen::VectorXd(),
                                            false,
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
      WriteInitPoses(JoinPath(output_dir, "init_poses.npz"), fit, personal);
      const std::string unobserved =
          DescribeUnobservedJoints(fit.observed, fit.valid);
      if (!unobserved.empty()) {
        LOG(INFO) << "joints " << unobserved
                  << "; the avatar keeps the proxy body's shape there";
      }
      LOG(INFO) << "body fit: " << fit.total_seconds << " s; wrote "
                << JoinPath(output_dir, "init_poses.npz");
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
    // Frames with person points and a valid initial pose.
    to_fit =
        GatherFitFrames(sequence, use, prepared, observations, initial_poses);

    // Stage 1.
    if (avatar_path.empty()) {
      Avatar layout = DefaultAvatarLayout();
      layout.body_model = body_model_path;
      layout.betas = initial_poses.betas;
      layout.shape_options.pose_conditioning = FLAGS_pose_conditioning;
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
    if (!avatar_path.empty() &&
        !gflags::GetCommandLineFlagInfoOrDie("pose_conditioning").is_default &&
        FLAGS_pose_conditioning !=
            start_avatar.shape_options.pose_conditioning) {
      LOG(WARNING) << "--pose_conditioning=" << FLAGS_pose_conditioning
                   << " ignored: " << avatar_path << "'s shape network is "
                   << (start_avatar.shape_options.pose_conditioning ? ""
                                                                    : "not ")
                   << "pose-conditioned and is used as it is";
    }
  }

  // Stage 2, from the start or from the checkpoint. A stop signal ends it
  // after the running solver iteration: the checkpoint and the outputs are
  // written, and the exit status says so. (Before this, a signal ends the
  // tool at once: there is nothing to save.)
  InstallStopSignalHandlers();
  const auto write_checkpoint = [&](const JointFitState& state) {
    const auto start = std::chrono::steady_clock::now();
    JointFitCheckpoint written = MakeJointFitCheckpoint(
        state, to_fit.observations, to_fit.initial_poses, fit_options);
    // Absolute: a resumed run may start from another folder.
    written.info[kBodyModelInfo] =
        body_model_path.empty()
            ? ""
            : std::filesystem::absolute(body_model_path).string();
    written.info[kFittedFramesInfo] =
        FrameList(sequence, to_fit.selection.frames);
    WriteJointFitCheckpoint(checkpoint_dir, written);
    LOG(INFO) << "checkpoint after " << state.rounds << " rounds, "
              << state.seconds << " s of stage 2: " << checkpoint_dir << " ("
              << std::chrono::duration<double>(
                     std::chrono::steady_clock::now() - start)
                     .count()
              << " s)";
  };
  double last_checkpoint = resume ? checkpoint.state.seconds : 0.0;
  JointFitCallbacks callbacks;
  callbacks.progress = [](const JointFitIteration& row) {
    if (row.stage == "networks" && row.iteration % 5 != 0) return;
    LOG(INFO) << "stage 2: round " << row.round << ", " << row.stage
              << " iteration " << row.iteration << ", loss " << row.cost << ", "
              << row.seconds << " s, about "
              << std::max(0.0, FLAGS_time_limit - row.seconds) << " s left";
  };
  callbacks.round_done = [&](const JointFitState& state) {
    if (FLAGS_checkpoint_every <= 0 ||
        state.seconds - last_checkpoint < FLAGS_checkpoint_every) {
      return;
    }
    write_checkpoint(state);
    last_checkpoint = state.seconds;
  };
  callbacks.should_stop = [] { return StopSignal() != 0; };
  JointFitResult result;
  if (resume) {
    LOG(INFO) << "stage 2 resumed from " << checkpoint_dir << " after "
              << checkpoint.state.rounds << " rounds, "
              << checkpoint.state.seconds << " s of " << FLAGS_time_limit
              << " s";
    result = ContinueJointFit(body,
                              to_fit.observations,
                              to_fit.initial_poses,
                              fit_options,
                              checkpoint.state,
                              callbacks);
  } else {
    LOG(INFO) << "stage 2 (joint fit of shape, skinning and "
              << to_fit.observations.size() << " poses): " << FLAGS_time_limit
              << " s";
    result = FitAvatarToFrames(body,
                               start_avatar,
                               to_fit.observations,
                               to_fit.initial_poses,
                               fit_options,
                               callbacks);
  }
  // The last state first: the outputs take a while.
  write_checkpoint(result);
  const size_t num_fitted = to_fit.selection.frames.size();
  double before = 0, after = 0;
  for (size_t k = 0; k < num_fitted; ++k) {
    before += result.initial_errors[k].mean_abs_sdf / num_fitted;
    after += result.final_errors[k].mean_abs_sdf / num_fitted;
  }
  LOG(INFO) << (result.interrupted
                    ? "stage 2 interrupted by " + StopSignalName(StopSignal())
                    : std::string("stage 2 done"))
            << ": " << result.rounds << " rounds, " << result.seconds
            << " s; mean |SDF| at the observed points " << 1e3 * before
            << " mm -> " << 1e3 * after << " mm";
  WriteOutputs(output_dir,
               sequence,
               body,
               mise,
               initial_poses,
               to_fit.selection,
               result,
               cam_from_world,
               &color_images);
  if (result.interrupted) {
    LOG(INFO) << "the outputs are those of the interrupted fit; continue it "
                 "with: "
              << ResumeCommand(output_dir);
    return InterruptedExitStatus(StopSignal());
  }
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
      "Learns the avatar of the sequence (PINA stages 1 and 2). Stage 2 "
      "writes a checkpoint to OUT/checkpoint/ every --checkpoint_every "
      "seconds and when it ends; SIGINT or SIGTERM during stage 2 writes one "
      "and the outputs, then exits with status 128 + the signal (130 for "
      "SIGINT, 143 for SIGTERM). The same command with --resume=OUT "
      "continues it.",
      pina::Run);
}
