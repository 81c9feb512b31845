#include "pina_ceres/data/rgbd_frame.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

namespace pina {
namespace {

CameraIntrinsics TestCamera() {
  CameraIntrinsics camera;
  camera.width = 64;
  camera.height = 48;
  camera.fx = 60.0;
  camera.fy = 62.0;
  camera.cx = 31.5;
  camera.cy = 23.0;
  return camera;
}

// Depth (millimetres) of the plane z = 1.2 + 0.3 x seen through TestCamera:
// z = 1.2 + 0.3 (u - cx) z / fx  =>  z = 1.2 / (1 - 0.3 (u - cx) / fx).
double PlaneDepth(const CameraIntrinsics& camera, int u) {
  return 1.2 / (1.0 - 0.3 * (u - camera.cx) / camera.fx);
}

TEST(RgbdFrame, BackProjectsAPlaneFromASixteenBitPng) {
  const std::string dir = MakeTestDir();
  const CameraIntrinsics camera = TestCamera();
  Image<uint16_t> depth(camera.width, camera.height);
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      depth.at(u, v) =
          static_cast<uint16_t>(std::lround(1000.0 * PlaneDepth(camera, u)));
    }
  }
  depth.at(3, 4) = 0;      // No reading.
  depth.at(5, 6) = 20000;  // 20 m: beyond max_depth.
  Image<uint8_t> mask(camera.width, camera.height);
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width / 2; ++u) mask.at(u, v) = 255;
  }
  WriteDepthPng(JoinPath(dir, "000000.png"), depth);
  WritePng(JoinPath(dir, "mask.png"), mask);

  DepthConversion conversion;
  conversion.max_depth = 5.0;
  const BackProjectedDepth result = LoadRgbdPoints(JoinPath(dir, "000000.png"),
                                                   JoinPath(dir, "mask.png"),
                                                   camera,
                                                   conversion);
  EXPECT_EQ(result.num_mask_pixels, camera.width / 2 * camera.height);
  EXPECT_EQ(result.points.size(),
            static_cast<size_t>(result.num_mask_pixels - 2));
  ASSERT_EQ(result.pixels.size(), result.points.size());
  for (size_t i = 0; i < result.points.size(); ++i) {
    const int u = result.pixels[i].x();
    const int v = result.pixels[i].y();
    ASSERT_LT(u, camera.width / 2);
    const double z = PlaneDepth(camera, u);
    const Eigen::Vector3d expected(
        (u - camera.cx) * z / camera.fx, (v - camera.cy) * z / camera.fy, z);
    // Millimetre quantisation: at most 0.5 mm in depth, proportionally less
    // laterally.
    ASSERT_LT((result.points[i] - expected).norm(), 0.0006) << u << " " << v;
    // And the point lies on the plane z = 1.2 + 0.3 x.
    ASSERT_NEAR(result.points[i].z(), 1.2 + 0.3 * result.points[i].x(), 0.0006);
  }
}

TEST(RgbdFrame, EmptyMaskAndEmptyFrameNameTheFile) {
  const std::string dir = MakeTestDir();
  const CameraIntrinsics camera = TestCamera();
  Image<uint16_t> depth(camera.width, camera.height);
  for (uint16_t& value : depth.pixels) value = 1500;
  WriteDepthPng(JoinPath(dir, "depth.png"), depth);
  WritePng(JoinPath(dir, "empty_mask.png"),
           Image<uint8_t>(camera.width, camera.height));
  const std::string mask_message = InputErrorMessage([&] {
    LoadRgbdPoints(JoinPath(dir, "depth.png"),
                   JoinPath(dir, "empty_mask.png"),
                   camera,
                   {});
  });
  EXPECT_NE(mask_message.find("empty_mask.png"), std::string::npos)
      << mask_message;
  EXPECT_NE(mask_message.find("empty"), std::string::npos) << mask_message;

  DepthConversion far_only;
  far_only.min_depth = 3.0;
  const std::string range_message = InputErrorMessage([&] {
    LoadRgbdPoints(JoinPath(dir, "depth.png"), "", camera, far_only);
  });
  EXPECT_NE(range_message.find("depth.png: no valid depth"), std::string::npos)
      << range_message;
}

