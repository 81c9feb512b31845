// pina_init: pose initialisation, fits the body model to every depth frame of
// a sequence, or to every mesh of a folder (pina_ceres/init/body_fitter.h).
//
//   pina_init --flagfile=seq.flags --output_dir=OUT [--keypoints_dir=DIR]
//             [--body_model=smpl.npz] [--cam_from_world=r11,...,t3]
//   pina_init --mesh_dir=DIR --output_dir=OUT [--mesh_scale=S]
//             [--body_model=smpl.npz]
//
// With --mesh_dir (scans or ground-truth meshes, .ply/.obj, one per frame,
// ordered by file name or number; init/mesh_observation.h) the body is fitted
// to each whole surface with a two-way distance; the meshes are in metres
// (times --mesh_scale) with y up, so no camera is involved. --first_frame,
// --last_frame, --frame_stride, --init_poses and --max_points apply to both.
//
// writes OUT/init_poses.npz (poses (N, 72), trans (N, 3), betas (B,) as read
// by ReadPoseSequence, plus valid (N,) uint8, fit_rms (N,) metres and
// observed (N, 24) uint8: the joints each frame showed), OUT/body.npz (the
// personal body, --personal_body: a body model for --body_model, to use with
// betas 0),
// OUT/meshes/NNNNNN.ply (the posed body of every frame, world coordinates,
// NNNNNN = the frame index: a depth image's position, a mesh file's number)
// and OUT/pina_init.log. Every frame is loaded and checked before fitting, so
// input errors end the tool before any output.
#include <gflags/gflags.h>
#include <glog/logging.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/data/sequence.h"
#include "pina_ceres/data/sequence_flags.h"
#include "pina_ceres/init/body_fitter.h"
#include "pina_ceres/init/keypoints.h"
#include "pina_ceres/init/mesh_observation.h"
#include "pina_ceres/init/sequence_init.h"
#include "pina_ceres/synth/synthetic_sequence.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "pina_ceres/util/parallel.h"
#include "pina_ceres/util/tool_main.h"

DEFINE_string(output_dir,
              "",
              "Folder for init_poses.npz, meshes/ and pina_init.log.");
DEFINE_string(
    keypoints_dir,
    "",
    "Optional OpenPose BODY_25 JSON files, <depth stem>_keypoints.json "
    "(pixels of the depth camera).");
DEFINE_string(mesh_dir,
              "",
              "Fit to the meshes of this folder (.ply/.obj, one per frame, "
              "metres, y up) instead of a depth sequence.");
DEFINE_double(mesh_scale,
              1.0,
              "With --mesh_dir: metres per mesh unit (0.001 for millimetres).");
DEFINE_int32(max_points,
             pina::BodyFitOptions().max_points,
             "Observed points per frame.");
DEFINE_double(max_fit_rms,
              pina::BodyFitOptions().max_fit_rms,
              "Fit error (metres, RMS of the 90% closest points) above which a "
              "frame is re-initialised and finally marked invalid.");
DEFINE_bool(fit_shape, true, "Fit the shared shape coefficients.");
DEFINE_int32(num_yaw_candidates,
             pina::BodyFitOptions().num_yaw_candidates,
             "Rotations about the vertical tried by the automatic start.");
DEFINE_bool(clothing_aware,
            pina::BodyFitOptions().clothing_aware,
            "Let the body sit inside loose clothing (points outside the body "
            "pull less); off for naked or skin-tight subjects. Not given: "
            "decided from the first frames (the share of points far outside "
            "a plain fit).");
DEFINE_double(thin_part_width,
              pina::kThinPartWidth,
              "Metres: long parts of the mask narrower than this are limbs "
              "(arms, shins below a hem), never clothing, however far they "
              "lie outside the body; lower it for a child, 0 turns it off.");
DEFINE_double(shape_prior_weight,
              pina::BodyFitOptions().shape_prior_weight,
              "Weight of the shape prior (per unit of beta); lower it (e.g. "
              "0.001) for clean depth of a naked subject.");
DEFINE_int32(recovery_front_back_frames,
             pina::BodyFitOptions().recovery_front_back_frames,
             "A recovery that turns the body by more than 90 degrees is "
             "weighed against the best fit keeping the orientation over this "
             "many frames (0 or 1: the recovered frame alone decides).");
