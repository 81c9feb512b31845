#include "pina_ceres/data/sequence.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>

#include "pina_ceres/data/prepared_frame.h"
#include "pina_ceres/io/image_io.h"
#include "pina_ceres/io/npz.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

namespace pina {
namespace {

#define EXPECT_CONTAINS(text, part) \
  EXPECT_NE(std::string(text).find(part), std::string::npos) << (text)

constexpr int kWidth = 40;
constexpr int kHeight = 30;

std::string FrameName(int i) {
  char name[16];
  std::snprintf(name, sizeof(name), "%06d.png", i);
  return name;
}

void WriteIntrinsics(const std::string& path, const std::string& fx) {
  std::ofstream(path) << "{\"fx\": " << fx
                      << ", \"fy\": 40.0, \"cx\": 19.5, \"cy\": 14.5, "
                      << "\"width\": " << kWidth << ", \"height\": " << kHeight
                      << "}\n";
}

void WritePoses(const std::string& path,
                int num_frames,
                int pose_columns = 72) {
  NpzArchive arrays;
  arrays["poses"].shape = {num_frames, pose_columns};
  arrays["poses"].values.assign(num_frames * pose_columns, 0.0);
  for (int i = 0; i < num_frames; ++i)
    arrays["poses"].values[i * pose_columns] = i;
  arrays["trans"].shape = {num_frames, 3};
  arrays["trans"].values.assign(num_frames * 3, 0.5);
  arrays["betas"].shape = {1, 10};
  arrays["betas"].values.assign(10, 0.1);
  WriteNpz(path, arrays);
}

// dir/{depth,mask}/00000i.png (a plane at 1 m, mask = left half) and
// dir/camera.json.
SequenceOptions MakeSequence(const std::string& dir, int num_frames) {
  CreateDirectories(JoinPath(dir, "depth"));
  CreateDirectories(JoinPath(dir, "mask"));
  Image<uint16_t> depth(kWidth, kHeight);
  for (uint16_t& value : depth.pixels) value = 1000;
  Image<uint8_t> mask(kWidth, kHeight);
  for (int v = 0; v < kHeight; ++v) {
    for (int u = 0; u < kWidth / 2; ++u) mask.at(u, v) = 1;
  }
  for (int i = 0; i < num_frames; ++i) {
    WriteDepthPng(JoinPath(dir, "depth/" + FrameName(i)), depth);
    WritePng(JoinPath(dir, "mask/" + FrameName(i)), mask);
  }
  WriteIntrinsics(JoinPath(dir, "camera.json"), "40.0");
  SequenceOptions options;
  options.depth_dir = JoinPath(dir, "depth");
  options.mask_dir = JoinPath(dir, "mask");
  options.intrinsics_path = JoinPath(dir, "camera.json");
  return options;
}

TEST(Sequence, OpensAValidSequence) {
  const std::string dir = MakeTestDir();
  SequenceOptions options = MakeSequence(dir, 5);
  options.first_frame = 1;
  options.frame_stride = 2;
  WritePoses(JoinPath(dir, "poses.npz"), 5);  // One row per depth image.
  options.init_poses_path = JoinPath(dir, "poses.npz");
  const Sequence sequence = OpenSequence(options);
  EXPECT_EQ(sequence.num_depth_images, 5);
  ASSERT_EQ(sequence.frames.size(), 2u);  // Frames 1 and 3.
  EXPECT_EQ(sequence.frames[0].index, 1);
  EXPECT_EQ(sequence.frames[1].index, 3);
  EXPECT_EQ(sequence.frames[1].mask_path, JoinPath(dir, "mask/000003.png"));
  EXPECT_EQ(sequence.camera.width, kWidth);
  EXPECT_EQ(sequence.camera.fx, 40.0);
  ASSERT_EQ(sequence.initial_poses.poses.size(), 2u);
  EXPECT_EQ(sequence.initial_poses.poses[1][0], 3.0);  // Row of frame 3.
  EXPECT_EQ(sequence.initial_poses.translations[0],
            Eigen::Vector3d::Constant(0.5));
  EXPECT_EQ(sequence.initial_poses.betas.size(), 10);

  // One row per selected frame works too; --fx.. without a size take the PNG's
  // size.
  WritePoses(JoinPath(dir, "poses2.npz"), 2);
  options.init_poses_path = JoinPath(dir, "poses2.npz");
  options.intrinsics_path.clear();
  options.intrinsics.fx = options.intrinsics.fy = 40;
  options.intrinsics.cx = 20;
  options.intrinsics.cy = 15;
  const Sequence second = OpenSequence(options);
  EXPECT_EQ(second.initial_poses.poses[1][0], 1.0);
  EXPECT_EQ(second.camera.width, kWidth);
  EXPECT_EQ(second.camera.height, kHeight);

  // Prepared frames: points inside the mask on the plane z = 1, normals towards
  // the camera.
  const std::vector<PreparedFrame> prepared = PrepareFrames(second);
  ASSERT_EQ(prepared.size(), 2u);
  EXPECT_EQ(prepared[1].frame_index, 3);
  EXPECT_EQ(prepared[1].stats.raw_points, kWidth / 2 * kHeight);
  EXPECT_EQ(prepared[1].points.size(), prepared[1].normals.size());
  for (size_t i = 0; i < prepared[1].points.size(); ++i) {
    EXPECT_NEAR(prepared[1].points[i].z(), 1.0, 1e-9);
    EXPECT_LT(prepared[1].points[i].x(), 0.0);
    EXPECT_NEAR(prepared[1].normals[i].z(), -1.0, 1e-6);
  }
}

TEST(Sequence, MissingDepthFolder) {
  SequenceOptions options;
  options.depth_dir = "/nonexistent/seq/depth";
  EXPECT_CONTAINS(InputErrorMessage([&] { OpenSequence(options); }),
                  "/nonexistent/seq/depth");
}

TEST(Sequence, EightBitDepthPngIsRejectedUpFront) {
  const std::string dir = MakeTestDir();
  const SequenceOptions options = MakeSequence(dir, 3);
  WritePng(JoinPath(dir, "depth/000002.png"),
           Image<uint8_t>(kWidth, kHeight, 3));
  const std::string message = InputErrorMessage([&] { OpenSequence(options); });
  EXPECT_CONTAINS(
      message, "depth/000002.png: expected a 16-bit single-channel depth PNG");
  EXPECT_CONTAINS(message, "got 8-bit 3-channel");
}

TEST(Sequence, PoseCountMismatchNamesBothCountsAndTheFile) {
  const std::string dir = MakeTestDir();
  SequenceOptions options = MakeSequence(dir, 4);
  options.last_frame = 2;  // Selects 3 of 4.
  WritePoses(JoinPath(dir, "poses.npz"), 5);
  options.init_poses_path = JoinPath(dir, "poses.npz");
  const std::string message = InputErrorMessage([&] { OpenSequence(options); });
  EXPECT_CONTAINS(message, "poses.npz");
  EXPECT_CONTAINS(message, "5 frames");
  EXPECT_CONTAINS(message, "selects 3 frames");
}

TEST(Sequence, BadPoseArrays) {
  const std::string dir = MakeTestDir();
  SequenceOptions options = MakeSequence(dir, 2);
  WritePoses(JoinPath(dir, "short.npz"), 2, 69);
  options.init_poses_path = JoinPath(dir, "short.npz");
  const std::string shape_message =
      InputErrorMessage([&] { OpenSequence(options); });
  EXPECT_CONTAINS(shape_message, "short.npz: array 'poses' has shape (2, 69)");

  NpzArchive arrays;
  arrays["poses"].shape = {2, 72};
  arrays["poses"].values.assign(144, 0.0);
  arrays["poses"].values[80] = std::numeric_limits<double>::quiet_NaN();
  arrays["trans"].shape = {2, 3};
  arrays["trans"].values.assign(6, 0.0);
  WriteNpz(JoinPath(dir, "nan.npz"), arrays);
  options.init_poses_path = JoinPath(dir, "nan.npz");
  const std::string nan_message =
      InputErrorMessage([&] { OpenSequence(options); });
  EXPECT_CONTAINS(nan_message, "nan.npz: array 'poses' has a non-finite value");

  arrays["poses"].values[80] = 0.0;
  arrays["trans"].shape = {3, 2};
  WriteNpz(JoinPath(dir, "trans.npz"), arrays);
  options.init_poses_path = JoinPath(dir, "trans.npz");
  EXPECT_CONTAINS(InputErrorMessage([&] { OpenSequence(options); }),
                  "trans.npz");
}

TEST(Sequence, TruncatedPoseFile) {
  const std::string dir = MakeTestDir();
  SequenceOptions options = MakeSequence(dir, 2);
  const std::string path = JoinPath(dir, "poses.npz");
  WritePoses(path, 2);
  std::filesystem::resize_file(path, std::filesystem::file_size(path) / 2);
  options.init_poses_path = path;
  EXPECT_CONTAINS(InputErrorMessage([&] { OpenSequence(options); }),
                  "poses.npz");
}

TEST(Sequence, NanOrNegativeIntrinsics) {
  const std::string dir = MakeTestDir();
  SequenceOptions options = MakeSequence(dir, 2);
  WriteIntrinsics(options.intrinsics_path, "NaN");
  EXPECT_CONTAINS(InputErrorMessage([&] { OpenSequence(options); }),
                  "camera.json");
  WriteIntrinsics(options.intrinsics_path, "\"fast\"");
  EXPECT_CONTAINS(InputErrorMessage([&] { OpenSequence(options); }),
                  "camera.json: expected a number for \"fx\"");
  WriteIntrinsics(options.intrinsics_path, "-40");
  EXPECT_CONTAINS(InputErrorMessage([&] { OpenSequence(options); }),
                  "camera.json: focal lengths must be positive");

  SequenceOptions both = options;
  both.intrinsics.fx = 40;
  EXPECT_CONTAINS(InputErrorMessage([&] { OpenSequence(both); }), "not both");

  options.intrinsics_path.clear();
  options.intrinsics.fx = std::numeric_limits<double>::quiet_NaN();
  options.intrinsics.fy = 40;
  EXPECT_CONTAINS(InputErrorMessage([&] { OpenSequence(options); }),
                  "must be finite");
}

TEST(Sequence, MaskCountOrNameMismatch) {
  const std::string dir = MakeTestDir();
  const SequenceOptions options = MakeSequence(dir, 3);
  std::filesystem::remove(JoinPath(dir, "mask/000001.png"));
  const std::string count_message =
      InputErrorMessage([&] { OpenSequence(options); });
  EXPECT_CONTAINS(count_message, "has 2 masks");
  EXPECT_CONTAINS(count_message, "3 depth images");

  WritePng(JoinPath(dir, "mask/other.png"), Image<uint8_t>(kWidth, kHeight));
  EXPECT_CONTAINS(InputErrorMessage([&] { OpenSequence(options); }),
                  "000001.png: no mask '000001.png'");
}

// Colour images must have the depth's size unless a colour camera is given
// (--color_intrinsics), whose size they must have then; registration without
// colour images is an error.
TEST(Sequence, ColourImagesHaveTheColourCamerasSize) {
  const std::string dir = MakeTestDir();
  SequenceOptions options = MakeSequence(dir, 2);
  CreateDirectories(JoinPath(dir, "color"));
  options.color_dir = JoinPath(dir, "color");
  for (int i = 0; i < 2; ++i) {
    WritePng(JoinPath(dir, "color/" + FrameName(i)),
             Image<uint8_t>(kWidth, kHeight, 3));
  }
  const Sequence aligned = OpenSequence(options);
  EXPECT_EQ(aligned.color_camera.width, kWidth);
  EXPECT_EQ(aligned.color_camera.fx, aligned.camera.fx);

  WritePng(JoinPath(dir, "color/" + FrameName(1)),
           Image<uint8_t>(2 * kWidth, 2 * kHeight, 3));
  const std::string message = InputErrorMessage([&] { OpenSequence(options); });
  EXPECT_CONTAINS(message,
                  "color/000001.png: colour image is 80x60 but the "
                  "depth images are 40x30");
  EXPECT_CONTAINS(message, "--color_intrinsics and --depth_to_color");

  // A colour camera of twice the resolution: the same files are right.
  std::ofstream(JoinPath(dir, "color.json"))
      << "{\"fx\": 80.0, \"fy\": 80.0, \"cx\": 39.5, \"cy\": 29.5, "
         "\"width\": 80, \"height\": 60}\n";
  options.color_intrinsics_path = JoinPath(dir, "color.json");
  EXPECT_CONTAINS(InputErrorMessage([&] { OpenSequence(options); }),
                  "color/000000.png: colour image is 40x30 but "
                  "--color_intrinsics");
  WritePng(JoinPath(dir, "color/" + FrameName(0)),
           Image<uint8_t>(2 * kWidth, 2 * kHeight, 3));
  EXPECT_EQ(OpenSequence(options).color_camera.width, 80);

  options.color_dir.clear();
  EXPECT_CONTAINS(InputErrorMessage([&] { OpenSequence(options); }),
                  "without colour images");
}

TEST(Sequence, EmptyMaskNamesTheMask) {
  const std::string dir = MakeTestDir();
  const SequenceOptions options = MakeSequence(dir, 2);
  WritePng(JoinPath(dir, "mask/000001.png"), Image<uint8_t>(kWidth, kHeight));
  const Sequence sequence = OpenSequence(options);
  EXPECT_CONTAINS(InputErrorMessage([&] { PrepareFrames(sequence); }),
                  "mask/000001.png: the mask is empty");
}

TEST(Sequence, EmptyFramesCanBeKeptWithoutPoints) {
  const std::string dir = MakeTestDir();
  const SequenceOptions options = MakeSequence(dir, 3);
  // Frame 1 as a recording may have it: all-zero depth and mask.
  WriteDepthPng(JoinPath(dir, "depth/000001.png"),
                Image<uint16_t>(kWidth, kHeight));
  WritePng(JoinPath(dir, "mask/000001.png"), Image<uint8_t>(kWidth, kHeight));
  const Sequence sequence = OpenSequence(options);
  const std::vector<PreparedFrame> prepared =
      PrepareFrames(sequence, {}, EmptyFramePolicy::kKeep);
  ASSERT_EQ(prepared.size(), 3u);
  for (int f : {0, 2}) {
    EXPECT_TRUE(prepared[f].usable());
    EXPECT_TRUE(prepared[f].skip_reason.empty());
    EXPECT_EQ(prepared[f].stats.raw_points, kWidth / 2 * kHeight);
    EXPECT_EQ(prepared[f].normals.size(), prepared[f].points.size());
  }
  EXPECT_FALSE(prepared[1].usable());
  EXPECT_EQ(prepared[1].frame_index, 1);
  EXPECT_TRUE(prepared[1].normals.empty());
  EXPECT_CONTAINS(prepared[1].skip_reason,
                  JoinPath(dir, "mask/000001.png") + ": the mask is empty");
  // The default stays an error naming the mask.
  EXPECT_CONTAINS(InputErrorMessage([&] { PrepareFrames(sequence); }),
                  "mask/000001.png: the mask is empty");
  // Wrong image sizes stay errors naming the file.
  WriteDepthPng(JoinPath(dir, "depth/000002.png"), Image<uint16_t>(20, 10));
  EXPECT_CONTAINS(InputErrorMessage([&] {
                    PrepareFrames(sequence, {}, EmptyFramePolicy::kKeep);
                  }),
                  "depth/000002.png: depth image is 20x10");
}

TEST(Sequence, EmptyFrameRange) {
  const std::string dir = MakeTestDir();
  SequenceOptions options = MakeSequence(dir, 3);
  options.first_frame = 3;
  EXPECT_CONTAINS(InputErrorMessage([&] { OpenSequence(options); }),
                  "selects no frame");
  options.first_frame = 2;
  options.last_frame = 1;
  EXPECT_CONTAINS(InputErrorMessage([&] { OpenSequence(options); }),
                  "selects no frame");
  options.last_frame = -1;
  options.frame_stride = 0;
  EXPECT_CONTAINS(InputErrorMessage([&] { OpenSequence(options); }),
                  "frame_stride");
}

}  // namespace
}  // namespace pina
