#include "pina_ceres/util/file.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "pina_ceres/util/error.h"
#include "tests/test_util.h"

namespace pina {
namespace {

TEST(File, AtomicWriteLeavesNoPartialFileOnError) {
  const std::string dir = MakeTestDir();
  const std::string path = JoinPath(dir, "out.txt");
  EXPECT_THROW(WriteFileAtomically(path,
                                   [](const std::string& temp) {
                                     std::ofstream(temp) << "partial";
                                     throw InputError("failed half way");
                                   }),
               InputError);
  EXPECT_FALSE(std::filesystem::exists(path));
  EXPECT_TRUE(std::filesystem::is_empty(dir));

  WriteFileAtomically(path, [](const std::string& temp) { std::ofstream(temp) << "done"; });
  EXPECT_EQ(ReadFileToString(path), "done");
}

TEST(File, MissingFileErrorNamesThePath) {
  try {
    RequireFile("/nonexistent/depth.png", "depth image");
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("/nonexistent/depth.png"), std::string::npos);
    EXPECT_NE(std::string(error.what()).find("depth image"), std::string::npos);
  }
}

TEST(File, ResolvePathAgainstFlagfileFolder) {
  EXPECT_EQ(ResolvePath("/data/seq", "depth"), "/data/seq/depth");
  EXPECT_EQ(ResolvePath("/data/seq", "/abs/depth"), "/abs/depth");
  EXPECT_EQ(ResolvePath("/data/seq", "../other"), "/data/other");
  EXPECT_EQ(ResolvePath("/data/seq", ""), "");
}

}  // namespace
}  // namespace pina
