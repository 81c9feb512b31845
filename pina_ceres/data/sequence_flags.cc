// Sequence flag definitions and flagfile-relative path resolution (see
// sequence_flags.h).
#include "pina_ceres/data/sequence_flags.h"

#include <glog/logging.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <vector>

#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"

DEFINE_string(depth_dir, "", "Folder of 16-bit depth PNGs (sorted by name).");
DEFINE_string(
    mask_dir,
    "",
    "Optional folder of person masks (nonzero = person), same stems.");
DEFINE_string(color_dir,
              "",
              "Optional folder of colour images, same stems as the depth.");
DEFINE_double(depth_scale, 0.001, "Metres per depth unit.");
DEFINE_string(cam_from_world,
              "",
              "12 comma-separated values, the camera-from-world transform "
              "[R | t] row by row (world y up; \"1,0,0,0,0,1,0,0,0,0,1,0\" "
              "when the poses are in camera coordinates); empty: pina_synth's "
              "camera.");
DEFINE_string(color_intrinsics,
              "",
              "JSON file as for --intrinsics: the colour camera, when the "
              "colour images are not aligned with the depth (empty: aligned, "
              "the depth camera).");
DEFINE_string(depth_to_color,
              "",
              "12 comma-separated values, the colour-camera-from-depth-camera "
              "transform [R | t] row by row (metres); empty: the identity "
              "(aligned images).");
DEFINE_string(intrinsics,
              "",
              "JSON file {\"fx\",\"fy\",\"cx\",\"cy\",\"width\",\"height\"}; "
              "otherwise --fx --fy --cx --cy.");
DEFINE_double(fx, 0.0, "Focal length x, pixels (when no --intrinsics).");
DEFINE_double(fy, 0.0, "Focal length y, pixels (when no --intrinsics).");
DEFINE_double(cx, 0.0, "Principal point x, pixels (when no --intrinsics).");
DEFINE_double(cy, 0.0, "Principal point y, pixels (when no --intrinsics).");
DEFINE_int32(first_frame,
             0,
             "First frame (index into the sorted depth images).");
DEFINE_int32(last_frame, -1, "Last frame, inclusive; -1 = the last one.");
DEFINE_int32(frame_stride, 1, "Use every n-th frame.");
DEFINE_double(min_depth, 0.1, "Depths below this (metres) are invalid.");
DEFINE_double(max_depth, 10.0, "Depths above this (metres) are invalid.");
DEFINE_string(
    init_poses,
    "",
    "Initial poses .npz: poses (N,72), trans (N,3), betas (B,) or (1,B).");
DEFINE_string(body_model,
              "",
              "SMPL-layout body model .npz; empty = the shipped default.");
DEFINE_double(voxel_size,
              0.0,
              "Voxel-grid down-sampling leaf size, metres; 0 = off.");
DEFINE_int32(outlier_mean_k,
             16,
             "Statistical outlier removal neighbours; 0 = off.");
DEFINE_double(outlier_stddev,
              2.0,
              "Statistical outlier removal threshold, in stddevs.");
DEFINE_int32(normal_neighbors, 16, "Neighbours for PCA normals.");

