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
#include "pina_ceres/geometry/depth_renderer.h"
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

// Area-weighted vertex normals (for smooth shading: the faceted
// marching-tetrahedra triangles would otherwise show).
std::vector<Eigen::Vector3d> VertexNormals(const TriangleMesh& mesh) {
  std::vector<Eigen::Vector3d> normals(mesh.num_vertices(),
                                       Eigen::Vector3d::Zero());
  for (const Eigen::Vector3i& face : mesh.faces) {
    const Eigen::Vector3d area_normal =
        (mesh.vertices[face[1]] - mesh.vertices[face[0]])
            .cross(mesh.vertices[face[2]] - mesh.vertices[face[0]]);
    for (int c = 0; c < 3; ++c) normals[face[c]] += area_normal;
  }
  for (Eigen::Vector3d& normal : normals) normal.normalize();
  return normals;
}

// Barycentric coordinates of p projected onto triangle (a, b, c), clamped into
// it.
Eigen::Vector3d Barycentric(const Eigen::Vector3d& p,
                            const Eigen::Vector3d& a,
                            const Eigen::Vector3d& b,
                            const Eigen::Vector3d& c) {
  const Eigen::Vector3d e0 = b - a, e1 = c - a, d = p - a;
  const double d00 = e0.dot(e0), d01 = e0.dot(e1), d11 = e1.dot(e1);
  const double d20 = d.dot(e0), d21 = d.dot(e1);
  const double denominator = d00 * d11 - d01 * d01;
  if (denominator <= 0.0) return Eigen::Vector3d::Constant(1.0 / 3.0);
  const double v = std::max(0.0, (d11 * d20 - d01 * d21) / denominator);
  const double w = std::max(0.0, (d00 * d21 - d01 * d20) / denominator);
  const double u = std::max(0.0, 1.0 - v - w);
  return Eigen::Vector3d(u, v, w) / (u + v + w);
}

// The preview camera is slightly above the body, so that depth reads in every
// pose.
constexpr double kViewPitch = -0.12;
// Fraction of the panel the body's bounding box fills along its limiting axis.
constexpr double kFill = 0.92;
// Each panel is rendered at this many samples per pixel and axis, then
// box-filtered (anti-aliased silhouettes).
constexpr int kSupersample = 3;
// Far enough for little perspective.
constexpr double kCameraDistance = 6.0;

Eigen::Matrix3d WorldFromView(double yaw_degrees) {
  return Ry((yaw_degrees + FLAGS_view_yaw_degrees) * M_PI / 180.0) *
         Rx(kViewPitch);
}

// The mesh's bounding box in the view frame (x right, y up, z towards the
// camera).
void ViewBox(const TriangleMesh& mesh,
             const Eigen::Matrix3d& world_from_view,
             Eigen::Vector3d* min_corner,
             Eigen::Vector3d* max_corner) {
  *min_corner = Eigen::Vector3d::Constant(1e300);
  *max_corner = -*min_corner;
  for (const Eigen::Vector3d& v : mesh.vertices) {
    const Eigen::Vector3d in_view = world_from_view.transpose() * v;
    *min_corner = min_corner->cwiseMin(in_view);
    *max_corner = max_corner->cwiseMax(in_view);
  }
}

// Panel width that lets `mesh` fill a panel of height `panel_height` (at least
// a third of the height, so narrow poses keep some room).
int FittingPanelWidth(const TriangleMesh& mesh,
                      double yaw_degrees,
                      int panel_height) {
  Eigen::Vector3d min_corner, max_corner;
  ViewBox(mesh, WorldFromView(yaw_degrees), &min_corner, &max_corner);
  const Eigen::Vector3d extent = max_corner - min_corner;
  const double width = panel_height * extent.x() / extent.y() +
                       2.0 * (1.0 - kFill) * panel_height;
  return std::max(panel_height / 3, static_cast<int>(std::ceil(width)));
}

