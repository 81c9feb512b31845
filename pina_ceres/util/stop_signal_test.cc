// Stop signals: the first SIGTERM or SIGINT is recorded and the process goes
// on; a second one ends it with the signal's default action.
#include "pina_ceres/util/stop_signal.h"

#include <gtest/gtest.h>

#include <csignal>
#include <string>

namespace pina {
namespace {

TEST(StopSignal, TheFirstSignalIsRecordedAndTheSecondEndsTheProcess) {
  // In a child process: the handlers and the recorded signal are global.
  EXPECT_EXIT(
      {
        InstallStopSignalHandlers();
        if (StopSignal() != 0) std::_Exit(1);
        std::raise(SIGTERM);
        if (StopSignal() != SIGTERM) std::_Exit(2);
        std::raise(SIGINT);  // Still recorded: SIGTERM.
        std::_Exit(3);       // Not reached.
      },
      testing::KilledBySignal(SIGINT),
      "");
}

TEST(StopSignal, Names) {
  EXPECT_EQ(StopSignalName(SIGINT), "SIGINT");
  EXPECT_EQ(StopSignalName(SIGTERM), "SIGTERM");
  EXPECT_EQ(StopSignalName(7), "signal 7");
}

}  // namespace
}  // namespace pina
