// pina_prepare end to end: a generated three-frame sequence (a sphere in front
// of a wall, person mask = the sphere) described by a flagfile with relative
// paths, and bad inputs that must fail with one line on stderr and no output.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "pina_ceres/geometry/mesh_io.h"
#include "pina_ceres/io/image_io.h"
#include "pina_ceres/io/npz.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

#ifndef PINA_PREPARE_BINARY
#error "PINA_PREPARE_BINARY must name the pina_prepare executable"
#endif

namespace pina {
namespace {

namespace fs = std::filesystem;

constexpr int kWidth = 96;
constexpr int kHeight = 72;
constexpr double kFocal = 90.0;
constexpr int kNumFrames = 3;

// Runs pina_prepare with `arguments` from the folder `cwd`.
ToolRun RunPrepare(const std::string& cwd, const std::string& arguments) {
  return RunTool(PINA_PREPARE_BINARY, cwd, arguments);
}

// seq/{depth,mask}/00000i.png, seq/camera.json, seq/poses.npz, seq/seq.flags.
std::string MakeSequence(const std::string& root) {
  const std::string seq = JoinPath(root, "seq");
  CreateDirectories(JoinPath(seq, "depth"));
  CreateDirectories(JoinPath(seq, "mask"));
  const double cx = (kWidth - 1) / 2.0;
  const double cy = (kHeight - 1) / 2.0;
  for (int frame = 0; frame < kNumFrames; ++frame) {
    // The sphere moves a little per frame.
    const Eigen::Vector3d center(0.05 * frame, 0.0, 1.5);
    const double radius = 0.4;
    Image<uint16_t> depth(kWidth, kHeight);
    Image<uint8_t> mask(kWidth, kHeight);
    for (int v = 0; v < kHeight; ++v) {
      for (int u = 0; u < kWidth; ++u) {
        const Eigen::Vector3d ray((u - cx) / kFocal, (v - cy) / kFocal, 1.0);
        const double a = ray.squaredNorm();
        const double b = -2.0 * ray.dot(center);
        const double c = center.squaredNorm() - radius * radius;
        const double discriminant = b * b - 4 * a * c;
        double z = 2.5;  // The wall.
        if (discriminant >= 0) {
          z = (-b - std::sqrt(discriminant)) / (2 * a);
          mask.at(u, v) = 255;
        }
        depth.at(u, v) = static_cast<uint16_t>(std::lround(1000 * z));
      }
    }
    char name[16];
    std::snprintf(name, sizeof(name), "%06d.png", frame);
    WriteDepthPng(JoinPath(seq, std::string("depth/") + name), depth);
    WritePng(JoinPath(seq, std::string("mask/") + name), mask);
  }
  std::ofstream(JoinPath(seq, "camera.json"))
      << "{\"fx\": " << kFocal << ", \"fy\": " << kFocal << ", \"cx\": " << cx
      << ", \"cy\": " << cy << ", \"width\": " << kWidth
      << ", \"height\": " << kHeight << "}\n";
  NpzArchive poses;
  poses["poses"].shape = {kNumFrames, 72};
  poses["poses"].values.assign(kNumFrames * 72, 0.0);
  poses["trans"].shape = {kNumFrames, 3};
  poses["trans"].values.assign(kNumFrames * 3, 0.0);
  WriteNpz(JoinPath(seq, "poses.npz"), poses);
  // Relative paths: resolved against the flagfile's folder, not the working
  // folder.
  std::ofstream(JoinPath(seq, "seq.flags"))
      << "--depth_dir=depth\n--mask_dir=mask\n"
      << "--intrinsics=camera.json\n"
      << "--init_poses=poses.npz\n";
  return seq;
}

std::vector<std::string> PlyFiles(const std::string& dir) {
  if (!fs::is_directory(dir)) return {};
  return ListFiles(dir, ".ply");
}

TEST(PrepareTool, WritesOnePointCloudPerFrame) {
  const std::string root = MakeTestDir();
  const std::string seq = MakeSequence(root);
  CreateDirectories(JoinPath(root, "elsewhere"));
  const ToolRun result =
      RunPrepare(JoinPath(root, "elsewhere"),
                 "--flagfile=../seq/seq.flags --output_dir=../out");
  ASSERT_EQ(result.exit_status, 0) << result.err;
  const std::string out = JoinPath(root, "out");
  const std::vector<std::string> files = PlyFiles(out);
  ASSERT_EQ(files.size(), static_cast<size_t>(kNumFrames)) << result.err;
  EXPECT_EQ(fs::path(files[2]).filename(), "frame_000002.ply");
  for (const std::string& file : files) {
    std::vector<Eigen::Vector3d> points;
    std::vector<Eigen::Vector3d> normals;
    std::vector<float> confidence;
    ReadPointCloudPly(file, &points, &normals, &confidence);
    ASSERT_GT(points.size(), 500u) << file;
    ASSERT_EQ(normals.size(), points.size()) << file;
    ASSERT_EQ(confidence.size(), points.size()) << file;
    // Only sphere points (the mask): within 1.1 m..1.5 m, normals towards the
    // camera.
    for (size_t i = 0; i < points.size(); ++i) {
      ASSERT_GT(points[i].z(), 1.05) << file;
      ASSERT_LT(points[i].z(), 1.55) << file;
      ASSERT_GT(normals[i].dot(-points[i]), 0.0) << file;
    }
  }
  EXPECT_TRUE(fs::exists(JoinPath(out, "pina_prepare.log")));
  EXPECT_FALSE(fs::exists(JoinPath(out, ".pina_prepare_staging")));
  // One statistics line per frame plus the total, in the log.
  const std::string log = ReadFileToString(JoinPath(out, "pina_prepare.log"));
  EXPECT_NE(log.find("frame 2 (000002.png)"), std::string::npos) << log;
  EXPECT_NE(log.find("total: 3 frames"), std::string::npos) << log;
}

void ExpectFailsCleanly(const std::string& root,
                        const std::string& expected_in_message) {
  const ToolRun result = RunPrepare(
      root, "--flagfile=seq/seq.flags --output_dir=" + JoinPath(root, "out"));
  ExpectOneLineError(result, expected_in_message);  // "error: <file>: ...".
  EXPECT_TRUE(PlyFiles(JoinPath(root, "out")).empty());
}

TEST(PrepareTool, EightBitDepthFailsWithOneLineAndNoOutput) {
  const std::string root = MakeTestDir();
  const std::string seq = MakeSequence(root);
  WritePng(JoinPath(seq, "depth/000001.png"),
           Image<uint8_t>(kWidth, kHeight, 3));
  ExpectFailsCleanly(
      root, "depth/000001.png: expected a 16-bit single-channel depth PNG");
}

TEST(PrepareTool, PoseCountMismatchFailsBeforeWriting) {
  const std::string root = MakeTestDir();
  const std::string seq = MakeSequence(root);
  std::ofstream(JoinPath(seq, "seq.flags"), std::ios::app)
      << "--last_frame=1\n";
  // 3 pose rows, 2 selected frames of 3 depth images: rows match the depth
  // images, fine; 2 rows for 3 selected frames is not.
  NpzArchive poses = ReadNpz(JoinPath(seq, "poses.npz"));
  poses["poses"].shape = {4, 72};
  poses["poses"].values.assign(4 * 72, 0.0);
  poses["trans"].shape = {4, 3};
  poses["trans"].values.assign(12, 0.0);
  WriteNpz(JoinPath(seq, "poses.npz"), poses);
  ExpectFailsCleanly(
      root, "poses.npz: has poses for 4 frames but the sequence selects 2");
}

TEST(PrepareTool, MissingDepthFolderIsNamed) {
  const std::string root = MakeTestDir();
  const std::string seq = MakeSequence(root);
  fs::remove_all(JoinPath(seq, "depth"));
  // The flagfile is given relative to the working folder, so is the folder in
  // the error.
  ExpectFailsCleanly(root, "depth folder 'seq/depth' does not exist");
}

TEST(PrepareTool, NanInIntrinsicsIsNamed) {
  const std::string root = MakeTestDir();
  const std::string seq = MakeSequence(root);
  std::ofstream(JoinPath(seq, "camera.json"))
      << "{\"fx\": NaN, \"fy\": 90, \"cx\": 47.5, \"cy\": 35.5, \"width\": "
      << kWidth << ", \"height\": " << kHeight << "}\n";
  ExpectFailsCleanly(root, "camera.json");
}

TEST(PrepareTool, TruncatedPoseFileIsNamed) {
  const std::string root = MakeTestDir();
  const std::string seq = MakeSequence(root);
  const std::string path = JoinPath(seq, "poses.npz");
  fs::resize_file(path, fs::file_size(path) / 2);
  ExpectFailsCleanly(root, "poses.npz");
}

TEST(PrepareTool, EmptyMaskFailsWithoutPartialOutput) {
  const std::string root = MakeTestDir();
  const std::string seq = MakeSequence(root);
  // Frame 2's mask is empty: frames 0 and 1 succeed first but must not be left
  // behind.
  WritePng(JoinPath(seq, "mask/000002.png"), Image<uint8_t>(kWidth, kHeight));
  const ToolRun result = RunPrepare(
      root, "--flagfile=seq/seq.flags --output_dir=" + JoinPath(root, "out"));
  EXPECT_EQ(result.exit_status, 1) << result.err;
  // The flagfile is given relative to the working folder, so is the file in the
  // error.
  EXPECT_NE(result.err.find("error: seq/mask/000002.png: the mask is empty"),
            std::string::npos)
      << result.err;
  EXPECT_TRUE(PlyFiles(JoinPath(root, "out")).empty());
  EXPECT_FALSE(fs::exists(JoinPath(root, "out/.pina_prepare_staging")));
}

}  // namespace
}  // namespace pina
