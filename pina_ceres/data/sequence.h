// An RGB-D sequence on disk: folders of depth PNGs (and optional person masks
// and colour images) matched by file name, camera intrinsics, the frame
// selection, and the initial body poses. OpenSequence validates all of it up
// front, so that tools fail before they write any output.
#ifndef PINA_CERES_DATA_SEQUENCE_H_
#define PINA_CERES_DATA_SEQUENCE_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "pina_ceres/body/motion.h"
#include "pina_ceres/body/skeleton.h"
#include "pina_ceres/data/normals.h"
#include "pina_ceres/data/point_cloud_cleaning.h"
#include "pina_ceres/data/rgbd_frame.h"
#include "pina_ceres/geometry/camera.h"

namespace pina {

// Everything that describes the input. Filled from flags by
// SequenceOptionsFromFlags() (data/sequence_flags.h) or directly by library
// users.
struct SequenceOptions {
  std::string depth_dir;  // Required: *.png, 16-bit, sorted by name.
  std::string mask_dir;   // Optional: one mask per depth image, same file stem.
  std::string
      color_dir;  // Optional: one colour image per depth image, same file stem.
  // Registration of the colour images to the depth: the colour camera's
  // intrinsics (JSON as for intrinsics_path; empty: the colour images are
  // aligned with the depth, the depth camera's intrinsics and size) and the
  // transform from the depth camera's frame to the colour camera's (identity:
  // aligned).
  std::string color_intrinsics_path;
  Eigen::Isometry3d color_from_depth = Eigen::Isometry3d::Identity();
  DepthConversion depth;  // Scale and valid range.
  // Intrinsics from a JSON file {"fx","fy","cx","cy","width","height"} when not
  // empty; otherwise `intrinsics`, where width/height 0 means "size of the
  // first depth image".
  std::string intrinsics_path;
  CameraIntrinsics intrinsics;
  // Frames [first_frame, last_frame] (indices into the sorted depth files; -1:
  // the last one), every frame_stride-th.
  int first_frame = 0;
  int last_frame = -1;
  int frame_stride = 1;
  // Optional .npz with poses (N, 72) [or (N, 156), AMASS layout], trans (N, 3)
  // and optionally betas (B,) or (1, B); N = the number of selected frames, or
  // the number of depth images (then the selected rows are used).
  std::string init_poses_path;
  std::string body_model_path;  // Empty: the shipped default body.
  std::string output_dir;
  PointCloudCleaningOptions cleaning;
  NormalEstimationOptions normals;
};

struct SequenceFrame {
  int index = 0;  // Position among the sorted depth images.
  std::string depth_path;
  std::string mask_path;   // Empty without a mask folder.
  std::string color_path;  // Empty without a colour folder.
};

struct Sequence {
  SequenceOptions options;
  CameraIntrinsics camera;
  // With a colour folder: the colour images' camera (`camera` when they are
  // aligned with the depth).
  CameraIntrinsics color_camera;
  int num_depth_images = 0;
  std::vector<SequenceFrame> frames;  // The selected frames.
  PoseSequence
      initial_poses;  // One per selected frame; empty without init_poses_path.
};

// Lists and validates the sequence: folders exist; masks/colours match the
// depth images by stem; every selected depth PNG and mask has the right pixel
// type and every colour PNG the colour camera's size (PNG header check, no
// decoding; JPEGs are checked when read, CheckColorImageSize); colour
// registration without a colour folder is an error; intrinsics are finite and
// positive; the frame range is not empty; initial poses have the right shapes,
// finite values and one row per frame. Throws InputError with a one-line
// message naming the offending file.
Sequence OpenSequence(const SequenceOptions& options);

// Throws InputError naming `path` unless a colour image of width x height
// fits sequence.color_camera (saying which flags register a colour camera
// that is not aligned with the depth).
void CheckColorImageSize(const Sequence& sequence,
                         const std::string& path,
                         int width,
                         int height);

// {"fx":..,"fy":..,"cx":..,"cy":..,"width":..,"height":..} (read with
// cv::FileStorage).
CameraIntrinsics ReadIntrinsicsJson(const std::string& path);
// Throws InputError naming `what` unless fx, fy > 0, all finite, width/height >
// 0.
void ValidateIntrinsics(const CameraIntrinsics& camera,
                        const std::string& what);

}  // namespace pina

#endif  // PINA_CERES_DATA_SEQUENCE_H_
