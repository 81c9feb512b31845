// pina_synth: renders a synthetic RGB-D sequence of a clothed subject (the
// shipped default body or a user's SMPL .npz, wearing a garment preset) moving
// through a procedural motion or a pose file, with a depth sensor model, in the
// input format every pina tool reads, plus the ground-truth clothed meshes of
// the training frames and of an unseen test motion (see
// synth/synthetic_sequence.h). data_samples/ is made with it. Scenario options
// for pose initialisation: random shapes and other bone lengths
// (synth/body_proportions.h), a close camera, frames without the person.
#include <gflags/gflags.h>
#include <glog/logging.h>

#include <algorithm>
#include <sstream>
#include <utility>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/data/sequence_flags.h"  // --body_model.
#include "pina_ceres/synth/body_proportions.h"
#include "pina_ceres/synth/synthetic_sequence.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "pina_ceres/util/tool_main.h"

DEFINE_string(output_dir,
              "",
              "Folder for the sequence (depth/, mask/, intrinsics.json, poses, "
              "gt/, seq.flags).");
DEFINE_string(motion,
              "walk",
              "Procedural training motion: walk, turn (training set), squat, "
              "arm_raise, reach, twist (test set), squat_arms_up (a deep squat "
              "with the arms overhead, one every 12 frames), turn_in_place "
              "(standing, small arm motion; the turn is --turn_degrees).");
DEFINE_string(poses,
              "",
              "SMPL-style pose .npz (poses (N,72) or AMASS (N,156), trans "
              "(N,3)) to render instead of --motion, as given: y up, the body "
              "facing the camera (+z) at zero root rotation, near the origin "
              "(AMASS files are z up: rotate their root first).");
DEFINE_int32(num_frames, 20, "Number of frames (of --motion).");
DEFINE_string(test_motion,
              "",
              "Unseen-test motion whose clothed meshes go to gt/test/ (must "
              "differ from --motion; empty = none).");
DEFINE_int32(num_test_frames, 30, "Number of frames of --test_motion.");
DEFINE_double(turn_degrees,
              90.0,
              "Total rotation of the body about the vertical axis, from 0 at "
              "the first frame to this at the last (360 with --num_frames=30: "
              "a full circle in steps of 12.4 degrees).");
DEFINE_string(betas,
              "",
              "Comma-separated shape coefficients (empty = mean shape).");
DEFINE_double(random_betas,
              0.0,
              "If positive: draw the first min(10, B) shape coefficients "
              "uniformly from [-random_betas, random_betas] (seed "
              "--shape_seed) instead of --betas; written to gt_poses.npz.");
DEFINE_uint64(shape_seed, 1, "Seed of --random_betas.");
DEFINE_double(leg_scale,
              1.0,
              "Thigh and shin length factor (other bone lengths than the "
              "shape space has; the scaled body is written to gt/body.npz and "
              "is the true body of gt_poses.npz).");
DEFINE_double(arm_scale, 1.0, "Upper and lower arm length factor.");
DEFINE_double(torso_scale,
              1.0,
              "Pelvis-to-neck length factor (stretched along the spine).");
DEFINE_double(head_scale, 1.0, "Head size factor.");
DEFINE_string(subject,
              "skirt",
              "Clothed subject preset: naked, tight, skirt, jacket_hood, "
              "dress.");
DEFINE_double(looseness,
              1.0,
              "Scales the garments' distance from the body (0..3).");
DEFINE_double(subject_voxel_size,
              0.015,
              "Lattice spacing of the clothed mesh extraction (metres).");
DEFINE_bool(write_gt_meshes,
            true,
            "Write gt/canonical.ply, gt/train/*.ply and gt/test/*.ply (and "
            "gt/joints_in_view.npz).");
DEFINE_bool(write_gt_joints,
            false,
            "Write gt/joints_in_view.npz (per frame and joint: in view of the "
            "camera, world position) also with --write_gt_meshes=false.");
DEFINE_bool(color,
            true,
            "Write colour images of the subject's known albedo (color/, and "
            "gt/test_color/ for --test_motion; aligned with the depth) and "
            "--color_dir in seq.flags.");
DEFINE_double(color_noise,
              0.01,
              "Gaussian noise of the colour images (standard deviation, 1 = "
              "255 grey levels).");
DEFINE_string(empty_frames,
              "",
              "Comma-separated frame indices rendered without the person "
              "(all-zero depth and mask), e.g. 3,7.");
DEFINE_int32(image_width, 640, "Image width in pixels (Azure Kinect NFOV).");
DEFINE_int32(image_height, 576, "Image height in pixels.");
DEFINE_double(focal_length,
              0.0,
              "Focal length in pixels (fx = fy; principal point at the image "
              "centre); 0 = Azure Kinect NFOV's 504 scaled to --image_width.");
