// pina_synth: renders a synthetic RGB-D sequence of the body model (the shipped
// default body or a user's SMPL .npz) moving through a procedural motion, in
// the input format every pina tool reads (see synth/synthetic_sequence.h).
// data_samples/ is made with it.
#include <gflags/gflags.h>
#include <glog/logging.h>

#include <sstream>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/data/sequence_flags.h"  // --body_model.
#include "pina_ceres/synth/synthetic_sequence.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "pina_ceres/util/tool_main.h"

DEFINE_string(output_dir,
              "",
              "Folder for the sequence (depth/, mask/, intrinsics.json, poses, "
              "seq.flags).");
DEFINE_string(motion,
              "walk",
              "Procedural motion: walk, turn, squat, arm_raise, reach, twist.");
DEFINE_int32(num_frames, 20, "Number of frames.");
DEFINE_double(turn_degrees,
              90.0,
              "Total rotation of the body about the vertical axis.");
DEFINE_string(betas,
              "",
              "Comma-separated shape coefficients (empty = mean shape).");
DEFINE_int32(image_width, 320, "Image width in pixels.");
DEFINE_int32(image_height, 288, "Image height in pixels.");
DEFINE_double(
    focal_length,
    252.0,
    "Focal length in pixels (fx = fy; principal point at the image centre).");
DEFINE_double(camera_distance, 2.5, "Camera distance to the body (metres).");
DEFINE_double(depth_noise,
              0.0015,
              "Depth noise sigma at 1 m (metres); grows with z^2.");
DEFINE_double(pose_noise_degrees,
              3.0,
              "Per-joint rotation noise of the initial poses.");
DEFINE_double(trans_noise,
              0.01,
              "Translation noise of the initial poses (metres).");
DEFINE_uint64(seed, 1, "Random seed.");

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

int Run() {
  PINA_INPUT_CHECK(!FLAGS_output_dir.empty(), "--output_dir is required");
  PINA_INPUT_CHECK(FLAGS_num_frames > 0, "--num_frames must be positive");
  PINA_INPUT_CHECK(FLAGS_image_width > 0 && FLAGS_image_height > 0,
                   "--image_width and --image_height must be positive");
  PINA_INPUT_CHECK(FLAGS_focal_length > 0, "--focal_length must be positive");
  const std::string output_dir = ResolveFlagPath("output_dir");
  const BodyModel body = LoadBodyModelOrDefault(ResolveFlagPath("body_model"));

  SyntheticSequenceOptions options;
  options.motion = FLAGS_motion;
  options.num_frames = FLAGS_num_frames;
  options.turn_degrees = FLAGS_turn_degrees;
  options.betas = ParseBetas(FLAGS_betas);
  PINA_INPUT_CHECK(options.betas.size() <= body.num_betas(),
                   "--betas: ",
                   options.betas.size(),
                   " values but the body model has ",
                   body.num_betas(),
                   " shape coefficients");
  options.camera = CameraIntrinsics{FLAGS_image_width,
                                    FLAGS_image_height,
                                    FLAGS_focal_length,
                                    FLAGS_focal_length,
                                    0.5 * (FLAGS_image_width - 1),
                                    0.5 * (FLAGS_image_height - 1)};
  options.camera_distance = FLAGS_camera_distance;
  options.depth_sigma_at_1m = FLAGS_depth_noise;
  options.pose_noise_degrees = FLAGS_pose_noise_degrees;
  options.trans_noise = FLAGS_trans_noise;
  options.seed = FLAGS_seed;
  // Check the motion name before anything is written.
  MakeProceduralMotion(options.motion, 1);

  CreateDirectories(output_dir);
  LogToFile(JoinPath(output_dir, "pina_synth.log"));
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
      "Renders a synthetic RGB-D sequence.\n"
      "  pina_synth --output_dir=OUT [--motion=walk --num_frames=20 ...]",
      pina::Run);
}
