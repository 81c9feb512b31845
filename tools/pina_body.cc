// pina_body: writes the shipped default body (SMPL-layout .npz), its rest mesh,
// a few posed meshes and a shaded preview image (rest pose, SNARF's Da-pose,
// walking, arms raised and squatting side by side).
#include <gflags/gflags.h>
#include <glog/logging.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <string>
#include <vector>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/default_body.h"
#include "pina_ceres/geometry/mesh_io.h"
#include "pina_ceres/geometry/mesh_preview.h"
#include "pina_ceres/io/image_io.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "pina_ceres/util/tool_main.h"

DEFINE_string(output_dir,
              "",
              "Folder for default_body.npz, the PLY meshes and preview.png.");
DEFINE_string(
    betas,
    "",
    "Optional comma-separated shape coefficients for the posed meshes.");
DEFINE_int32(
    panel_width,
    0,
    "Width of each preview panel in pixels; 0: as wide as each pose needs at "
    "--panel_height.");
DEFINE_int32(panel_height, 420, "Height of the preview panels in pixels.");
DEFINE_double(
    view_yaw_degrees,
    0.0,
    "Added to every panel's camera direction (degrees about the vertical axis, "
    "towards the body's left); each pose has its own telling view.");

namespace pina {
namespace {

Eigen::Vector3d AxisAngle(const Eigen::Matrix3d& rotation) {
  const Eigen::AngleAxisd angle_axis(rotation);
  return angle_axis.angle() * angle_axis.axis();
}
Eigen::Matrix3d Rx(double angle) {
  return Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitX()).toRotationMatrix();
}
Eigen::Matrix3d Ry(double angle) {
  return Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitY()).toRotationMatrix();
}
Eigen::Matrix3d Rz(double angle) {
  return Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

void SetJoint(int joint, const Eigen::Matrix3d& rotation, PoseVector* pose) {
  pose->segment<3>(3 * joint) = AxisAngle(rotation);
}

// Named poses. SMPL axes: y up, z forward, left = +x; every joint rotates in
// its parent's rest frame, which in the zero (T) pose is the world frame. So: a
// thigh swings forward with a negative rotation about x and a knee bends with a
// positive one; a left arm comes down with a negative rotation about z (a right
// arm with a positive one); a left elbow bends the forearm forward with a
// negative rotation about y.
struct PreviewPose {
  std::string name;
  PoseVector pose;
  // Camera direction, degrees about the vertical axis from straight in front
  // towards the body's left: near-frontal for poses spread in the frontal
  // plane, near-profile for walking and squatting, whose limbs move forwards
  // and backwards.
  double view_yaw_degrees;
};

std::vector<PreviewPose> PreviewPoses() {
  std::vector<PreviewPose> poses;
  poses.push_back({"rest", PoseVector::Zero(), 25.0});
  // SNARF's canonical pose (legs spread), the one training works in.
  poses.push_back({"da_pose", DaPose(), 25.0});

  // Mid-stride: left leg forward, right leg pushing off; arms hang and swing
  // opposite to the legs, elbows slightly bent.
  PoseVector walk = PoseVector::Zero();
  SetJoint(1, Rx(-0.5), &walk);
  SetJoint(4, Rx(0.2), &walk);
  SetJoint(7, Rx(-0.15), &walk);
  SetJoint(2, Rx(0.35), &walk);
  SetJoint(5, Rx(0.55), &walk);
  SetJoint(8, Rx(0.25), &walk);
  SetJoint(16, Rx(0.4) * Rz(-1.3), &walk);  // Left arm back.
  SetJoint(17, Rx(-0.4) * Rz(1.3), &walk);  // Right arm forward.
  SetJoint(18, Ry(-0.25), &walk);
  SetJoint(19, Ry(0.6), &walk);
  SetJoint(3, Ry(0.08), &walk);  // A little counter-rotation of the trunk.
  poses.push_back({"walk", walk, 65.0});

  // Both arms raised in a V, elbows slightly bent, head tilted back a little.
  PoseVector arms_raised = PoseVector::Zero();
  SetJoint(16, Rz(1.15), &arms_raised);
  SetJoint(17, Rz(-1.15), &arms_raised);
  SetJoint(18, Rz(0.25), &arms_raised);
  SetJoint(19, Rz(-0.25), &arms_raised);
  SetJoint(15, Rx(-0.2), &arms_raised);
  poses.push_back({"arms_raised", arms_raised, 25.0});

  // Squat: thighs forward and slightly apart, knees bent, trunk leaning
  // forward, arms stretched forward for balance.
  PoseVector squat = PoseVector::Zero();
  SetJoint(1, Rz(0.2) * Rx(-1.5), &squat);
  SetJoint(2, Rz(-0.2) * Rx(-1.5), &squat);
  for (int knee : {4, 5}) SetJoint(knee, Rx(1.9), &squat);
  for (int ankle : {7, 8}) SetJoint(ankle, Rx(-0.3), &squat);
  SetJoint(3, Rx(0.3), &squat);
  SetJoint(16, Ry(-1.35) * Rz(-0.2), &squat);
  SetJoint(17, Ry(1.35) * Rz(0.2), &squat);
  poses.push_back({"squat", squat, 55.0});
  return poses;
}

Eigen::VectorXd ParseBetas(const std::string& text) {
  std::vector<double> values;
  size_t start = 0;
  while (start < text.size()) {
    const size_t end = std::min(text.find(',', start), text.size());
    const std::string item = text.substr(start, end - start);
    char* parse_end = nullptr;
    const double value = std::strtod(item.c_str(), &parse_end);
    PINA_INPUT_CHECK(
        !item.empty() && parse_end == item.c_str() + item.size() &&
            std::isfinite(value),
        "--betas: expected comma-separated numbers, got '" + text + "'");
    values.push_back(value);
    start = end + 1;
  }
  return Eigen::Map<Eigen::VectorXd>(values.data(),
                                     static_cast<int>(values.size()));
}

int Main() {
  PINA_INPUT_CHECK(!FLAGS_output_dir.empty(), "--output_dir is required");
  PINA_INPUT_CHECK(
      (FLAGS_panel_width == 0 || FLAGS_panel_width >= 32) &&
          FLAGS_panel_height >= 32,
      "--panel_width/--panel_height: expected at least 32 pixels (or "
      "--panel_width=0)");
  PINA_INPUT_CHECK(std::isfinite(FLAGS_view_yaw_degrees),
                   "--view_yaw_degrees: expected a number");
  CreateDirectories(FLAGS_output_dir);
  LogToFile(JoinPath(FLAGS_output_dir, "pina_body.log"));

  const BodyModel model = MakeDefaultBody();
  LOG(INFO) << "default body: " << model.num_vertices() << " vertices, "
            << model.faces.rows() << " faces, " << model.num_betas()
            << " shape coefficients";
  WriteBodyModel(JoinPath(FLAGS_output_dir, "default_body.npz"), model);

  const Eigen::VectorXd betas = ParseBetas(FLAGS_betas);
  PINA_INPUT_CHECK(betas.size() <= model.num_betas(),
                   "--betas: expected at most " +
                       std::to_string(model.num_betas()) + " values, got " +
                       std::to_string(betas.size()));
  const BodyPoser poser(model, betas);
  const auto poses = PreviewPoses();
  MeshPreviewOptions preview_options;
  preview_options.panel_width = FLAGS_panel_width;
  preview_options.panel_height = FLAGS_panel_height;
  std::vector<TriangleMesh> meshes;
  for (const PreviewPose& pose : poses) {
    meshes.push_back(poser.PosedMesh(pose.pose, Eigen::Vector3d::Zero()));
    const std::string path =
        JoinPath(FLAGS_output_dir, "default_body_" + pose.name + ".ply");
    WriteMesh(path, meshes.back());
    LOG(INFO) << "wrote " << path;
    preview_options.view_yaw_degrees.push_back(pose.view_yaw_degrees +
                                               FLAGS_view_yaw_degrees);
  }
  const Image<uint8_t> preview = RenderMeshPreview(meshes, preview_options);
  const std::string preview_path = JoinPath(FLAGS_output_dir, "preview.png");
  WritePng(preview_path, preview);
  LOG(INFO) << "wrote " << preview_path << " (" << preview.width << " x "
            << preview.height
            << "; panels: rest, Da-pose, walk, arms raised, squat)";
  return 0;
}

}  // namespace
}  // namespace pina

int main(int argc, char** argv) {
  return pina::RunTool(
      argc,
      argv,
      "Writes the shipped default body in SMPL's .npz layout "
      "(default_body.npz), its rest mesh, a few posed meshes and preview.png "
      "(rest pose, Da-pose, walking, arms raised and squatting side by "
      "side).\n"
      "\n"
      "Example:\n"
      "  pina_body --output_dir=out/body --betas=1.5,0,0,0,0,0,0,0,0,0",
      pina::Main);
}
