// Depth image back-projection (see rgbd_frame.h).
#include "pina_ceres/data/rgbd_frame.h"

#include <glog/logging.h>

#include <utility>

#include "pina_ceres/util/error.h"

namespace pina {

BackProjectedDepth BackProjectDepth(const Image<uint16_t>& depth,
                                    const Image<uint8_t>* mask,
                                    const CameraIntrinsics& camera,
                                    const DepthConversion& conversion,
                                    const std::string& depth_name) {
  CHECK_GT(conversion.depth_scale, 0.0);
  PINA_INPUT_CHECK(depth.width == camera.width && depth.height == camera.height,
                   depth_name,
                   ": depth image is ",
                   depth.width,
                   "x",
                   depth.height,
                   " but the camera intrinsics are for ",
                   camera.width,
                   "x",
                   camera.height);
  if (mask != nullptr) {
    PINA_INPUT_CHECK(mask->width == depth.width && mask->height == depth.height,
                     depth_name,
                     ": mask is ",
                     mask->width,
                     "x",
                     mask->height,
                     " but the depth image is ",
                     depth.width,
                     "x",
                     depth.height);
  }
  BackProjectedDepth result;
  result.points.reserve(depth.pixels.size());
  result.pixels.reserve(depth.pixels.size());
  for (int v = 0; v < depth.height; ++v) {
    for (int u = 0; u < depth.width; ++u) {
      if (mask != nullptr && mask->at(u, v) == 0) continue;
      ++result.num_mask_pixels;
      const uint16_t raw = depth.at(u, v);
      if (raw == 0) continue;
      const double z = conversion.depth_scale * raw;
      if (z < conversion.min_depth || z > conversion.max_depth) continue;
      result.points.push_back(camera.BackProject(u, v, z));
      result.pixels.emplace_back(u, v);
    }
  }
  return result;
}

BackProjectedDepth LoadRgbdPoints(const std::string& depth_path,
                                  const std::string& mask_path,
                                  const CameraIntrinsics& camera,
                                  const DepthConversion& conversion,
                                  Image<uint8_t>* mask_image,
                                  EmptyFramePolicy empty_frames) {
  const Image<uint16_t> depth = ReadDepthPng(depth_path);
  Image<uint8_t> mask;
  if (!mask_path.empty()) mask = ReadMaskPng(mask_path);
  // Sizes are checked first: a wrong-size mask is an error even when empty.
  BackProjectedDepth result =
      BackProjectDepth(depth,
                       mask_path.empty() ? nullptr : &mask,
                       camera,
                       conversion,
                       depth_path);
  if (result.points.empty()) {
    if (!mask_path.empty() && result.num_mask_pixels == 0) {
      result.empty_cause = EmptyFrameCause::kEmptyMask;
      result.empty_reason = StrCat(
          mask_path, ": the mask is empty (no nonzero pixel marks the person)");
    } else {
      result.empty_cause = EmptyFrameCause::kNoValidDepth;
      result.empty_reason = StrCat(depth_path,
                                   ": no valid depth ",
                                   mask_path.empty() ? "" : "inside the mask ",
                                   "in [",
                                   conversion.min_depth,
                                   ", ",
                                   conversion.max_depth,
                                   "] m (depth_scale ",
                                   conversion.depth_scale,
                                   " m per unit)");
    }
    PINA_INPUT_CHECK(empty_frames == EmptyFramePolicy::kKeep,
                     result.empty_reason);
  }
  if (mask_image != nullptr) *mask_image = std::move(mask);
  return result;
}

}  // namespace pina