DEFINE_double(unseen_legs_upright_weight,
              pina::BodyFitOptions().unseen_legs_upright_weight,
              "When neither leg is in view (a close camera), pull the pelvis "
              "upright with this weight (per radian of tilt, about; 0.02 "
              "to 0.1 tried); 0, the default, leaves it free. "
              "BENCHMARKS.md (issue 10) has its effect and its risk.");
DEFINE_bool(personal_body,
            true,
            "Fit a personal body beyond the shape coefficients (bone lengths, "
            "soft-tissue offsets) to the valid frames and write it to "
            "OUT/body.npz (a body model for --body_model, with betas 0).");
DEFINE_int32(personal_first_frames,
             pina::BodyFitOptions().personal_first_frames,
             "With --personal_body: fit a first personal body to this many "
             "first frames, then every frame on it (two passes; 0: one pass "
             "on the model's body).");
DEFINE_string(pass_two_start,
              "both",
              "Two passes from the automatic start: where pass two starts, "
              "'pass_one' (pass one's first frame), 'search' (the automatic "
              "start searched again on the first body) or 'both' (both "
              "tracked, the better-fitting sequence kept).");
DEFINE_bool(use_init_poses,
            true,
            "With --init_poses: start frame 0 from its first pose and shape "
            "(otherwise the automatic start).");

