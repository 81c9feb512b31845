#include "pina_ceres/init/frame_observation.h"

#include <glog/logging.h>

#include <algorithm>
#include <numeric>
#include <random>

#include "pina_ceres/util/error.h"

namespace pina {

FrameObservation MakeFrameObservation(
    const std::string& name,
    const std::vector<Eigen::Vector3d>& points_in_camera,
    const std::vector<Eigen::Vector2i>& pixels,
    const Image<uint8_t>* mask,
    const CameraIntrinsics& camera,
    const Eigen::Isometry3d& cam_from_world,
    int max_points,
    uint64_t seed) {
  PINA_INPUT_CHECK(!points_in_camera.empty(),
                   name,
                   ": the frame has no valid depth points to fit the body to");
  CHECK_GT(max_points, 0);
  FrameObservation frame;
  frame.name = name;
  std::vector<int> order(points_in_camera.size());
  std::iota(order.begin(), order.end(), 0);
  const int count =
      std::min<int>(max_points, static_cast<int>(points_in_camera.size()));
  std::mt19937_64 random(seed);
  for (int i = 0; i < count; ++i) {
    std::uniform_int_distribution<int> pick(i,
                                            static_cast<int>(order.size()) - 1);
    std::swap(order[i], order[pick(random)]);
  }
  const Eigen::Isometry3d world_from_cam = cam_from_world.inverse();
  frame.points.reserve(count);
  for (int i = 0; i < count; ++i) {
    frame.points.push_back(world_from_cam * points_in_camera[order[i]]);
  }
  if (mask != nullptr) {
    frame.mask_distance = std::make_shared<MaskDistanceMap>(*mask);
  } else {
    Image<uint8_t> valid(camera.width, camera.height);
    for (const Eigen::Vector2i& pixel : pixels) {
      valid.at(pixel.x(), pixel.y()) = 255;
    }
    frame.mask_distance = std::make_shared<MaskDistanceMap>(valid);
  }
  return frame;
}

FrameObservation UnusableFrameObservation(const std::string& name,
                                          const std::string& reason) {
  CHECK(!reason.empty()) << name;
  FrameObservation frame;
  frame.name = name;
  frame.skip_reason = reason;
  return frame;
}

}  // namespace pina
