#include "pina_ceres/data/sequence_flags.h"

#include <gtest/gtest.h>

#include <fstream>
#include <string>

#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

namespace pina {
namespace {

TEST(SequenceFlags, FlagfilePathsResolveAgainstTheFlagfileFolder) {
  const std::string dir = MakeTestDir();
  const std::string flagfile = JoinPath(dir, "seq.flags");
  std::ofstream(flagfile)
      << "# comment\n--depth_dir=depth\n--mask_dir=/abs/mask\n"
      << "--intrinsics=../camera.json\n--depth_scale=0.0002\n"
      << "--frame_stride=3\n";
  // Setting --flagfile makes gflags read it, as on the command line.
  ASSERT_FALSE(
      gflags::SetCommandLineOption("flagfile", flagfile.c_str()).empty());
  // A flag given after the flagfile (here: set directly) resolves against the
  // cwd.
  gflags::SetCommandLineOption("init_poses", "poses.npz");

  const SequenceOptions options = SequenceOptionsFromFlags();
  EXPECT_EQ(options.depth_dir, JoinPath(dir, "depth"));
  EXPECT_EQ(options.mask_dir, "/abs/mask");
  EXPECT_EQ(options.intrinsics_path, ResolvePath(dir, "../camera.json"));
  EXPECT_EQ(options.init_poses_path, "poses.npz");
  EXPECT_EQ(options.output_dir, "");  // No --output_dir defined in this test.
  EXPECT_EQ(options.color_dir, "");
  EXPECT_DOUBLE_EQ(options.depth.depth_scale, 0.0002);
  EXPECT_EQ(options.frame_stride, 3);
  EXPECT_EQ(options.last_frame, -1);
  EXPECT_DOUBLE_EQ(options.depth.min_depth, 0.1);
}

}  // namespace
}  // namespace pina