TEST(RgbdFrame, EmptyFramesCanBeKeptWithTheirCause) {
  const std::string dir = MakeTestDir();
  const CameraIntrinsics camera = TestCamera();
  Image<uint16_t> depth(camera.width, camera.height);
  for (uint16_t& value : depth.pixels) value = 1500;
  WriteDepthPng(JoinPath(dir, "depth.png"), depth);
  WriteDepthPng(JoinPath(dir, "zero_depth.png"),
                Image<uint16_t>(camera.width, camera.height));
  WritePng(JoinPath(dir, "empty_mask.png"),
           Image<uint8_t>(camera.width, camera.height));
  Image<uint8_t> mask(camera.width, camera.height);
  mask.at(2, 3) = 255;
  WritePng(JoinPath(dir, "mask.png"), mask);

  // Each kept frame carries the message kThrow throws.
  const auto expect_kept = [&](const std::string& depth_name,
                               const std::string& mask_name,
                               EmptyFrameCause cause,
                               const std::string& reason_part) {
    const std::string depth_path = JoinPath(dir, depth_name);
    const std::string mask_path =
        mask_name.empty() ? "" : JoinPath(dir, mask_name);
    Image<uint8_t> mask_read;
    const BackProjectedDepth kept = LoadRgbdPoints(
        depth_path, mask_path, camera, {}, &mask_read, EmptyFramePolicy::kKeep);
    EXPECT_TRUE(kept.points.empty());
    EXPECT_EQ(kept.empty_cause, cause) << depth_name;
    EXPECT_NE(kept.empty_reason.find(reason_part), std::string::npos)
        << kept.empty_reason;
    EXPECT_EQ(InputErrorMessage(
                  [&] { LoadRgbdPoints(depth_path, mask_path, camera, {}); }),
              kept.empty_reason);
    EXPECT_EQ(mask_read.width, mask_name.empty() ? 0 : camera.width);
  };
  expect_kept("depth.png",
              "empty_mask.png",
              EmptyFrameCause::kEmptyMask,
              JoinPath(dir, "empty_mask.png") + ": the mask is empty");
  expect_kept("zero_depth.png",
              "empty_mask.png",
              EmptyFrameCause::kEmptyMask,
              JoinPath(dir, "empty_mask.png") + ": the mask is empty");
  expect_kept(
      "zero_depth.png",
      "mask.png",
      EmptyFrameCause::kNoValidDepth,
      JoinPath(dir, "zero_depth.png") + ": no valid depth inside the mask");
  expect_kept("zero_depth.png",
              "",
              EmptyFrameCause::kNoValidDepth,
              JoinPath(dir, "zero_depth.png") + ": no valid depth in [");

  // A frame with points has no cause.
  const BackProjectedDepth full = LoadRgbdPoints(JoinPath(dir, "depth.png"),
                                                 JoinPath(dir, "mask.png"),
                                                 camera,
                                                 {},
                                                 nullptr,
                                                 EmptyFramePolicy::kKeep);
  EXPECT_EQ(full.points.size(), 1u);
  EXPECT_EQ(full.empty_cause, EmptyFrameCause::kNone);
  EXPECT_TRUE(full.empty_reason.empty());

  // A wrong-size mask stays an error, empty or not.
  WritePng(JoinPath(dir, "small_mask.png"), Image<uint8_t>(5, 5));
  EXPECT_NE(InputErrorMessage([&] {
              LoadRgbdPoints(JoinPath(dir, "depth.png"),
                             JoinPath(dir, "small_mask.png"),
                             camera,
                             {},
                             nullptr,
                             EmptyFramePolicy::kKeep);
            }).find("mask is 5x5"),
            std::string::npos);
}

TEST(RgbdFrame, RejectsEightBitDepthAndSizeMismatch) {
  const std::string dir = MakeTestDir();
  const CameraIntrinsics camera = TestCamera();
  WritePng(JoinPath(dir, "rgb.png"),
           Image<uint8_t>(camera.width, camera.height, 3));
  const std::string message = InputErrorMessage(
      [&] { LoadRgbdPoints(JoinPath(dir, "rgb.png"), "", camera, {}); });
  EXPECT_NE(
      message.find(
          "rgb.png: expected a 16-bit single-channel depth PNG, got 8-bit"),
      std::string::npos)
      << message;

  WriteDepthPng(JoinPath(dir, "small.png"), Image<uint16_t>(10, 10));
  const std::string size_message = InputErrorMessage(
      [&] { LoadRgbdPoints(JoinPath(dir, "small.png"), "", camera, {}); });
  EXPECT_NE(size_message.find("small.png: depth image is 10x10"),
            std::string::npos)
      << size_message;
}

}  // namespace
}  // namespace pina
