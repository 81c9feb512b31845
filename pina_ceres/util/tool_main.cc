#include "pina_ceres/util/tool_main.h"

#include <gflags/gflags.h>
#include <glog/logging.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>
#include <vector>

#include "pina_ceres/util/error.h"

namespace pina {
namespace {

constexpr int kHelpColumns = 80;

// Appends `text` to `out` wrapped at kHelpColumns, every line indented by
// `indent` spaces.
void AppendWrapped(const std::string& text, int indent, std::string* out) {
  std::istringstream words(text);
  std::string word;
  std::string line;
  const std::string margin(indent, ' ');
  while (words >> word) {
    if (!line.empty() && static_cast<int>(margin.size() + line.size() + 1 +
                                          word.size()) > kHelpColumns) {
      *out += margin + line + "\n";
      line.clear();
    }
    line += (line.empty() ? "" : " ") + word;
  }
  if (!line.empty()) *out += margin + line + "\n";
}

// Appends a command line, broken at spaces into shell continuation lines
// (" \\" and 4 more spaces of indent) where it is longer than kHelpColumns.
void AppendCommand(const std::string& command, std::string* out) {
  const size_t indent = command.find_first_not_of(' ');
  if (indent == std::string::npos) {
    *out += "\n";
    return;
  }
  std::string line = command.substr(0, indent);
  const std::string continuation(indent + 4, ' ');
  std::istringstream words(command.substr(indent));
  std::string word;
  bool first = true;
  while (words >> word) {
    if (!first &&
        line.size() + 1 + word.size() + 2 > static_cast<size_t>(kHelpColumns)) {
      *out += line + " \\\n";
      line = continuation;
      first = true;
    }
    line += (first ? "" : " ") + word;
    first = false;
  }
  *out += line + "\n";
}

// The usage text: lines that start with a space are commands (kept, or
// broken as shell continuations), the other runs of lines wrapped as
// paragraphs.
std::string FormattedUsage(const std::string& program,
                           const std::string& usage) {
  std::string out;
  std::istringstream lines(program + ": " + usage);
  std::string line, paragraph;
  auto flush = [&] {
    if (!paragraph.empty()) AppendWrapped(paragraph, 0, &out);
    paragraph.clear();
  };
  while (std::getline(lines, line)) {
    if (line.empty()) {
      flush();
      out += "\n";
    } else if (line[0] == ' ') {
      flush();
      AppendCommand(line, &out);
    } else {
      paragraph += (paragraph.empty() ? "" : " ") + line;
    }
  }
  flush();
  return out;
}

std::string FlagEntry(const gflags::CommandLineFlagInfo& flag) {
  // Doubles with 6 significant digits (gflags stores 0.1 as
  // "0.10000000000000001").
  const std::string shown_default =
      flag.type == "string"   ? "\"" + flag.default_value + "\""
      : flag.type == "double" ? StrCat(std::stod(flag.default_value))
                              : flag.default_value;
  std::string entry = StrCat(
      "  --", flag.name, " (", flag.type, ", default ", shown_default, ")\n");
  AppendWrapped(flag.description, 6, &entry);
  return entry;
}

// The files that define glog's and gflags' own flags, found by flags each of
// them is known to define (a flag this version lacks is skipped).
std::set<std::string> LibraryFlagFiles() {
  std::set<std::string> files;
  for (const char* name : {"logtostderr",
                           "log_dir",
                           "symbolize_stacktrace",
                           "v",
                           "vmodule",
                           "flagfile",
                           "help",
                           "tab_completion_columns"}) {
    gflags::CommandLineFlagInfo info;
    if (gflags::GetCommandLineFlagInfo(name, &info)) {
      files.insert(info.filename);
    }
  }
  return files;
}

// A flag's file as a reader finds it in the tree: from "pina_ceres/" on when
// the path has it (build paths start with ../ or an absolute prefix).
std::string DisplayPath(const std::string& filename) {
  const size_t library = filename.find("pina_ceres/");
  if (library != std::string::npos) return filename.substr(library);
  return std::filesystem::path(filename).filename().string();
}

// OpenMP's threads (ParallelFor, util/parallel.h, and Eigen's products)
// busy-wait between parallel regions by default (libgomp spins ~300,000 times
// first), which takes the cores of any other process running at the same
// time: two fits on two cores slowed each other down many times over
// (BENCHMARKS.md, "Thread waiting"). libgomp reads OMP_WAIT_POLICY only once,
// when it is loaded (before main), so setting it here would change nothing in
// this process: a tool whose environment does not set it re-executes itself
// once with OMP_WAIT_POLICY=PASSIVE, and its threads then sleep while they
// wait. A user's own OMP_WAIT_POLICY (e.g. ACTIVE on a dedicated machine) is
// kept as it is.
void UsePassiveOpenMpWaiting(char** argv) {
  if (std::getenv("OMP_WAIT_POLICY") != nullptr) return;
  if (setenv("OMP_WAIT_POLICY", "PASSIVE", 1) != 0) return;
  execv("/proc/self/exe", argv);
  // Only reached when the exec failed: run on with libgomp's default.
  unsetenv("OMP_WAIT_POLICY");
}

bool HelpFlagSet(const char* name) {
  std::string value;
  return gflags::GetCommandLineOption(name, &value) && value == "true";
}

}  // namespace

std::string ToolHelp(const std::string& program,
                     const std::string& usage,
                     const std::vector<std::string>* shared_flags) {
  std::vector<gflags::CommandLineFlagInfo> flags;
  gflags::GetAllFlags(&flags);  // Sorted by file, then name.
  const std::set<std::string> library_files = LibraryFlagFiles();
  // The folder of the file named like the program: flags defined beside it
  // (tools/mise_flags.cc) are the tool's own as well.
  std::filesystem::path own_folder;
  for (const gflags::CommandLineFlagInfo& flag : flags) {
    const std::filesystem::path file(flag.filename);
    if (file.stem().string() == program) {
      own_folder = file.parent_path();
      break;
    }
  }
  std::map<std::string, std::string> own;     // Name -> entry.
  std::map<std::string, std::string> shared;  // File -> entries.
  for (const gflags::CommandLineFlagInfo& flag : flags) {
    if (library_files.count(flag.filename) > 0) continue;
    const std::filesystem::path file(flag.filename);
    if (file.stem().string() == program ||
        (!own_folder.empty() && file.parent_path() == own_folder)) {
      own[flag.name] = FlagEntry(flag);
    } else if (shared_flags == nullptr ||
               std::find(shared_flags->begin(),
                         shared_flags->end(),
                         flag.name) != shared_flags->end()) {
      shared[DisplayPath(flag.filename)] += FlagEntry(flag);
    }
  }
  std::string help = FormattedUsage(program, usage);
  if (!own.empty()) {
    help += StrCat("\nFlags of ", program, ":\n");
    for (const auto& [name, entry] : own) help += entry;
  }
  for (const auto& [file, entries] : shared) {
    help += StrCat("\nShared flags (", file, "):\n", entries);
  }
  help += "\n";
  AppendWrapped(
      "--flagfile=FILE reads flags from FILE, one per line. --helpfull lists "
      "every flag, with those of the logging (glog) and flag (gflags) "
      "libraries.",
      0,
      &help);
  return help;
}

namespace {

int RunToolWithHelp(int argc,
                    char** argv,
                    const std::string& usage,
                    const std::vector<std::string>* shared_flags,
                    const std::function<int()>& body) {
  UsePassiveOpenMpWaiting(argv);
  google::InitGoogleLogging(argv[0]);
  FLAGS_logtostderr = true;
  gflags::SetUsageMessage(usage);
  // gflags' own --help lists glog's and gflags' flags among the tool's and
  // exits with status 1; --help and --helpfull are handled here, the other
  // help flags (--helpshort, --helpmatch=S, --version, ...) by gflags.
  gflags::ParseCommandLineNonHelpFlags(&argc, &argv, true);
  const std::string program = gflags::ProgramInvocationShortName();
  if (HelpFlagSet("help")) {
    std::fputs(ToolHelp(program, usage, shared_flags).c_str(), stdout);
    return 0;
  }
  if (HelpFlagSet("helpfull")) {
    gflags::ShowUsageWithFlags(program.c_str());
    return 0;
  }
  gflags::HandleCommandLineHelpFlags();
  try {
    return body();
  } catch (const InputError& error) {
    std::fprintf(stderr, "error: %s\n", error.what());
    return 1;
  } catch (const std::exception& error) {
    std::fprintf(stderr, "error: %s\n", error.what());
    return 1;
  }
}

}  // namespace

int RunTool(int argc,
            char** argv,
            const std::string& usage,
            const std::function<int()>& body) {
  return RunToolWithHelp(argc, argv, usage, nullptr, body);
}

int RunTool(int argc,
            char** argv,
            const std::string& usage,
            const std::vector<std::string>& shared_flags,
            const std::function<int()>& body) {
  return RunToolWithHelp(argc, argv, usage, &shared_flags, body);
}

namespace {

// Copies every log line to one file with a fixed name (glog's own files carry
// dates and pids in their names, which users cannot find).
class FileLogSink : public google::LogSink {
 public:
  FileLogSink(const std::string& path, bool append)
      : file_(std::fopen(path.c_str(), append ? "a" : "w")) {
    PINA_INPUT_CHECK(
        file_ != nullptr, "cannot open log file '", path, "' for writing");
  }
  void send(google::LogSeverity severity,
            const char* full_filename,
            const char* base_filename,
            int line,
            const google::LogMessageTime& time,
            const char* message,
            size_t message_len) override {
    const std::string text =
        ToString(severity, base_filename, line, time, message, message_len);
    WriteLine(text);
  }
  void WriteLine(const std::string& text) {
    std::fprintf(file_, "%s\n", text.c_str());
    std::fflush(file_);
  }

 private:
  std::FILE* file_;
};

}  // namespace

void LogToFile(const std::string& log_path, bool append) {
  static FileLogSink* sink = nullptr;  // Lives until the process exits.
  if (sink != nullptr) {
    google::RemoveLogSink(sink);
  }
  sink = new FileLogSink(log_path, append);
  google::AddLogSink(sink);
  // In the file only (stderr carries nothing but the one error line on bad
  // input): how this run's OpenMP threads waited.
  const char* wait_policy = std::getenv("OMP_WAIT_POLICY");
  sink->WriteLine(StrCat("OMP_WAIT_POLICY=",
                         wait_policy != nullptr
                             ? wait_policy
                             : "(unset: libgomp's default, busy waiting)"));
}

}  // namespace pina
