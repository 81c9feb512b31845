// ToolHelp: the usage first (paragraphs wrapped, example commands broken as
// shell continuations), then the flags of the file named like the program,
// without glog's and gflags' own.
#include "pina_ceres/util/tool_main.h"

#include <gflags/gflags.h>
#include <gtest/gtest.h>

#include <sstream>

DEFINE_int32(tool_main_test_count, 7, "How many things the test tool makes.");
DEFINE_string(tool_main_test_name, "x", "What the test tool calls them.");

namespace pina {
namespace {

TEST(ToolHelp, UsageThenTheToolsOwnFlagsWithoutTheLibraries) {
  const std::string help = ToolHelp(
      "tool_main_test",
      "Makes things. This first paragraph is long enough that it has to be "
      "wrapped onto a second line of at most eighty columns by the help.\n"
      "\n"
      "Example:\n"
      "  tool_main_test --tool_main_test_count=3 --tool_main_test_name=y "
      "--tool_main_test_name=a_name_that_does_not_fit_on_the_line");
  EXPECT_EQ(help.rfind("tool_main_test: Makes things.", 0), 0u) << help;
  std::istringstream lines(help);
  std::string line;
  while (std::getline(lines, line)) {
    EXPECT_LE(line.size(), 80u) << line;
  }
  // The example broken as a shell command.
  const size_t example = help.find(
      "\nExample:\n  tool_main_test --tool_main_test_count=3 "
      "--tool_main_test_name=y \\\n"
      "      --tool_main_test_name=a_name_that_does_not_fit_on_the_line\n");
  const size_t own = help.find("\nFlags of tool_main_test:\n");
  const size_t count = help.find(
      "  --tool_main_test_count (int32, default 7)\n"
      "      How many things the test tool makes.\n");
  const size_t name =
      help.find("  --tool_main_test_name (string, default \"x\")");
  ASSERT_NE(example, std::string::npos) << help;
  ASSERT_NE(own, std::string::npos) << help;
  ASSERT_NE(count, std::string::npos) << help;
  ASSERT_NE(name, std::string::npos) << help;
  EXPECT_LT(example, own);
  EXPECT_LT(own, count);
  // glog's and gflags' flags only under --helpfull, which the text names.
  EXPECT_EQ(help.find("--logtostderr"), std::string::npos) << help;
  EXPECT_EQ(help.find("--minloglevel"), std::string::npos) << help;
  EXPECT_EQ(help.find("--tab_completion_columns"), std::string::npos) << help;
  EXPECT_NE(help.find("--helpfull"), std::string::npos) << help;
}

}  // namespace
}  // namespace pina
