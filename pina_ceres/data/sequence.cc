// Sequence listing and up-front validation (see sequence.h).
#include "pina_ceres/data/sequence.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/core.hpp>
#include <opencv2/core/persistence.hpp>

#include "pina_ceres/io/npz.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"

namespace pina {
namespace {

namespace fs = std::filesystem;

std::string Stem(const std::string& path) {
  return fs::path(path).stem().string();
}
std::string FileName(const std::string& path) {
  return fs::path(path).filename().string();
}

// Stem -> path for the image files of `dir` with any of `extensions`.
std::map<std::string, std::string> FilesByStem(
    const std::string& dir,
    const std::vector<std::string>& extensions,
    const std::string& what) {
  RequireDirectory(dir, what);
  std::map<std::string, std::string> files;
  for (const std::string& extension : extensions) {
    for (const std::string& path : ListFiles(dir, extension)) {
      const auto inserted = files.emplace(Stem(path), path);
      PINA_INPUT_CHECK(inserted.second,
                       what,
                       " '",
                       dir,
                       "' has two images for frame '",
                       Stem(path),
                       "': ",
                       FileName(inserted.first->second),
                       " and ",
                       FileName(path));
    }
  }
  return files;
}

struct PngHeader {
  int width = 0;
  int height = 0;
  int bit_depth = 0;
  int channels = 0;
};

// Reads the IHDR chunk (the first 33 bytes); throws InputError when `path` is
// not a PNG.
PngHeader ReadPngHeader(const std::string& path) {
  std::ifstream stream(path, std::ios::binary);
  PINA_INPUT_CHECK(stream.good(), "cannot open '", path, "' for reading");
  unsigned char bytes[26] = {};
  stream.read(reinterpret_cast<char*>(bytes), sizeof(bytes));
  static const unsigned char kSignature[8] = {
      0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  PINA_INPUT_CHECK(stream.gcount() == sizeof(bytes) &&
                       std::memcmp(bytes, kSignature, 8) == 0 &&
                       std::memcmp(bytes + 12, "IHDR", 4) == 0,
                   path,
                   ": not a PNG file");
  auto be32 = [&](int offset) {
    return (bytes[offset] << 24) | (bytes[offset + 1] << 16) |
           (bytes[offset + 2] << 8) | bytes[offset + 3];
  };
  PngHeader header;
  header.width = be32(16);
  header.height = be32(20);
  header.bit_depth = bytes[24];
  switch (bytes[25]) {  // PNG colour type.
    case 0:
      header.channels = 1;
      break;
    case 2:
      header.channels = 3;
      break;
    case 3:
      header.channels =
          1;  // Palette: decodes to colour, but one index per pixel.
      break;
    case 4:
      header.channels = 2;
      break;
    case 6:
      header.channels = 4;
      break;
    default:
      header.channels = 0;
  }
  return header;
}

void CheckDepthPngHeader(const std::string& path,
                         const CameraIntrinsics& camera) {
  const PngHeader header = ReadPngHeader(path);
  PINA_INPUT_CHECK(header.bit_depth == 16 && header.channels == 1,
                   path,
                   ": expected a 16-bit single-channel depth PNG, got ",
                   header.bit_depth,
                   "-bit ",
                   header.channels,
                   "-channel");
  PINA_INPUT_CHECK(
      header.width == camera.width && header.height == camera.height,
      path,
      ": depth image is ",
      header.width,
      "x",
      header.height,
      " but the camera intrinsics are for ",
      camera.width,
      "x",
      camera.height);
}

double ReadJsonNumber(const cv::FileStorage& storage,
                      const std::string& path,
                      const std::string& key) {
  const cv::FileNode node = storage[key];
  PINA_INPUT_CHECK(!node.empty() && (node.isReal() || node.isInt()),
                   path,
                   ": expected a number for \"",
                   key,
                   "\"",
                   node.empty() ? " (missing)" : "");
  return static_cast<double>(node);
}

}  // namespace

void ValidateIntrinsics(const CameraIntrinsics& camera,
                        const std::string& what) {
  PINA_INPUT_CHECK(std::isfinite(camera.fx) && std::isfinite(camera.fy) &&
                       std::isfinite(camera.cx) && std::isfinite(camera.cy),
                   what,
                   ": camera intrinsics must be finite, got fx=",
                   camera.fx,
                   " fy=",
                   camera.fy,
                   " cx=",
                   camera.cx,
                   " cy=",
                   camera.cy);
  PINA_INPUT_CHECK(camera.fx > 0 && camera.fy > 0,
                   what,
                   ": focal lengths must be positive, got fx=",
                   camera.fx,
                   " fy=",
                   camera.fy);
  PINA_INPUT_CHECK(camera.width > 0 && camera.height > 0,
                   what,
                   ": image size must be positive, got ",
                   camera.width,
                   "x",
                   camera.height);
}

void CheckColorImageSize(const Sequence& sequence,
                         const std::string& path,
                         int width,
                         int height) {
  const CameraIntrinsics& camera = sequence.color_camera;
  if (width == camera.width && height == camera.height) return;
  if (sequence.options.color_intrinsics_path.empty()) {
    throw InputError(StrCat(path,
                            ": colour image is ",
                            width,
                            "x",
                            height,
                            " but the depth images are ",
                            camera.width,
                            "x",
                            camera.height,
                            "; a colour camera that is not aligned with the "
                            "depth needs --color_intrinsics and "
                            "--depth_to_color"));
  }
  throw InputError(StrCat(path,
                          ": colour image is ",
                          width,
                          "x",
                          height,
                          " but --color_intrinsics (",
                          sequence.options.color_intrinsics_path,
                          ") says ",
                          camera.width,
                          "x",
                          camera.height));
}

CameraIntrinsics ReadIntrinsicsJson(const std::string& path) {
  RequireFile(path, "intrinsics file");
  CameraIntrinsics camera;
  try {
    cv::FileStorage storage(
        path, cv::FileStorage::READ | cv::FileStorage::FORMAT_JSON);
    PINA_INPUT_CHECK(
        storage.isOpened(), path, ": cannot parse the intrinsics JSON");
    camera.fx = ReadJsonNumber(storage, path, "fx");
    camera.fy = ReadJsonNumber(storage, path, "fy");
    camera.cx = ReadJsonNumber(storage, path, "cx");
    camera.cy = ReadJsonNumber(storage, path, "cy");
    const double width = ReadJsonNumber(storage, path, "width");
    const double height = ReadJsonNumber(storage, path, "height");
    PINA_INPUT_CHECK(width == std::floor(width) && height == std::floor(height),
                     path,
                     ": width and height must be whole numbers, got ",
                     width,
                     " and ",
                     height);
    camera.width = static_cast<int>(width);
    camera.height = static_cast<int>(height);
  } catch (const cv::Exception& error) {
    // OpenCV's parser reports syntax errors (e.g. a bare NaN) as cv::Exception.
    // Its message spans lines; errors here are one line.
    std::string reason = error.msg;
    std::replace(reason.begin(), reason.end(), '\n', ' ');
    while (!reason.empty() && reason.back() == ' ') reason.pop_back();
    throw InputError(
        StrCat(path, ": cannot parse the intrinsics JSON (", reason, ")"));
  }
  ValidateIntrinsics(camera, path);
  return camera;
}

Sequence OpenSequence(const SequenceOptions& options) {
  Sequence sequence;
  sequence.options = options;
  PINA_INPUT_CHECK(!options.depth_dir.empty(),
                   "no depth folder given (--depth_dir)");
  RequireDirectory(options.depth_dir, "depth folder");
  PINA_INPUT_CHECK(
      std::isfinite(options.depth.depth_scale) && options.depth.depth_scale > 0,
      "depth_scale must be positive, got ",
      options.depth.depth_scale);
  PINA_INPUT_CHECK(options.depth.min_depth >= 0 &&
                       options.depth.max_depth > options.depth.min_depth,
                   "the depth range [min_depth, max_depth] = [",
                   options.depth.min_depth,
                   ", ",
                   options.depth.max_depth,
                   "] m is empty");
  PINA_INPUT_CHECK(options.cleaning.voxel_size >= 0 &&
                       options.cleaning.outlier_mean_k >= 0 &&
                       options.cleaning.outlier_stddev >= 0,
                   "point cloud cleaning options must not be negative");
  PINA_INPUT_CHECK(options.normals.num_neighbors >= 3,
                   "normal estimation needs at least 3 neighbours, got ",
                   options.normals.num_neighbors);

  const std::vector<std::string> depth_files =
      ListFiles(options.depth_dir, ".png");
  PINA_INPUT_CHECK(!depth_files.empty(),
                   "depth folder '",
                   options.depth_dir,
                   "' has no .png files");
  sequence.num_depth_images = static_cast<int>(depth_files.size());

  // Frame selection.
  const int num_images = sequence.num_depth_images;
  const int last = options.last_frame < 0 ? num_images - 1 : options.last_frame;
  PINA_INPUT_CHECK(options.frame_stride >= 1,
                   "frame_stride must be at least 1, got ",
                   options.frame_stride);
  PINA_INPUT_CHECK(options.first_frame >= 0 && options.first_frame <= last &&
                       last < num_images,
                   "the frame range [",
                   options.first_frame,
                   ", ",
                   options.last_frame,
                   "] selects no frame of the ",
                   num_images,
                   " depth images in '",
                   options.depth_dir,
                   "' (valid indices 0..",
                   num_images - 1,
                   ")");

  // Masks and colour images match depth images by stem.
  std::map<std::string, std::string> masks;
  if (!options.mask_dir.empty()) {
    masks = FilesByStem(options.mask_dir, {".png"}, "mask folder");
    PINA_INPUT_CHECK(masks.size() == depth_files.size(),
                     "mask folder '",
                     options.mask_dir,
                     "' has ",
                     masks.size(),
                     " masks but depth folder '",
                     options.depth_dir,
                     "' has ",
                     depth_files.size(),
                     " depth images");
  }
  std::map<std::string, std::string> colors;
  if (!options.color_dir.empty()) {
    colors = FilesByStem(
        options.color_dir, {".png", ".jpg", ".jpeg"}, "colour folder");
  }
  for (int i = options.first_frame; i <= last; i += options.frame_stride) {
    SequenceFrame frame;
    frame.index = i;
    frame.depth_path = depth_files[i];
    const std::string stem = Stem(frame.depth_path);
    if (!options.mask_dir.empty()) {
      const auto mask = masks.find(stem);
      PINA_INPUT_CHECK(mask != masks.end(),
                       frame.depth_path,
                       ": no mask '",
                       stem,
                       ".png' in mask folder '",
                       options.mask_dir,
                       "'");
      frame.mask_path = mask->second;
    }
    if (!options.color_dir.empty()) {
      const auto color = colors.find(stem);
      PINA_INPUT_CHECK(color != colors.end(),
                       frame.depth_path,
                       ": no colour image '",
                       stem,
                       ".png/.jpg' in colour folder '",
                       options.color_dir,
                       "'");
      frame.color_path = color->second;
    }
    sequence.frames.push_back(frame);
  }

  // Intrinsics.
  if (!options.intrinsics_path.empty()) {
    const CameraIntrinsics& flags = options.intrinsics;
    // Both given is ambiguous (which one did the user mean?), so refuse rather
    // than guess.
    PINA_INPUT_CHECK(
        flags.fx == 0 && flags.fy == 0 && flags.cx == 0 && flags.cy == 0,
        "give the intrinsics either as a file (",
        options.intrinsics_path,
        ") or as --fx --fy --cx --cy, not both");
    sequence.camera = ReadIntrinsicsJson(options.intrinsics_path);
  } else {
    sequence.camera = options.intrinsics;
    if (sequence.camera.width == 0 && sequence.camera.height == 0) {
      const PngHeader header =
          ReadPngHeader(sequence.frames.front().depth_path);
      sequence.camera.width = header.width;
      sequence.camera.height = header.height;
    }
    ValidateIntrinsics(sequence.camera,
                       "camera intrinsics (--fx --fy --cx --cy)");
  }

  // The colour camera.
  const bool registered =
      !options.color_intrinsics_path.empty() ||
      !options.color_from_depth.isApprox(Eigen::Isometry3d::Identity(), 1e-12);
  if (options.color_dir.empty()) {
    PINA_INPUT_CHECK(!registered,
                     "colour registration (--color_intrinsics, "
                     "--depth_to_color) given without colour images "
                     "(--color_dir)");
  } else {
    sequence.color_camera =
        options.color_intrinsics_path.empty()
            ? sequence.camera
            : ReadIntrinsicsJson(options.color_intrinsics_path);
  }

  // Pixel types and sizes of every selected image, from the PNG headers.
  for (const SequenceFrame& frame : sequence.frames) {
    CheckDepthPngHeader(frame.depth_path, sequence.camera);
    if (!frame.color_path.empty() &&
        fs::path(frame.color_path).extension() == ".png") {
      const PngHeader header = ReadPngHeader(frame.color_path);
      CheckColorImageSize(
          sequence, frame.color_path, header.width, header.height);
    }
    if (!frame.mask_path.empty()) {
      const PngHeader header = ReadPngHeader(frame.mask_path);
      PINA_INPUT_CHECK(header.channels != 0,
                       frame.mask_path,
                       ": unsupported PNG colour type");
      PINA_INPUT_CHECK(header.width == sequence.camera.width &&
                           header.height == sequence.camera.height,
                       frame.mask_path,
                       ": mask is ",
                       header.width,
                       "x",
                       header.height,
                       " but the depth images are ",
                       sequence.camera.width,
                       "x",
                       sequence.camera.height);
    }
  }

  if (!options.body_model_path.empty())
    RequireFile(options.body_model_path, "body model");

  // Initial poses: one row per selected frame, or one per depth image.
  if (!options.init_poses_path.empty()) {
    PoseSequence all = ReadPoseSequence(options.init_poses_path);
    const int num_rows = static_cast<int>(all.poses.size());
    const int num_selected = static_cast<int>(sequence.frames.size());
    PINA_INPUT_CHECK(num_rows == num_selected || num_rows == num_images,
                     options.init_poses_path,
                     ": has poses for ",
                     num_rows,
                     " frames but the sequence selects ",
                     num_selected,
                     " frames (of ",
                     num_images,
                     " depth images in '",
                     options.depth_dir,
                     "')");
    if (num_rows == num_selected) {
      sequence.initial_poses = std::move(all);
    } else {
      sequence.initial_poses.betas = all.betas;
      for (const SequenceFrame& frame : sequence.frames) {
        sequence.initial_poses.poses.push_back(all.poses[frame.index]);
        sequence.initial_poses.translations.push_back(
            all.translations[frame.index]);
      }
    }
  }
  return sequence;
}

}  // namespace pina