namespace pina {
namespace {

// Value of `--name=value` (or -name=value) in a flagfile; false when not set
// there.
bool FlagValueInFile(const std::string& flagfile,
                     const std::string& name,
                     std::string* value) {
  std::ifstream stream(flagfile);
  std::string line;
  bool found = false;
  while (std::getline(stream, line)) {
    const size_t start = line.find_first_not_of(" \t");
    if (start == std::string::npos || line[start] != '-') continue;
    const size_t name_start =
        line.compare(start, 2, "--") == 0 ? start + 2 : start + 1;
    const size_t equals = line.find('=', name_start);
    if (equals == std::string::npos ||
        line.substr(name_start, equals - name_start) != name) {
      continue;
    }
    std::string candidate = line.substr(equals + 1);
    const size_t end = candidate.find_last_not_of(" \t\r");
    candidate = end == std::string::npos ? "" : candidate.substr(0, end + 1);
    *value = candidate;  // The last occurrence wins, as in gflags.
    found = true;
  }
  return found;
}

}  // namespace

std::string ResolveFlagPath(const std::string& flag_name) {
  gflags::CommandLineFlagInfo info;
  CHECK(gflags::GetCommandLineFlagInfo(flag_name.c_str(), &info)) << flag_name;
  const std::string value = info.current_value;
  gflags::CommandLineFlagInfo flagfile_info;
  if (value.empty() ||
      !gflags::GetCommandLineFlagInfo("flagfile", &flagfile_info)) {
    return value;
  }
  // --flagfile may list several files separated by commas.
  std::stringstream flagfiles(flagfile_info.current_value);
  std::string flagfile;
  std::string resolved = value;
  while (std::getline(flagfiles, flagfile, ',')) {
    if (flagfile.empty()) continue;
    std::string in_file;
    if (FlagValueInFile(flagfile, flag_name, &in_file) && in_file == value) {
      resolved = ResolvePath(ParentPath(flagfile), value);
    }
  }
  return resolved;
}

namespace {

// A rigid transform flag: 12 comma-separated values, [R | t] row by row.
Eigen::Isometry3d ParseRigidTransformFlag(const std::string& flag,
                                          const std::string& value) {
  std::vector<double> values;
  std::stringstream stream(value);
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
  PINA_INPUT_CHECK(values.size() == 12,
                   "--",
                   flag,
                   ": expected 12 values, got ",
                   values.size());
  Eigen::Isometry3d parsed = Eigen::Isometry3d::Identity();
  parsed.matrix().topRows<3>() =
      Eigen::Map<const Eigen::Matrix<double, 3, 4, Eigen::RowMajor>>(
          values.data());
  const Eigen::Matrix3d r = parsed.linear();
  PINA_INPUT_CHECK(
      (r * r.transpose() - Eigen::Matrix3d::Identity()).norm() < 1e-4 &&
          r.determinant() > 0,
      "--",
      flag,
      ": the 3x3 part is not a rotation");
  return parsed;
}

}  // namespace

bool CamFromWorldFromFlags(Eigen::Isometry3d* cam_from_world) {
  if (FLAGS_cam_from_world.empty()) return false;
  *cam_from_world =
      ParseRigidTransformFlag("cam_from_world", FLAGS_cam_from_world);
  return true;
}

SequenceOptions SequenceOptionsFromFlags() {
  SequenceOptions options;
  options.depth_dir = ResolveFlagPath("depth_dir");
  options.mask_dir = ResolveFlagPath("mask_dir");
  options.color_dir = ResolveFlagPath("color_dir");
  options.color_intrinsics_path = ResolveFlagPath("color_intrinsics");
  if (!FLAGS_depth_to_color.empty()) {
    options.color_from_depth =
        ParseRigidTransformFlag("depth_to_color", FLAGS_depth_to_color);
  }
  options.depth.depth_scale = FLAGS_depth_scale;
  options.depth.min_depth = FLAGS_min_depth;
  options.depth.max_depth = FLAGS_max_depth;
  options.intrinsics_path = ResolveFlagPath("intrinsics");
  options.intrinsics.fx = FLAGS_fx;
  options.intrinsics.fy = FLAGS_fy;
  options.intrinsics.cx = FLAGS_cx;
  options.intrinsics.cy = FLAGS_cy;
  options.first_frame = FLAGS_first_frame;
  options.last_frame = FLAGS_last_frame;
  options.frame_stride = FLAGS_frame_stride;
  options.init_poses_path = ResolveFlagPath("init_poses");
  options.body_model_path = ResolveFlagPath("body_model");
  // --output_dir belongs to each tool (several tools define it); used when
  // defined.
  gflags::CommandLineFlagInfo output_dir_info;
  if (gflags::GetCommandLineFlagInfo("output_dir", &output_dir_info)) {
    options.output_dir = ResolveFlagPath("output_dir");
  }
  options.cleaning.voxel_size = FLAGS_voxel_size;
  options.cleaning.outlier_mean_k = FLAGS_outlier_mean_k;
  options.cleaning.outlier_stddev = FLAGS_outlier_stddev;
  options.normals.num_neighbors = FLAGS_normal_neighbors;
  return options;
}

}  // namespace pina