// Renders `mesh`, scaled to fill the panel, into image columns [left, left +
// panel_width).
void RenderPanel(const TriangleMesh& mesh,
                 double yaw_degrees,
                 int left,
                 int panel_width,
                 int panel_height,
                 Image<uint8_t>* image) {
  const Eigen::Matrix3d world_from_view = WorldFromView(yaw_degrees);
  Eigen::Vector3d min_corner, max_corner;
  ViewBox(mesh, world_from_view, &min_corner, &max_corner);
  const Eigen::Vector3d center =
      world_from_view * (0.5 * (min_corner + max_corner));
  // Fit the box's front face (nearest the camera, hence largest on screen).
  const double fit_distance =
      kCameraDistance - 0.5 * (max_corner.z() - min_corner.z());
  const double extent_x = max_corner.x() - min_corner.x();
  const double extent_y = max_corner.y() - min_corner.y();
  const int width = kSupersample * panel_width,
            height = kSupersample * panel_height;
  CameraIntrinsics camera;
  camera.width = width;
  camera.height = height;
  camera.fx = camera.fy = std::min(kFill * width * fit_distance / extent_x,
                                   kFill * height * fit_distance / extent_y);
  camera.cx = 0.5 * (width - 1);
  camera.cy = 0.5 * (height - 1);
  // Camera frame x right, y down, z forward: view (x, y, z) -> camera (x, -y,
  // -z), from an eye kCameraDistance in front of the centre.
  Eigen::Isometry3d cam_from_world = Eigen::Isometry3d::Identity();
  cam_from_world.linear() =
      Eigen::Vector3d(1, -1, -1).asDiagonal() * world_from_view.transpose();
  const Eigen::Vector3d eye =
      center + world_from_view * Eigen::Vector3d(0, 0, kCameraDistance);
  cam_from_world.translation() = -(cam_from_world.linear() * eye);
  const Eigen::Isometry3d world_from_cam = cam_from_world.inverse();
  const DepthRender render = RenderDepth(mesh, camera, cam_from_world);
  const std::vector<Eigen::Vector3d> normals = VertexNormals(mesh);

  // Lights in the view frame: a warm key light from the upper left, a cool fill
  // from the right, a sky term from above and a rim light from behind that
  // separates the silhouette from the white background.
  const Eigen::Vector3d key =
      world_from_view * Eigen::Vector3d(-0.6, 0.6, 0.55).normalized();
  const Eigen::Vector3d fill =
      world_from_view * Eigen::Vector3d(0.85, 0.05, 0.5).normalized();
  const Eigen::Vector3d rim =
      world_from_view * Eigen::Vector3d(0.4, 0.3, -1.0).normalized();
  const Eigen::Vector3d key_color(1.0, 0.94, 0.85), fill_color(0.6, 0.68, 0.85);
  const Eigen::Vector3d albedo(0.8, 0.66, 0.56);  // Clay.
  auto shade = [&](int x, int y) -> Eigen::Vector3d {
    const int face = render.face_at(x, y);
    if (face < 0) return Eigen::Vector3d::Ones();  // White background (linear).
    const Eigen::Vector3i& corners = mesh.faces[face];
    const Eigen::Vector3d point =
        world_from_cam * camera.BackProject(x, y, render.depth_at(x, y));
    const Eigen::Vector3d weights = Barycentric(point,
                                                mesh.vertices[corners[0]],
                                                mesh.vertices[corners[1]],
                                                mesh.vertices[corners[2]]);
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();
    for (int c = 0; c < 3; ++c) normal += weights[c] * normals[corners[c]];
    normal.normalize();
    const Eigen::Vector3d to_eye = (eye - point).normalized();
    if (normal.dot(to_eye) < 0.0) normal = mesh.FaceNormal(face);
    const double sky = 0.5 + 0.5 * normal.y();
    const Eigen::Vector3d diffuse =
        0.03 * Eigen::Vector3d::Ones() +
        0.16 * sky * Eigen::Vector3d(0.85, 0.9, 1.0) +
        1.0 * std::max(0.0, normal.dot(key)) * key_color +
        0.28 * std::max(0.0, normal.dot(fill)) * fill_color;
    const Eigen::Vector3d half = (key + to_eye).normalized();
    const double specular =
        0.1 * std::pow(std::max(0.0, normal.dot(half)), 30.0);
    const double rim_light =
        0.3 * std::pow(1.0 - std::max(0.0, normal.dot(to_eye)), 3.0) *
        std::max(0.0, 0.3 + normal.dot(rim));
    return albedo.cwiseProduct(diffuse) +
           Eigen::Vector3d::Constant(specular + rim_light);
  };
  for (int y = 0; y < panel_height; ++y) {
    for (int x = 0; x < panel_width; ++x) {
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      for (int sy = 0; sy < kSupersample; ++sy) {
        for (int sx = 0; sx < kSupersample; ++sx) {
          sum += shade(kSupersample * x + sx, kSupersample * y + sy);
        }
      }
      const Eigen::Vector3d linear = sum / (kSupersample * kSupersample);
      for (int c = 0; c < 3; ++c) {
        // Linear to display (gamma 2.2).
        const double display =
            std::pow(std::clamp(linear[c], 0.0, 1.0), 1.0 / 2.2);
        image->at(left + x, y, c) =
            static_cast<uint8_t>(std::lround(255.0 * display));
      }
    }
  }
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
  std::vector<TriangleMesh> meshes;
  std::vector<int> panel_widths;
  int total_width = 0;
  for (const PreviewPose& pose : poses) {
    meshes.push_back(poser.PosedMesh(pose.pose, Eigen::Vector3d::Zero()));
    const std::string path =
        JoinPath(FLAGS_output_dir, "default_body_" + pose.name + ".ply");
    WriteMesh(path, meshes.back());
    LOG(INFO) << "wrote " << path;
    panel_widths.push_back(FLAGS_panel_width > 0
                               ? FLAGS_panel_width
                               : FittingPanelWidth(meshes.back(),
                                                   pose.view_yaw_degrees,
                                                   FLAGS_panel_height));
    total_width += panel_widths.back();
  }
  Image<uint8_t> preview(total_width, FLAGS_panel_height, 3);
  for (size_t i = 0, left = 0; i < meshes.size();
       left += panel_widths[i], ++i) {
    RenderPanel(meshes[i],
                poses[i].view_yaw_degrees,
                static_cast<int>(left),
                panel_widths[i],
                FLAGS_panel_height,
                &preview);
  }
  const std::string preview_path = JoinPath(FLAGS_output_dir, "preview.png");
  WritePng(preview_path, preview);
  LOG(INFO) << "wrote " << preview_path << " (" << total_width << " x "
            << FLAGS_panel_height
            << "; panels: rest, Da-pose, walk, arms raised, squat)";
  return 0;
}

}  // namespace
}  // namespace pina

int main(int argc, char** argv) {
  return pina::RunTool(
      argc,
      argv,
      "Writes the default body model, posed meshes and a preview image.\n"
      "Usage: pina_body --output_dir=OUT [--betas=b0,b1,...]",
      pina::Main);
}