DEFINE_double(camera_distance, 2.5, "Camera distance to the body (metres).");
DEFINE_double(camera_height,
              -0.3,
              "World height of the camera (metres; it looks horizontally; the "
              "pelvis is near -0.22, the top of the head near 0.55). Close "
              "camera: --camera_distance=1 --camera_height=0.3 sees the head "
              "and torso, not the hips, knees or ankles (640x576; 0.2 at "
              "640x480); --camera_height=0.1 cuts the image at the thighs.");
DEFINE_string(noise, "kinect", "Depth sensor model: clean, kinect.");
DEFINE_double(depth_noise,
              -1.0,
              "Depth noise sigma at 1 m (metres; grows with z^2); negative = "
              "the --noise preset's (kinect: 0.0015).");
DEFINE_double(pose_noise_degrees,
              3.0,
              "Per-joint rotation noise of the initial poses.");
DEFINE_double(trans_noise,
              0.01,
              "Translation noise of the initial poses (metres).");
DEFINE_double(pose_noise_correlation,
              0.9,
              "Lag-1 correlation of the initial-pose noise between frames "
              "(AR(1), 0 = independent per frame).");
DEFINE_uint64(seed, 1, "Random seed (noise, initial poses, subject details).");

namespace pina {
namespace {

Eigen::VectorXd ParseBetas(const std::string& text) {
  std::vector<double> values;
  std::stringstream stream(text);
  std::string item;
  while (std::getline(stream, item, ',')) {
    try {
      size_t used = 0;
      values.push_back(std::stod(item, &used));
      PINA_INPUT_CHECK(
          used == item.size(), "--betas: '", item, "' is not a number");
    } catch (const std::logic_error&) {
      throw InputError(StrCat("--betas: '", item, "' is not a number"));
    }
  }
  return Eigen::Map<Eigen::VectorXd>(values.data(),
                                     static_cast<int>(values.size()));
}

// "3,7" -> {3, 7}; every index must be in [0, num_frames).
std::vector<int> ParseEmptyFrames(const std::string& text, int num_frames) {
  std::vector<int> frames;
  std::stringstream stream(text);
  std::string item;
  while (std::getline(stream, item, ',')) {
    size_t used = 0;
    int frame = -1;
    try {
      frame = std::stoi(item, &used);
    } catch (const std::logic_error&) {
      used = 0;
    }
    PINA_INPUT_CHECK(used == item.size() && used > 0,
                     "--empty_frames: '",
                     item,
                     "' is not a frame index");
    PINA_INPUT_CHECK(frame >= 0 && frame < num_frames,
                     "--empty_frames: frame ",
                     frame,
                     " is not in the sequence (0 to ",
                     num_frames - 1,
                     ")");
    frames.push_back(frame);
  }
  return frames;
}

// Runs `lookup`, naming `flag` in the InputError it may throw (the library's
// preset and motion lookups do not know which flag the name came from).
template <typename Lookup>
auto WithFlag(const char* flag, const Lookup& lookup) {
  try {
    return lookup();
  } catch (const InputError& error) {
    throw InputError(StrCat("--", flag, ": ", error.what()));
  }
}

int Run() {
  PINA_INPUT_CHECK(!FLAGS_output_dir.empty(), "--output_dir is required");
  PINA_INPUT_CHECK(FLAGS_num_frames > 0, "--num_frames must be positive");
  PINA_INPUT_CHECK(FLAGS_num_test_frames >= 0,
                   "--num_test_frames must not be negative");
  PINA_INPUT_CHECK(FLAGS_image_width > 0 && FLAGS_image_height > 0,
                   "--image_width and --image_height must be positive");
  PINA_INPUT_CHECK(FLAGS_focal_length >= 0,
                   "--focal_length must be positive (or 0 for the default)");
  PINA_INPUT_CHECK(FLAGS_camera_distance > 0.5,
                   "--camera_distance must be more than 0.5 m");
  PINA_INPUT_CHECK(FLAGS_random_betas >= 0,
                   "--random_betas must not be negative");
  PINA_INPUT_CHECK(FLAGS_random_betas == 0 || FLAGS_betas.empty(),
                   "--betas and --random_betas exclude each other");
  for (const auto& [flag, scale] :
       {std::pair<const char*, double>{"leg_scale", FLAGS_leg_scale},
        {"arm_scale", FLAGS_arm_scale},
        {"torso_scale", FLAGS_torso_scale},
        {"head_scale", FLAGS_head_scale}}) {
    PINA_INPUT_CHECK(scale >= 0.5 && scale <= 2.0,
                     "--",
                     flag,
                     " must be in [0.5, 2], got ",
                     scale);
  }
  // With a procedural motion the frame count is known: check the empty frames
  // before the body is loaded.
  std::vector<int> empty_frames;
  if (FLAGS_poses.empty()) {
    empty_frames = ParseEmptyFrames(FLAGS_empty_frames, FLAGS_num_frames);
  }
  const std::string output_dir = ResolveFlagPath("output_dir");
  const BodyModel body = LoadBodyModelOrDefault(ResolveFlagPath("body_model"));

  SyntheticSequenceOptions options;
  options.motion = FLAGS_motion;
  options.num_frames = FLAGS_num_frames;
  if (!FLAGS_poses.empty()) {
    options.poses = ReadPoseSequence(ResolveFlagPath("poses"));
    options.motion = FLAGS_poses;
  }
  // Motion names are checked here, before the output folder is made.
  if (FLAGS_poses.empty()) {
    WithFlag("motion", [] { return MakeProceduralMotion(FLAGS_motion, 1); });
  }
  if (!FLAGS_test_motion.empty()) {
    WithFlag("test_motion",
             [] { return MakeProceduralMotion(FLAGS_test_motion, 1); });
  }
  options.test_motion = FLAGS_test_motion;
  options.num_test_frames = FLAGS_num_test_frames;
  options.turn_degrees = FLAGS_turn_degrees;
  options.betas = ParseBetas(FLAGS_betas);
  if (FLAGS_random_betas > 0) {
    options.betas = RandomBetas(
        std::min(10, body.num_betas()), FLAGS_random_betas, FLAGS_shape_seed);
  }
  options.empty_frames =
      FLAGS_poses.empty()
          ? empty_frames
          : ParseEmptyFrames(FLAGS_empty_frames, options.poses.num_frames());
  options.proportions.leg_scale = FLAGS_leg_scale;
  options.proportions.arm_scale = FLAGS_arm_scale;
  options.proportions.torso_scale = FLAGS_torso_scale;
  options.proportions.head_scale = FLAGS_head_scale;
  PINA_INPUT_CHECK(options.betas.size() <= body.num_betas(),
                   "--betas: ",
                   options.betas.size(),
                   " values but the body model has ",
                   body.num_betas(),
                   " shape coefficients");
  options.subject =
      WithFlag("subject", [] { return ClothedSubjectPreset(FLAGS_subject); });
  options.subject.looseness = FLAGS_looseness;
  options.subject.voxel_size = FLAGS_subject_voxel_size;
  options.subject.seed = FLAGS_seed;
  options.write_gt_meshes = FLAGS_write_gt_meshes;
  options.write_gt_joints = FLAGS_write_gt_joints;
  options.write_color = FLAGS_color;
  options.color_noise = FLAGS_color_noise;
  const double focal_length = FLAGS_focal_length > 0
                                  ? FLAGS_focal_length
                                  : 504.0 * FLAGS_image_width / 640.0;
  options.camera = CameraIntrinsics{FLAGS_image_width,
                                    FLAGS_image_height,
                                    focal_length,
                                    focal_length,
                                    0.5 * (FLAGS_image_width - 1),
                                    0.5 * (FLAGS_image_height - 1)};
  options.camera_distance = FLAGS_camera_distance;
  options.camera_height = FLAGS_camera_height;
  options.noise =
      WithFlag("noise", [] { return SensorNoisePreset(FLAGS_noise); });
  if (FLAGS_depth_noise >= 0) options.noise.sigma_at_1m = FLAGS_depth_noise;
  PINA_INPUT_CHECK(FLAGS_depth_scale > 0, "--depth_scale must be positive");
  options.noise.depth_scale = FLAGS_depth_scale;
  options.pose_noise_degrees = FLAGS_pose_noise_degrees;
  options.trans_noise = FLAGS_trans_noise;
  options.pose_noise_correlation = FLAGS_pose_noise_correlation;
  options.seed = FLAGS_seed;

  CreateDirectories(output_dir);
  LogToFile(JoinPath(output_dir, "pina_synth.log"));
  if (options.betas.size() > 0) {
    LOG(INFO) << "betas: " << options.betas.transpose();
  }
  WriteSyntheticSequence(body, options, output_dir);
  LOG(INFO) << "sequence ready: " << JoinPath(output_dir, "seq.flags");
  return 0;
}

}  // namespace
}  // namespace pina

int main(int argc, char** argv) {
  return pina::RunTool(
      argc,
      argv,
      "Renders a synthetic RGB-D sequence of a clothed subject (the default "
      "body or --body_model, wearing a garment preset) in a procedural motion "
      "or a pose file, through a depth sensor model, in the input format "
      "every pina tool reads, with the ground-truth clothed meshes of the "
      "training frames and of an unseen test motion. Pose-initialisation "
      "scenarios: --random_betas=A --shape_seed=N, --leg_scale --arm_scale "
      "--torso_scale --head_scale (the true body is then gt/body.npz), "
      "--camera_distance --camera_height (close camera), --empty_frames=3,7, "
      "--write_gt_joints (gt/joints_in_view.npz).\n"
      "\n"
      "Example:\n"
      "  pina_synth --output_dir=out/synth --subject=skirt --noise=kinect "
      "--num_frames=20 --test_motion=squat --num_test_frames=10",
      {"body_model", "depth_scale"},
      pina::Run);
}
