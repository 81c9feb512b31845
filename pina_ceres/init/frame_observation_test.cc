#include "pina_ceres/init/frame_observation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <string>
#include <tuple>
#include <vector>

#include "tests/test_util.h"

namespace pina {
namespace {

const CameraIntrinsics kCamera{16, 12, 20, 20, 7.5, 5.5};

// Points on the plane z = 2 at every pixel of the left half.
void LeftHalf(std::vector<Eigen::Vector3d>* points,
              std::vector<Eigen::Vector2i>* pixels) {
  for (int v = 0; v < kCamera.height; ++v) {
    for (int u = 0; u < kCamera.width / 2; ++u) {
      points->push_back(kCamera.BackProject(u, v, 2.0));
      pixels->emplace_back(u, v);
    }
  }
}

TEST(MakeFrameObservation, SubsamplesDeterministicallyIntoTheWorldFrame) {
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2i> pixels;
  LeftHalf(&points, &pixels);
  Eigen::Isometry3d cam_from_world = Eigen::Isometry3d::Identity();
  cam_from_world.translate(Eigen::Vector3d(0.1, -0.2, 3.0));
  cam_from_world.rotate(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitY()));
  const FrameObservation frame = MakeFrameObservation("depth/000002.png",
                                                      points,
                                                      pixels,
                                                      nullptr,
                                                      kCamera,
                                                      cam_from_world,
                                                      20,
                                                      7);
  EXPECT_EQ(frame.name, "depth/000002.png");
  EXPECT_TRUE(frame.usable());
  EXPECT_TRUE(frame.skip_reason.empty());
  ASSERT_EQ(frame.points.size(), 20u);
  // Distinct input points, each moved to the world frame.
  std::set<std::tuple<int, int>> seen;
  for (const Eigen::Vector3d& world : frame.points) {
    const Eigen::Vector3d camera_point = cam_from_world * world;
    EXPECT_NEAR(camera_point.z(), 2.0, 1e-9);
    const Eigen::Vector2d pixel = kCamera.Project(camera_point);
    const int u = static_cast<int>(std::lround(pixel.x()));
    const int v = static_cast<int>(std::lround(pixel.y()));
    EXPECT_NEAR(pixel.x(), u, 1e-6);
    EXPECT_LT(u, kCamera.width / 2);
    seen.insert({u, v});
  }
  EXPECT_EQ(seen.size(), 20u);
  // The same seed draws the same points; another seed others.
  const FrameObservation again = MakeFrameObservation(
      "x", points, pixels, nullptr, kCamera, cam_from_world, 20, 7);
  const FrameObservation other = MakeFrameObservation(
      "x", points, pixels, nullptr, kCamera, cam_from_world, 20, 8);
  EXPECT_EQ(again.points, frame.points);
  EXPECT_NE(other.points, frame.points);
  // Without a mask, the silhouette is the pixels with depth: zero distance
  // inside, positive outside.
  ASSERT_NE(frame.mask_distance, nullptr);
  EXPECT_EQ(frame.mask_distance->At(2, 3), 0.0);
  EXPECT_GT(frame.mask_distance->At(kCamera.width - 1, 3), 0.0);
  // Fewer points than max_points: all of them.
  EXPECT_EQ(MakeFrameObservation(
                "x", points, pixels, nullptr, kCamera, cam_from_world, 1000, 1)
                .points.size(),
            points.size());
}

// A silhouette at 2 m, 1 cm per pixel: a torso (40 x 60 cm) with a flared
// hem below it (a skirt: 40 cm at the waist to 100 cm at the hem, 40 cm
// long), a long thin arm (8 x 50 cm) and a short bump (8 x 10 cm). Only the
// arm is a thin part: the torso and hem are broad, the bump and the hem's
// corners (which the opening rounds off) are short.
TEST(MakeFrameObservation, FlagsPointsOnLongThinPartsOfTheSilhouette) {
  const CameraIntrinsics camera{200, 200, 200, 200, 100, 100};
  Image<uint8_t> mask(camera.width, camera.height);
  const auto inside = [](int u, int v) {
    const bool torso = u >= 60 && u < 100 && v >= 40 && v < 100;
    const double half_width = 20 + 30.0 * (v - 100) / 40;
    const bool hem = v >= 100 && v < 140 && std::abs(u + 0.5 - 80) < half_width;
    const bool arm = u >= 100 && u < 150 && v >= 45 && v < 53;
    const bool bump = u >= 50 && u < 60 && v >= 80 && v < 88;
    return torso || hem || arm || bump;
  };
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2i> pixels;
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      if (!inside(u, v)) continue;
      mask.at(u, v) = 255;
      points.push_back(camera.BackProject(u, v, 2.0));
      pixels.emplace_back(u, v);
    }
  }
  const int all = static_cast<int>(points.size());
  const Eigen::Isometry3d identity = Eigen::Isometry3d::Identity();
  const FrameObservation frame = MakeFrameObservation(
      "depth/000000.png", points, pixels, &mask, camera, identity, all, 1);
  ASSERT_EQ(frame.on_thin_part.size(), points.size());
  int arm_points = 0, thin_arm_points = 0, thin_elsewhere = 0;
  for (int i = 0; i < all; ++i) {
    const Eigen::Vector2d pixel = camera.Project(frame.points[i]);
    const int u = static_cast<int>(std::lround(pixel.x()));
    const int v = static_cast<int>(std::lround(pixel.y()));
    const bool on_arm = u >= 98 && v >= 45 && v < 53;  // With its joint.
    if (!on_arm) {
      thin_elsewhere += frame.on_thin_part[i];
    } else if (u >= 105) {
      ++arm_points;
      thin_arm_points += frame.on_thin_part[i];
    }
  }
  EXPECT_EQ(arm_points, 45 * 8);
  EXPECT_EQ(thin_arm_points, arm_points);
  EXPECT_EQ(thin_elsewhere, 0);
  // Width 0: no point is on a thin part.
  EXPECT_TRUE(MakeFrameObservation(
                  "x", points, pixels, &mask, camera, identity, all, 1, 0.0)
                  .on_thin_part.empty());
}

TEST(UnusableFrameObservation, HasANameAReasonAndNothingToFit) {
  const FrameObservation frame = UnusableFrameObservation(
      "depth/000004.png", "mask/000004.png: the mask is empty");
  EXPECT_FALSE(frame.usable());
  EXPECT_EQ(frame.name, "depth/000004.png");
  EXPECT_EQ(frame.skip_reason, "mask/000004.png: the mask is empty");
  EXPECT_TRUE(frame.points.empty());
  EXPECT_EQ(frame.mask_distance, nullptr);
  EXPECT_FALSE(frame.has_keypoints);
}

// Without a mask, and with a mask that has a pixel but no depth under it.
TEST(MakeFrameObservation, AFrameWithoutPointsIsAnInputErrorNamingIt) {
  Image<uint8_t> mask(kCamera.width, kCamera.height);
  mask.at(3, 3) = 255;
  for (const Image<uint8_t>* frame_mask :
       {static_cast<Image<uint8_t>*>(nullptr), &mask}) {
    const std::string message = InputErrorMessage([&] {
      MakeFrameObservation("depth/000007.png",
                           {},
                           {},
                           frame_mask,
                           kCamera,
                           Eigen::Isometry3d::Identity(),
                           100,
                           1);
    });
    EXPECT_NE(message.find("depth/000007.png: the frame has no valid depth"),
              std::string::npos)
        << message;
  }
}

}  // namespace
}  // namespace pina
