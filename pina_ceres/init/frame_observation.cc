#include "pina_ceres/init/frame_observation.h"

#include <glog/logging.h>

#include <algorithm>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <random>

#include "pina_ceres/util/error.h"

namespace pina {
namespace {

// Per point of `order[0, count)`: whether its pixel lies in `mask` (nonzero =
// person) but not in the mask's opening with a disc `width` metres across at
// the points' median depth (a part narrower than the disc).
std::vector<bool> OnThinPart(const Image<uint8_t>& mask,
                             const std::vector<Eigen::Vector3d>& points,
                             const std::vector<Eigen::Vector2i>& pixels,
                             const std::vector<int>& order,
                             int count,
                             const CameraIntrinsics& camera,
                             double width) {
  std::vector<double> depths(points.size());
  for (size_t i = 0; i < points.size(); ++i) depths[i] = points[i].z();
  std::nth_element(
      depths.begin(), depths.begin() + depths.size() / 2, depths.end());
  const double median_depth = depths[depths.size() / 2];
  const double radius_pixels =
      0.5 * width * 0.5 * (camera.fx + camera.fy) / median_depth;
  if (!(radius_pixels >= 1)) return std::vector<bool>(count, false);
  const int radius = static_cast<int>(std::lround(radius_pixels));
  cv::Mat person(mask.height, mask.width, CV_8UC1);
  for (int y = 0; y < mask.height; ++y) {
    for (int x = 0; x < mask.width; ++x) {
      person.at<uint8_t>(y, x) = mask.at(x, y) != 0 ? 255 : 0;
    }
  }
  cv::Mat opened;
  cv::morphologyEx(
      person,
      opened,
      cv::MORPH_OPEN,
      cv::getStructuringElement(cv::MORPH_ELLIPSE,
                                cv::Size(2 * radius + 1, 2 * radius + 1)));
  // What the opening removed, in connected parts; a limb is long (an arm, a
  // shin below a hem), while the opening also rounds off a garment's corners
  // (a skirt's hem seen from the front), which are short: only parts at least
  // kMinLength disc radii long (their bounding box's longer side) count.
  constexpr double kMinLength = 3.0;
  cv::Mat removed = person & ~opened;
  cv::Mat labels, stats, centroids;
  const int num_labels =
      cv::connectedComponentsWithStats(removed, labels, stats, centroids, 8);
  std::vector<bool> long_part(num_labels, false);
  for (int label = 1; label < num_labels; ++label) {
    const int extent = std::max(stats.at<int>(label, cv::CC_STAT_WIDTH),
                                stats.at<int>(label, cv::CC_STAT_HEIGHT));
    long_part[label] = extent >= kMinLength * radius_pixels;
  }
  std::vector<bool> thin(count);
  for (int i = 0; i < count; ++i) {
    const Eigen::Vector2i& pixel = pixels[order[i]];
    thin[i] = long_part[labels.at<int>(pixel.y(), pixel.x())];
  }
  return thin;
}

}  // namespace

FrameObservation MakeFrameObservation(
    const std::string& name,
    const std::vector<Eigen::Vector3d>& points_in_camera,
    const std::vector<Eigen::Vector2i>& pixels,
    const Image<uint8_t>* mask,
    const CameraIntrinsics& camera,
    const Eigen::Isometry3d& cam_from_world,
    int max_points,
    uint64_t seed,
    double thin_part_width) {
  PINA_INPUT_CHECK(!points_in_camera.empty(),
                   name,
                   ": the frame has no valid depth points to fit the body to");
  CHECK_GT(max_points, 0);
  CHECK_EQ(pixels.size(), points_in_camera.size()) << name;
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
  Image<uint8_t> valid;
  if (mask == nullptr) {
    valid = Image<uint8_t>(camera.width, camera.height);
    for (const Eigen::Vector2i& pixel : pixels) {
      valid.at(pixel.x(), pixel.y()) = 255;
    }
  }
  const Image<uint8_t>& person = mask != nullptr ? *mask : valid;
  frame.mask_distance = std::make_shared<MaskDistanceMap>(person);
  frame.mask_row_pixels.assign(person.height, 0);
  for (int y = 0; y < person.height; ++y) {
    for (int x = 0; x < person.width; ++x) {
      frame.mask_row_pixels[y] += person.at(x, y) != 0;
    }
  }
  if (thin_part_width > 0) {
    frame.on_thin_part = OnThinPart(person,
                                    points_in_camera,
                                    pixels,
                                    order,
                                    count,
                                    camera,
                                    thin_part_width);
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
