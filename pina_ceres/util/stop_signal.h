// Stop requests from the terminal (Ctrl-C: SIGINT) or a job scheduler
// (SIGTERM): instead of dying mid-computation, a long-running tool notes the
// signal, polls StopSignal() between steps, saves its state and exits cleanly
// (pina_fit's stage 2). A second signal ends the process at once, the usual
// way out of a tool that does not stop soon enough.
#ifndef PINA_CERES_UTIL_STOP_SIGNAL_H_
#define PINA_CERES_UTIL_STOP_SIGNAL_H_

#include <string>

namespace pina {

// Installs handlers for SIGINT and SIGTERM that only record the first signal
// (a lock-free atomic store: async-signal-safe); on the next one they restore
// the default action and raise it again.
void InstallStopSignalHandlers();

// The first SIGINT or SIGTERM received since InstallStopSignalHandlers, or 0.
int StopSignal();

// "SIGINT", "SIGTERM" or "signal N".
std::string StopSignalName(int signal);

}  // namespace pina

#endif  // PINA_CERES_UTIL_STOP_SIGNAL_H_
