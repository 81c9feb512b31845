#include "pina_ceres/util/file.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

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

  WriteFileAtomically(
      path, [](const std::string& temp) { std::ofstream(temp) << "done"; });
  EXPECT_EQ(ReadFileToString(path), "done");
}

TEST(File, WriteStringAtomicallyWritesTheExactBytes) {
  const std::string dir = MakeTestDir();
  const std::string path = JoinPath(dir, "table.csv");
  const std::string bytes("a,b\r\n1,2\n\0end", 14);
  WriteStringAtomically(path, bytes);
  EXPECT_EQ(ReadFileToString(path), bytes);
  WriteStringAtomically(path, "shorter");  // Replaces the whole file.
  EXPECT_EQ(ReadFileToString(path), "shorter");
  // Only the file itself: no temporary left beside it.
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir),
                          std::filesystem::directory_iterator()),
            1);
  // A folder that does not exist: the error names the file.
  const std::string missing = JoinPath(dir, "no/such/folder/out.csv");
  try {
    WriteStringAtomically(missing, "x");
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find(missing), std::string::npos)
        << error.what();
  }
}

TEST(File, MissingFileErrorNamesThePath) {
  try {
    RequireFile("/nonexistent/depth.png", "depth image");
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("/nonexistent/depth.png"),
              std::string::npos);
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