namespace pina {
namespace {

// Every frame loaded and checked, from a depth sequence or a mesh folder.
struct FitInput {
  std::vector<FrameObservation> frames;
  std::vector<int> indices;  // Per frame, NNNNNN of its output mesh.
  CameraIntrinsics camera;
  Eigen::Isometry3d cam_from_world;
  PoseSequence initial_poses;  // Empty without --init_poses.
  std::string description;     // Where the frames come from, for the log.
  std::string load_summary;    // Frames skipped while loading (may be empty).
};

FitInput LoadDepthInput(const SequenceOptions& options) {
  PINA_INPUT_CHECK(FLAGS_mesh_scale == 1.0, "--mesh_scale needs --mesh_dir");
  PINA_INPUT_CHECK(std::isfinite(FLAGS_thin_part_width) &&
                       FLAGS_thin_part_width >= 0 && FLAGS_thin_part_width < 1,
                   "--thin_part_width must be in [0, 1) metres, got ",
                   FLAGS_thin_part_width);
  const Sequence sequence = OpenSequence(options);
  FitInput input;
  input.camera = sequence.camera;
  input.cam_from_world = SyntheticCamFromWorld(SyntheticSequenceOptions());
  CamFromWorldFromFlags(&input.cam_from_world);
  const std::string keypoints_dir = ResolveFlagPath("keypoints_dir");
  if (!keypoints_dir.empty()) {
    RequireDirectory(keypoints_dir, "keypoints folder");
  }
  FrameLoadSummary summary;
  input.frames = LoadFrameObservations(sequence,
                                       input.cam_from_world,
                                       FLAGS_max_points,
                                       keypoints_dir,
                                       &summary,
                                       FLAGS_thin_part_width);
  input.load_summary = summary.ToString();
  for (const SequenceFrame& frame : sequence.frames) {
    input.indices.push_back(frame.index);
  }
  input.initial_poses = sequence.initial_poses;
  input.description =
      options.depth_dir + ", " +
      (keypoints_dir.empty() ? "no keypoints"
                             : "keypoints from " + keypoints_dir);
  return input;
}

FitInput LoadMeshInput(const SequenceOptions& options) {
  // Depth-only flags would be silently ignored: refuse them.
  PINA_INPUT_CHECK(options.depth_dir.empty(),
                   "give either --mesh_dir or a depth sequence (--depth_dir), "
                   "not both");
  PINA_INPUT_CHECK(FLAGS_keypoints_dir.empty(),
                   "--keypoints_dir (pixels of a depth camera) does not apply "
                   "to --mesh_dir");
  PINA_INPUT_CHECK(FLAGS_cam_from_world.empty(),
                   "--cam_from_world does not apply to --mesh_dir (the meshes "
                   "are in world coordinates, y up)");
  MeshSequenceOptions mesh_options;
  mesh_options.mesh_dir = ResolveFlagPath("mesh_dir");
  mesh_options.scale = FLAGS_mesh_scale;
  mesh_options.first_frame = options.first_frame;
  mesh_options.last_frame = options.last_frame;
  mesh_options.frame_stride = options.frame_stride;
  mesh_options.init_poses_path = options.init_poses_path;
  const MeshSequence meshes = OpenMeshSequence(mesh_options);
  FitInput input;
  // Whole-surface frames use the camera only for the world's up (its -y):
  // pina_synth's camera, whose -y is world +y.
  const SyntheticSequenceOptions synthetic;
  input.camera = synthetic.camera;
  input.cam_from_world = SyntheticCamFromWorld(synthetic);
  input.frames = LoadMeshObservations(meshes, FLAGS_max_points);
  for (const MeshFrame& frame : meshes.frames) {
    input.indices.push_back(frame.index);
  }
  input.initial_poses = meshes.initial_poses;
  input.description = StrCat("meshes in ",
                             mesh_options.mesh_dir,
                             " (scale ",
                             mesh_options.scale,
                             " m per unit)");
  return input;
}

int Run() {
  const SequenceOptions options = SequenceOptionsFromFlags();
  PINA_INPUT_CHECK(!options.output_dir.empty(),
                   "no output folder given (--output_dir)");
  PINA_INPUT_CHECK(FLAGS_max_points > 0, "--max_points must be positive");

  // Load and check every frame first: errors end the tool before any output.
  const FitInput input =
      FLAGS_mesh_dir.empty() ? LoadDepthInput(options) : LoadMeshInput(options);
  const std::vector<FrameObservation>& frames = input.frames;
  const int num_frames = static_cast<int>(frames.size());
  const BodyModel body = LoadBodyModelOrDefault(options.body_model_path);

  CreateDirectories(options.output_dir);
  LogToFile(JoinPath(options.output_dir, "pina_init.log"));
  LOG(INFO) << "pina_init: " << num_frames << " frames from "
            << input.description << ", body " << body.source << " ("
            << body.num_vertices() << " vertices), " << NumThreads()
            << " threads";
  if (!input.load_summary.empty()) LOG(INFO) << input.load_summary;

  BodyFitOptions fit_options;
  fit_options.max_points = FLAGS_max_points;
  PINA_INPUT_CHECK(FLAGS_personal_first_frames >= 0,
                   "--personal_first_frames must not be negative, got ",
                   FLAGS_personal_first_frames);
  fit_options.personal_first_frames = FLAGS_personal_first_frames;
  if (FLAGS_pass_two_start == "pass_one") {
    fit_options.pass_two_start = PassTwoStart::kPassOne;
  } else if (FLAGS_pass_two_start == "search") {
    fit_options.pass_two_start = PassTwoStart::kSearch;
  } else {
    PINA_INPUT_CHECK(FLAGS_pass_two_start == "both",
                     "--pass_two_start must be pass_one, search or both, got '",
                     FLAGS_pass_two_start,
                     "'");
    fit_options.pass_two_start = PassTwoStart::kBoth;
  }
  fit_options.max_fit_rms = FLAGS_max_fit_rms;
  fit_options.fit_shape = FLAGS_fit_shape;
  fit_options.num_yaw_candidates = FLAGS_num_yaw_candidates;
  fit_options.clothing_aware = FLAGS_clothing_aware;
  PINA_INPUT_CHECK(FLAGS_shape_prior_weight >= 0,
                   "--shape_prior_weight must not be negative");
  fit_options.shape_prior_weight = FLAGS_shape_prior_weight;
  PINA_INPUT_CHECK(std::isfinite(FLAGS_unseen_legs_upright_weight) &&
                       FLAGS_unseen_legs_upright_weight >= 0,
                   "--unseen_legs_upright_weight must not be negative, got ",
                   FLAGS_unseen_legs_upright_weight);
  PINA_INPUT_CHECK(FLAGS_recovery_front_back_frames >= 0,
                   "--recovery_front_back_frames must not be negative, got ",
                   FLAGS_recovery_front_back_frames);
  fit_options.recovery_front_back_frames = FLAGS_recovery_front_back_frames;
  fit_options.unseen_legs_upright_weight = FLAGS_unseen_legs_upright_weight;
  std::vector<FramePose> first_starts;
  Eigen::VectorXd initial_betas;
  const bool user_start =
      FLAGS_use_init_poses && input.initial_poses.num_frames() > 0;
  if (user_start) {
    FramePose& first = first_starts.emplace_back();
    first.pose = input.initial_poses.poses[0];
    first.translation = input.initial_poses.translations[0];
    initial_betas = input.initial_poses.betas;
    LOG(INFO) << "frame 0 starts from " << options.init_poses_path;
  }
  if (gflags::GetCommandLineFlagInfoOrDie("clothing_aware").is_default) {
    const ClothingDetection detection =
        DetectLooseClothing(body,
                            fit_options,
                            frames,
                            input.camera,
                            input.cam_from_world,
                            first_starts,
                            initial_betas);
    fit_options.clothing_aware = detection.loose;
    first_starts = detection.first_starts;
  }
  const std::string personal_path =
      FLAGS_personal_body ? JoinPath(options.output_dir, "body.npz") : "";
  BodyModel fitted_body;
  const BodyFitResult result = FitSequence(body,
                                           fit_options,
                                           frames,
                                           input.camera,
                                           input.cam_from_world,
                                           first_starts,
                                           initial_betas,
                                           user_start,
                                           personal_path,
                                           &fitted_body);
  const bool personal = FLAGS_personal_body && fitted_body.num_vertices() > 0 &&
                        std::filesystem::exists(personal_path);

  // Outputs: meshes, then the poses file (written last: its presence means
  // the folder is complete).
  const std::string mesh_dir = JoinPath(options.output_dir, "meshes");
  CreateDirectories(mesh_dir);
  const BodyPoser poser(fitted_body, result.poses.betas);
  for (int f = 0; f < num_frames; ++f) {
    WriteMesh(
        JoinPath(mesh_dir, FrameFileName(input.indices[f], ".ply")),
        poser.PosedMesh(result.poses.poses[f], result.poses.translations[f]));
  }
  int num_valid = 0;
  double rms_sum = 0;
  for (int f = 0; f < num_frames; ++f) {
    num_valid += result.valid[f];
    if (result.valid[f]) rms_sum += result.fit_rms[f];
  }
  const std::string poses_path = JoinPath(options.output_dir, "init_poses.npz");
  WriteInitPoses(poses_path, result, personal);
  const std::string unobserved =
      DescribeUnobservedJoints(result.observed, result.valid);
  if (!unobserved.empty()) {
    LOG(INFO) << "joints " << unobserved;
    std::printf("joints %s\n", unobserved.c_str());
  }
  LOG(INFO) << "total: " << num_valid << " of " << num_frames
            << " frames fitted (" << result.num_skipped << " skipped, "
            << result.num_recovered << " recovered, " << result.num_repaired
            << " refitted after a joint pass broke them), mean fit rms "
            << (num_valid > 0 ? 1e3 * rms_sum / num_valid : 0.0)
            << " mm over the valid frames, " << result.total_seconds << " s ("
            << (num_frames > 1
                    ? (result.total_seconds - result.first_frame_seconds) /
                          (num_frames - 1)
                    : result.total_seconds)
            << " s per frame after the first); wrote " << poses_path;
  for (int f = 0; f < num_frames; ++f) {
    if (!frames[f].usable()) {
      std::printf("skipped frame %d (%s): %s\n",
                  input.indices[f],
                  frames[f].name.c_str(),
                  frames[f].skip_reason.c_str());
    } else if (!result.valid[f]) {
      std::printf("invalid frame %d (%s): fit rms %.1f mm\n",
                  input.indices[f],
                  frames[f].name.c_str(),
                  1e3 * result.fit_rms[f]);
    }
  }
  return 0;
}

}  // namespace
}  // namespace pina

int main(int argc, char** argv) {
  return pina::RunTool(
      argc,
      argv,
      "pina_init --flagfile=seq.flags --output_dir=OUT [--keypoints_dir=DIR]\n"
      "pina_init --mesh_dir=DIR --output_dir=OUT [--mesh_scale=S]\n"
      "Fits the body model to every depth frame (or every mesh of DIR: "
      ".ply/.obj, metres, y up); writes OUT/init_poses.npz and the posed "
      "bodies OUT/meshes/NNNNNN.ply.",
      pina::Run);
}
