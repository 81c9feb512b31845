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
                                  Image<uint8_t>* mask_image) {
  const Image<uint16_t> depth = ReadDepthPng(depth_path);
  Image<uint8_t> mask;
  if (!mask_path.empty()) {
    mask = ReadMaskPng(mask_path);
    bool any_foreground = false;
    for (const uint8_t value : mask.pixels) any_foreground |= value != 0;
    PINA_INPUT_CHECK(any_foreground,
                     mask_path,
                     ": the mask is empty (no nonzero pixel marks the person)");
  }
  BackProjectedDepth result =
      BackProjectDepth(depth,
                       mask_path.empty() ? nullptr : &mask,
                       camera,
                       conversion,
                       depth_path);
  PINA_INPUT_CHECK(!result.points.empty(),
                   depth_path,
                   ": no valid depth ",
                   mask_path.empty() ? "" : "inside the mask ",
                   "in [",
                   conversion.min_depth,
                   ", ",
                   conversion.max_depth,
                   "] m (depth_scale ",
                   conversion.depth_scale,
                   " m per unit)");
  if (mask_image != nullptr) *mask_image = std::move(mask);
  return result;
}

}  // namespace pina
