// Shared start-up for the command-line tools: glog/gflags initialisation, logging to
// <output_dir>/<tool>.log as well as stderr, and turning InputError into a one-line
// message with exit status 1.
#ifndef PINA_CERES_UTIL_TOOL_MAIN_H_
#define PINA_CERES_UTIL_TOOL_MAIN_H_

#include <functional>
#include <string>

namespace pina {

// Parses flags (including --flagfile), initialises logging and runs `body`. Returns the
// process exit status: 0 on success, 1 on InputError or any std::exception.
int RunTool(int argc,
            char** argv,
            const std::string& usage,
            const std::function<int()>& body);

// Starts writing a log file next to the outputs (called by tools once the output folder
// is known).
void LogToFile(const std::string& log_path);

}  // namespace pina

#endif  // PINA_CERES_UTIL_TOOL_MAIN_H_
