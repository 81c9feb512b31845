// pina_body: writes the shipped default body (SMPL-layout .npz), its rest mesh, a few posed
// meshes and a shaded preview image (rest pose and three poses side by side).
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>
#include <gflags/gflags.h>
#include <glog/logging.h>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/default_body.h"
#include "pina_ceres/geometry/depth_renderer.h"
#include "pina_ceres/io/image_io.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "pina_ceres/util/tool_main.h"

DEFINE_string(output_dir, "", "Folder for default_body.npz, the PLY meshes and preview.png.");
DEFINE_string(betas, "", "Optional comma-separated shape coefficients for the posed meshes.");
DEFINE_int32(panel_width, 320, "Width of each preview panel in pixels.");
DEFINE_int32(panel_height, 480, "Height of each preview panel in pixels.");

namespace pina {
namespace {

void SetJoint(int joint, const Eigen::Vector3d& axis_angle, PoseVector* pose) {
  pose->segment<3>(3 * joint) = axis_angle;
}

// Named poses (SMPL axes: y up, z forward, left = +x). Flexing a thigh forward is a negative
// rotation about x; bending a knee is positive about x.
std::vector<std::pair<std::string, PoseVector>> PreviewPoses() {
  std::vector<std::pair<std::string, PoseVector>> poses;
  poses.emplace_back("rest", PoseVector::Zero());

  PoseVector walk = PoseVector::Zero();
  SetJoint(1, Eigen::Vector3d(-0.45, 0, 0), &walk);  // Left thigh forward.
  SetJoint(4, Eigen::Vector3d(0.25, 0, 0), &walk);
  SetJoint(2, Eigen::Vector3d(0.35, 0, 0), &walk);   // Right thigh back.
  SetJoint(5, Eigen::Vector3d(0.6, 0, 0), &walk);
  SetJoint(16, Eigen::Vector3d(0, 0, -1.2), &walk);  // Arms down, swinging.
  SetJoint(17, Eigen::Vector3d(0, 0, 1.2), &walk);
  SetJoint(18, Eigen::Vector3d(0, -0.5, 0), &walk);
  SetJoint(19, Eigen::Vector3d(0, 0.5, 0), &walk);
  poses.emplace_back("walk", walk);

  PoseVector arms_raised = PoseVector::Zero();
  SetJoint(16, Eigen::Vector3d(0, 0, 1.1), &arms_raised);
  SetJoint(17, Eigen::Vector3d(0, 0, -1.1), &arms_raised);
  SetJoint(18, Eigen::Vector3d(0, 0, 0.3), &arms_raised);
  SetJoint(19, Eigen::Vector3d(0, 0, -0.3), &arms_raised);
  poses.emplace_back("arms_raised", arms_raised);

  PoseVector squat = PoseVector::Zero();
  for (int hip : {1, 2}) SetJoint(hip, Eigen::Vector3d(-1.5, 0, hip == 1 ? 0.2 : -0.2), &squat);
  for (int knee : {4, 5}) SetJoint(knee, Eigen::Vector3d(1.9, 0, 0), &squat);
  for (int ankle : {7, 8}) SetJoint(ankle, Eigen::Vector3d(-0.3, 0, 0), &squat);
  SetJoint(3, Eigen::Vector3d(0.3, 0, 0), &squat);
  SetJoint(16, Eigen::Vector3d(0, -1.3, 0), &squat);  // Arms forward.
  SetJoint(17, Eigen::Vector3d(0, 1.3, 0), &squat);
  poses.emplace_back("squat", squat);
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
    PINA_INPUT_CHECK(!item.empty() && parse_end == item.c_str() + item.size() &&
                         std::isfinite(value),
                     "--betas: expected comma-separated numbers, got '" + text + "'");
    values.push_back(value);
    start = end + 1;
  }
  return Eigen::Map<Eigen::VectorXd>(values.data(), static_cast<int>(values.size()));
}

// Lambert shading by face normal, seen from the front-left (camera yawed by kViewYaw about
// the vertical axis, looking at the mesh's bounding-box centre).
constexpr double kViewYaw = 0.5;

void RenderPanel(const TriangleMesh& mesh, int panel, int panel_width, int panel_height,
                 Image<uint8_t>* image) {
  const Eigen::Matrix3d world_from_view =
      Eigen::AngleAxisd(kViewYaw, Eigen::Vector3d::UnitY()).toRotationMatrix();
  // Bounding box in the view frame (x right, y up, z towards the camera).
  Eigen::Vector3d min_corner = Eigen::Vector3d::Constant(1e300);
  Eigen::Vector3d max_corner = -min_corner;
  for (const Eigen::Vector3d& v : mesh.vertices) {
    const Eigen::Vector3d in_view = world_from_view.transpose() * v;
    min_corner = min_corner.cwiseMin(in_view);
    max_corner = max_corner.cwiseMax(in_view);
  }
  const Eigen::Vector3d center = world_from_view * (0.5 * (min_corner + max_corner));
  const double distance = 4.0;
  // Fit the larger of height and width (with margin) into the panel.
  const double extent_x = max_corner.x() - min_corner.x();
  const double extent_y = max_corner.y() - min_corner.y();
  const double focal = std::min(0.9 * panel_width * distance / extent_x,
                                0.9 * panel_height * distance / extent_y);
  CameraIntrinsics camera;
  camera.width = panel_width;
  camera.height = panel_height;
  camera.fx = camera.fy = focal;
  camera.cx = 0.5 * (panel_width - 1);
  camera.cy = 0.5 * (panel_height - 1);
  // Camera frame x right, y down, z forward: view (x, y, z) -> camera (x, -y, -z), from an
  // eye `distance` in front of the centre.
  Eigen::Isometry3d cam_from_world = Eigen::Isometry3d::Identity();
  cam_from_world.linear() =
      Eigen::Vector3d(1, -1, -1).asDiagonal() * world_from_view.transpose();
  const Eigen::Vector3d eye = center + world_from_view * Eigen::Vector3d(0, 0, distance);
  cam_from_world.translation() = -(cam_from_world.linear() * eye);
  const DepthRender render = RenderDepth(mesh, camera, cam_from_world);

  // Light from the viewer, slightly above and to the left.
  const Eigen::Vector3d light = world_from_view * Eigen::Vector3d(-0.3, 0.4, 1.0).normalized();
  for (int y = 0; y < panel_height; ++y) {
    for (int x = 0; x < panel_width; ++x) {
      const int face = render.face_at(x, y);
      uint8_t grey = 255;  // White background.
      if (face >= 0) {
        const Eigen::Vector3d normal = mesh.FaceNormal(face);
        const double lambert = std::max(0.0, normal.dot(light));
        grey = static_cast<uint8_t>(std::lround(40.0 + 200.0 * lambert));
      }
      for (int c = 0; c < 3; ++c) image->at(panel * panel_width + x, y, c) = grey;
    }
  }
}

int Main() {
  PINA_INPUT_CHECK(!FLAGS_output_dir.empty(), "--output_dir is required");
  PINA_INPUT_CHECK(FLAGS_panel_width >= 32 && FLAGS_panel_height >= 32,
                   "--panel_width/--panel_height: expected at least 32 pixels");
  CreateDirectories(FLAGS_output_dir);
  LogToFile(JoinPath(FLAGS_output_dir, "pina_body.log"));

  const BodyModel model = MakeDefaultBody();
  LOG(INFO) << "default body: " << model.num_vertices() << " vertices, " << model.faces.rows()
            << " faces, " << model.num_betas() << " shape coefficients";
  WriteBodyModel(JoinPath(FLAGS_output_dir, "default_body.npz"), model);

  const Eigen::VectorXd betas = ParseBetas(FLAGS_betas);
  PINA_INPUT_CHECK(betas.size() <= model.num_betas(),
                   "--betas: expected at most " + std::to_string(model.num_betas()) +
                       " values, got " + std::to_string(betas.size()));
  const BodyPoser poser(model, betas);
  const auto poses = PreviewPoses();
  Image<uint8_t> preview(FLAGS_panel_width * static_cast<int>(poses.size()),
                         FLAGS_panel_height, 3);
  for (size_t i = 0; i < poses.size(); ++i) {
    const TriangleMesh mesh = poser.PosedMesh(poses[i].second, Eigen::Vector3d::Zero());
    const std::string path = JoinPath(FLAGS_output_dir, "default_body_" + poses[i].first + ".ply");
    WriteMesh(path, mesh);
    LOG(INFO) << "wrote " << path;
    RenderPanel(mesh, static_cast<int>(i), FLAGS_panel_width, FLAGS_panel_height, &preview);
  }
  const std::string preview_path = JoinPath(FLAGS_output_dir, "default_body_preview.png");
  WritePng(preview_path, preview);
  LOG(INFO) << "wrote " << preview_path;
  return 0;
}

}  // namespace
}  // namespace pina

int main(int argc, char** argv) {
  return pina::RunTool(argc, argv,
                       "Writes the default body model, posed meshes and a preview image.\n"
                       "Usage: pina_body --output_dir=OUT [--betas=b0,b1,...]",
                       pina::Main);
}
