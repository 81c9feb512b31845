// pina_synth end to end: a tiny sequence (two frames of the naked default body,
// 96 x 80, clean depth) written in the input layout every tool reads, with and
// without the ground-truth meshes, a tiny pose-initialisation scenario (every
// scenario flag at once), and bad flags that must fail with one line on stderr
// and no sequence.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/data/sequence.h"
#include "pina_ceres/geometry/mesh_io.h"
#include "pina_ceres/io/image_io.h"
#include "pina_ceres/io/npz.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

#ifndef PINA_SYNTH_BINARY
#error "PINA_SYNTH_BINARY must name the pina_synth executable"
#endif

namespace pina {
namespace {

namespace fs = std::filesystem;

constexpr int kWidth = 96;
constexpr int kHeight = 80;
// A coarse clothed-mesh lattice keeps the run well under a second.
const char kTinyRun[] =
    "--output_dir=out --num_frames=2 --image_width=96 --image_height=80 "
    "--subject=naked --noise=clean --subject_voxel_size=0.03";

ToolRun RunSynth(const std::string& cwd, const std::string& arguments) {
  return RunTool(PINA_SYNTH_BINARY, cwd, arguments, "OMP_NUM_THREADS=1");
}

struct PngHeader {
  int width = 0;
  int height = 0;
  int bit_depth = 0;
  int color_type = -1;  // 0: greyscale.
};

// The IHDR fields of a PNG file, read from the bytes (independent of the
// project's image reader, which may convert).
PngHeader ReadPngHeader(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  std::vector<unsigned char> bytes(26);
  file.read(reinterpret_cast<char*>(bytes.data()), bytes.size());
  PngHeader header;
  if (file.gcount() != static_cast<std::streamsize>(bytes.size()) ||
      bytes[0] != 0x89 ||
      std::string(bytes.begin() + 1, bytes.begin() + 4) != "PNG" ||
      std::string(bytes.begin() + 12, bytes.begin() + 16) != "IHDR") {
    ADD_FAILURE() << path << " is not a PNG file";
    return header;
  }
  const auto big_endian = [&](int offset) {
    return (bytes[offset] << 24) | (bytes[offset + 1] << 16) |
           (bytes[offset + 2] << 8) | bytes[offset + 3];
  };
  header.width = big_endian(16);
  header.height = big_endian(20);
  header.bit_depth = bytes[24];
  header.color_type = bytes[25];
  return header;
}

std::vector<std::string> FileNames(const std::string& dir,
                                   const std::string& extension) {
  std::vector<std::string> names;
  for (const std::string& path : ListFiles(dir, extension)) {
    names.push_back(fs::path(path).filename().string());
  }
  return names;
}

// seq.flags' "--name=value" lines.
std::map<std::string, std::string> ReadFlagLines(const std::string& path) {
  std::map<std::string, std::string> flags;
  std::istringstream lines(ReadFileToString(path));
  std::string line;
  while (std::getline(lines, line)) {
    if (line.rfind("--", 0) != 0) continue;
    const size_t equals = line.find('=');
    if (equals == std::string::npos) continue;
    flags[line.substr(2, equals - 2)] = line.substr(equals + 1);
  }
  return flags;
}

TEST(SynthTool, WritesTheSequenceLayoutWithGroundTruth) {
  const std::string root = MakeTestDir();
  const ToolRun result = RunSynth(
      root, std::string(kTinyRun) + " --test_motion=squat --num_test_frames=1");
  ASSERT_EQ(result.exit_status, 0) << result.err;
  const std::string out = JoinPath(root, "out");
  const std::vector<std::string> frames = {"000000.png", "000001.png"};
  EXPECT_EQ(FileNames(JoinPath(out, "depth"), ".png"), frames);
  EXPECT_EQ(FileNames(JoinPath(out, "mask"), ".png"), frames);
  EXPECT_EQ(FileNames(JoinPath(out, "color"), ".png"), frames);
  EXPECT_EQ(FileNames(JoinPath(out, "gt/test_color"), ".png"),
            std::vector<std::string>({"000000.png"}));
  for (const char* name : {"intrinsics.json",
                           "gt_poses.npz",
                           "init_poses.npz",
                           "seq.flags",
                           "pina_synth.log"}) {
    EXPECT_TRUE(fs::is_regular_file(JoinPath(out, name))) << name;
  }

  // Depth: 16-bit greyscale of the requested size, the person about
  // --camera_distance (2.5 m) away; the clean mask is exactly the pixels
  // with depth.
  for (const std::string& name : frames) {
    const std::string depth_path = JoinPath(out, "depth/" + name);
    const PngHeader header = ReadPngHeader(depth_path);
    EXPECT_EQ(header.width, kWidth) << name;
    EXPECT_EQ(header.height, kHeight) << name;
    EXPECT_EQ(header.bit_depth, 16) << name;
    EXPECT_EQ(header.color_type, 0) << name;
    const PngHeader mask_header = ReadPngHeader(JoinPath(out, "mask/" + name));
    EXPECT_EQ(mask_header.bit_depth, 8) << name;
    EXPECT_EQ(mask_header.width, kWidth) << name;
    EXPECT_EQ(mask_header.height, kHeight) << name;
    // Colour: 8-bit RGB (colour type 2), aligned with the depth.
    const PngHeader color_header =
        ReadPngHeader(JoinPath(out, "color/" + name));
    EXPECT_EQ(color_header.bit_depth, 8) << name;
    EXPECT_EQ(color_header.color_type, 2) << name;
    EXPECT_EQ(color_header.width, kWidth) << name;
    EXPECT_EQ(color_header.height, kHeight) << name;

    const Image<uint16_t> depth = ReadDepthPng(depth_path);
    const Image<uint8_t> mask = ReadMaskPng(JoinPath(out, "mask/" + name));
    int person = 0, mismatched = 0;
    double nearest = 1e9, farthest = 0;
    for (int y = 0; y < kHeight; ++y) {
      for (int x = 0; x < kWidth; ++x) {
        const uint16_t d = depth.at(x, y);
        mismatched += (d > 0) != (mask.at(x, y) > 0);
        if (d == 0) continue;
        ++person;
        nearest = std::min(nearest, 0.001 * d);
        farthest = std::max(farthest, 0.001 * d);
      }
    }
    EXPECT_GT(person, kWidth * kHeight / 50) << name;
    EXPECT_LT(person, kWidth * kHeight / 2) << name;
    EXPECT_EQ(mismatched, 0) << name;
    EXPECT_GT(nearest, 2.0) << name;
    EXPECT_LT(farthest, 3.0) << name;
  }

  // Intrinsics: the requested size, NFOV's focal length scaled to the width.
  const CameraIntrinsics camera =
      ReadIntrinsicsJson(JoinPath(out, "intrinsics.json"));
  EXPECT_EQ(camera.width, kWidth);
  EXPECT_EQ(camera.height, kHeight);
  EXPECT_DOUBLE_EQ(camera.fx, 504.0 * kWidth / 640);
  EXPECT_DOUBLE_EQ(camera.fy, camera.fx);
  EXPECT_DOUBLE_EQ(camera.cx, 0.5 * (kWidth - 1));
  EXPECT_DOUBLE_EQ(camera.cy, 0.5 * (kHeight - 1));
  EXPECT_EQ(ReadPoseSequence(JoinPath(out, "gt_poses.npz")).num_frames(), 2);
  EXPECT_EQ(ReadPoseSequence(JoinPath(out, "init_poses.npz")).num_frames(), 2);

  // seq.flags describes the folder (paths relative to it) well enough for
  // OpenSequence, which checks every file's pixel type and size.
  std::map<std::string, std::string> flags =
      ReadFlagLines(JoinPath(out, "seq.flags"));
  EXPECT_EQ(flags["depth_dir"], "depth");
  EXPECT_EQ(flags["mask_dir"], "mask");
  EXPECT_EQ(flags["intrinsics"], "intrinsics.json");
  EXPECT_EQ(flags["init_poses"], "init_poses.npz");
  EXPECT_EQ(flags["color_dir"], "color");
  ASSERT_FALSE(flags["depth_scale"].empty());
  SequenceOptions options;
  options.depth_dir = JoinPath(out, flags["depth_dir"]);
  options.mask_dir = JoinPath(out, flags["mask_dir"]);
  options.color_dir = JoinPath(out, flags["color_dir"]);
  options.intrinsics_path = JoinPath(out, flags["intrinsics"]);
  options.init_poses_path = JoinPath(out, flags["init_poses"]);
  options.depth.depth_scale = std::stod(flags["depth_scale"]);
  EXPECT_DOUBLE_EQ(options.depth.depth_scale, 0.001);
  const Sequence sequence = OpenSequence(options);
  EXPECT_EQ(sequence.frames.size(), 2u);
  EXPECT_EQ(sequence.camera.width, kWidth);
  EXPECT_EQ(sequence.initial_poses.num_frames(), 2);

  // Ground truth: the canonical mesh, one mesh per training frame, the test
  // motion's mesh and poses.
  EXPECT_GT(ReadMesh(JoinPath(out, "gt/canonical.ply")).num_vertices(), 1000);
  EXPECT_EQ(FileNames(JoinPath(out, "gt/train"), ".ply"),
            std::vector<std::string>({"000000.ply", "000001.ply"}));
  EXPECT_EQ(FileNames(JoinPath(out, "gt/test"), ".ply"),
            std::vector<std::string>({"000000.ply"}));
  EXPECT_GT(ReadMesh(JoinPath(out, "gt/train/000001.ply")).num_vertices(),
            1000);
  EXPECT_EQ(ReadPoseSequence(JoinPath(out, "gt/test_poses.npz")).num_frames(),
            1);
}

TEST(SynthTool, WritesNoGroundTruthWhenNotAsked) {
  const std::string root = MakeTestDir();
  const ToolRun result =
      RunSynth(root, std::string(kTinyRun) + " --write_gt_meshes=false");
  ASSERT_EQ(result.exit_status, 0) << result.err;
  const std::string out = JoinPath(root, "out");
  EXPECT_TRUE(fs::is_regular_file(JoinPath(out, "seq.flags")));
  EXPECT_EQ(FileNames(JoinPath(out, "depth"), ".png").size(), 2u);
  EXPECT_FALSE(fs::exists(JoinPath(out, "gt")));
}

// The pose-initialisation scenario flags together: a random shape with other
// bone lengths in the dress, squatting in front of a close camera, one frame
// without the person.
const char kScenarioRun[] =
    "--output_dir=out --num_frames=3 --image_width=96 --image_height=80 "
    "--subject=dress --subject_voxel_size=0.04 --motion=squat_arms_up "
    "--random_betas=2.5 --shape_seed=3 --leg_scale=1.1 --arm_scale=0.92 "
    "--torso_scale=1.05 --camera_distance=1.0 --camera_height=0.3 "
    "--empty_frames=1 --noise=clean --write_gt_meshes=false "
    "--write_gt_joints";

TEST(SynthTool, WritesAPoseInitScenario) {
  const std::string root = MakeTestDir();
  const ToolRun result = RunSynth(root, kScenarioRun);
  ASSERT_EQ(result.exit_status, 0) << result.err;
  const std::string out = JoinPath(root, "out");
  // The empty frame has no person, the others do.
  for (const std::string name : {"000000.png", "000001.png", "000002.png"}) {
    const Image<uint16_t> depth = ReadDepthPng(JoinPath(out, "depth/" + name));
    int person = 0;
    for (uint16_t d : depth.pixels) person += d > 0;
    if (name == "000001.png") {
      EXPECT_EQ(person, 0);
    } else {
      // Close up, the upper body fills much of the image.
      EXPECT_GT(person, kWidth * kHeight / 8) << name;
    }
  }
  // The random betas are the documented draw, written as the true shape.
  const PoseSequence truth = ReadPoseSequence(JoinPath(out, "gt_poses.npz"));
  ASSERT_EQ(truth.num_frames(), 3);
  ASSERT_EQ(truth.betas.size(), 10);
  EXPECT_LE(truth.betas.cwiseAbs().maxCoeff(), 2.5);
  EXPECT_GT(truth.betas.cwiseAbs().maxCoeff(), 0.5);
  // The scaled body: a valid model whose legs are 10 % longer.
  const BodyModel body = ReadBodyModel(JoinPath(out, "gt/body.npz"));
  const BodyModel original = LoadBodyModelOrDefault("");
  const RestJoints scaled_joints = ComputeRestJoints(body, truth.betas);
  const RestJoints joints = ComputeRestJoints(original, truth.betas);
  EXPECT_NEAR((scaled_joints.row(4) - scaled_joints.row(1)).norm() /
                  (joints.row(4) - joints.row(1)).norm(),
              1.1,
              0.02);
  // Joints in view: the head in, the knees out (close camera); nothing in
  // the empty frame.
  const NpzArchive in_view = ReadNpz(JoinPath(out, "gt/joints_in_view.npz"));
  const NpyArray& visible = in_view.at("in_view");
  ASSERT_EQ(visible.shape, std::vector<int64_t>({3, 24}));
  for (int frame : {0, 2}) {
    EXPECT_EQ(visible.values[frame * 24 + 15], 1) << frame;  // Head.
    EXPECT_EQ(visible.values[frame * 24 + 4], 0) << frame;   // Knees.
    EXPECT_EQ(visible.values[frame * 24 + 5], 0) << frame;
  }
  for (int j = 0; j < 24; ++j) EXPECT_EQ(visible.values[24 + j], 0);
  EXPECT_FALSE(fs::exists(JoinPath(out, "gt/train")));
}

void ExpectOneLineErrorAndNoSequence(const std::string& root,
                                     const std::string& bad_flag,
                                     const std::string& expected) {
  const ToolRun result = RunSynth(root, std::string(kTinyRun) + " " + bad_flag);
  SCOPED_TRACE(bad_flag);
  ExpectOneLineError(result, expected);
  // Checked before the output folder is made: nothing at all is written.
  const std::string out = JoinPath(root, "out");
  EXPECT_FALSE(fs::exists(out)) << bad_flag;
  fs::remove_all(out);
}

// Every error names its flag.
TEST(SynthTool, BadFlagsFailWithOneLine) {
  const std::string root = MakeTestDir();
  ExpectOneLineErrorAndNoSequence(
      root,
      "--subject=robot",
      "--subject: unknown subject 'robot'; expected one of: naked tight skirt");
  ExpectOneLineErrorAndNoSequence(
      root,
      "--motion=fly",
      "--motion: unknown motion 'fly'; expected one of: walk");
  ExpectOneLineErrorAndNoSequence(
      root,
      "--test_motion=fly",
      "--test_motion: unknown motion 'fly'; expected one of: walk");
  ExpectOneLineErrorAndNoSequence(root, "--noise=loud", "--noise: unknown");
  ExpectOneLineErrorAndNoSequence(
      root,
      "--image_width=0",
      "--image_width and --image_height must be positive");
  ExpectOneLineErrorAndNoSequence(
      root,
      "--image_height=-4",
      "--image_width and --image_height must be positive");
  ExpectOneLineErrorAndNoSequence(
      root, "--num_frames=0", "--num_frames must be positive");
  ExpectOneLineErrorAndNoSequence(
      root,
      "--empty_frames=2",
      "--empty_frames: frame 2 is not in the sequence (0 to 1)");
  ExpectOneLineErrorAndNoSequence(
      root, "--empty_frames=1,x", "--empty_frames: 'x' is not a frame index");
  ExpectOneLineErrorAndNoSequence(
      root, "--leg_scale=3", "--leg_scale must be in [0.5, 2], got 3");
  ExpectOneLineErrorAndNoSequence(
      root,
      "--betas=1 --random_betas=2",
      "--betas and --random_betas exclude each other");
}

}  // namespace
}  // namespace pina
