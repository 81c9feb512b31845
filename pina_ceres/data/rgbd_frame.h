// One RGB-D frame to a camera-frame point cloud: 16-bit depth to metres, depth
// range clipping, the person mask, and back-projection through the pinhole
// intrinsics.
#ifndef PINA_CERES_DATA_RGBD_FRAME_H_
#define PINA_CERES_DATA_RGBD_FRAME_H_

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "pina_ceres/geometry/camera.h"
#include "pina_ceres/io/image_io.h"

namespace pina {

struct DepthConversion {
  double depth_scale =
      0.001;  // Metres per depth unit (0.001: millimetre PNGs).
  double min_depth =
      0.1;  // Valid depths, metres; 0 (no reading) is always invalid.
  double max_depth = 10.0;
};

// What loading does with a frame that has no person points (an all-zero mask,
// or no valid depth inside the mask).
enum class EmptyFramePolicy {
  kThrow,  // An InputError naming the file (a single frame, pina_prepare).
  kKeep,   // No points and `empty_cause`/`empty_reason` set: a sequence of a
           // real recording, where such a frame is skipped with a warning.
};

enum class EmptyFrameCause {
  kNone,          // The frame has points.
  kEmptyMask,     // The mask has no nonzero pixel.
  kNoValidDepth,  // No pixel (inside the mask) has a depth in range.
};

struct BackProjectedDepth {
  std::vector<Eigen::Vector3d>
      points;  // Camera frame, metres, in row-major pixel order.
  std::vector<Eigen::Vector2i> pixels;  // (u, v) of each point.
  int64_t num_mask_pixels =
      0;  // Foreground pixels (all pixels without a mask).
  // Why `points` is empty (LoadRgbdPoints with EmptyFramePolicy::kKeep): the
  // cause, and one line naming the file and what was expected.
  EmptyFrameCause empty_cause = EmptyFrameCause::kNone;
  std::string empty_reason;
};

// Back-projects every pixel with a valid depth (and nonzero mask, when `mask`
// is given). The depth image must match camera.width x camera.height, the mask
// the depth image; both mismatches are InputErrors naming `depth_name`.
BackProjectedDepth BackProjectDepth(
    const Image<uint16_t>& depth,
    const Image<uint8_t>* mask,
    const CameraIntrinsics& camera,
    const DepthConversion& conversion,
    const std::string& depth_name = "depth image");

// Reads depth (and mask when `mask_path` is not empty) and back-projects it;
// `mask_image` (may be null) receives the mask read (empty without one).
// Throws InputError naming the file for unreadable images and size or pixel
// type mismatches. A frame without person points (an all-zero mask, no valid
// depth inside it) is an InputError too with EmptyFramePolicy::kThrow; with
// kKeep it is returned without points, `empty_cause` and `empty_reason` set
// (the message kThrow would throw).
BackProjectedDepth LoadRgbdPoints(
    const std::string& depth_path,
    const std::string& mask_path,
    const CameraIntrinsics& camera,
    const DepthConversion& conversion,
    Image<uint8_t>* mask_image = nullptr,
    EmptyFramePolicy empty_frames = EmptyFramePolicy::kThrow);

}  // namespace pina

#endif  // PINA_CERES_DATA_RGBD_FRAME_H_
