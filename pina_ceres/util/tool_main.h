// Shared start-up for the command-line tools: glog/gflags initialisation, the
// tools' own --help, logging to <output_dir>/<tool>.log as well as stderr, and
// turning InputError into a one-line message with exit status 1.
#ifndef PINA_CERES_UTIL_TOOL_MAIN_H_
#define PINA_CERES_UTIL_TOOL_MAIN_H_

#include <functional>
#include <string>
#include <vector>

namespace pina {

// Parses flags (including --flagfile), initialises logging and runs `body`.
// First, unless the environment sets OMP_WAIT_POLICY, the tool re-executes
// itself once with OMP_WAIT_POLICY=PASSIVE, so that its OpenMP threads sleep
// instead of spinning between parallel regions and leave the cores to other
// processes (libgomp reads the variable only when it is loaded; see the .cc
// file).
// Returns the process exit status: 0 on success (and after --help), 1 on
// InputError or any std::exception.
//
// `usage` is what --help prints first: one paragraph on what the tool does
// (wrapped to the terminal's 80 columns), then a blank line and an example,
// e.g. "Example:\n  pina_prepare --flagfile=data_samples/walk/seq.flags ...";
// lines that start with a space are printed as they are. --help then lists
// the tool's own flags by name (those defined in the file named like the
// program, e.g. tools/pina_bench.cc, and in the files beside it, e.g. the
// MISE flags some tools share, tools/mise_flags.cc), then the project's
// shared flags by file (e.g. pina_ceres/data/sequence_flags.cc); the flags of
// glog and gflags themselves appear only under --helpfull.
int RunTool(int argc,
            char** argv,
            const std::string& usage,
            const std::function<int()>& body);
// The same for a tool that reads only some of the shared flags it links (e.g.
// pina_bench: --body_model and --frame_stride of the sequence flags): --help
// lists those of `shared_flags` only (the others are still accepted).
int RunTool(int argc,
            char** argv,
            const std::string& usage,
            const std::vector<std::string>& shared_flags,
            const std::function<int()>& body);

// The --help text of `program` (RunTool prints it; exposed for tests), with
// the shared flags in `shared_flags` only, or all of them when it is null.
std::string ToolHelp(const std::string& program,
                     const std::string& usage,
                     const std::vector<std::string>* shared_flags = nullptr);

// Starts writing a log file next to the outputs (called by tools once the
// output folder is known); its first line records OMP_WAIT_POLICY. With
// `append` the file's earlier lines are kept (a resumed run's log follows the
// run it continues).
void LogToFile(const std::string& log_path, bool append = false);

}  // namespace pina

#endif  // PINA_CERES_UTIL_TOOL_MAIN_H_
