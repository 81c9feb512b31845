#include "pina_ceres/util/tool_main.h"

#include <cstdio>
#include <exception>

#include <gflags/gflags.h>
#include <glog/logging.h>

#include "pina_ceres/util/error.h"

namespace pina {

int RunTool(int argc,
            char** argv,
            const std::string& usage,
            const std::function<int()>& body) {
  google::InitGoogleLogging(argv[0]);
  FLAGS_logtostderr = true;
  gflags::SetUsageMessage(usage);
  gflags::ParseCommandLineFlags(&argc, &argv, true);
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

namespace {

// Copies every log line to one file with a fixed name (glog's own files carry dates and
// pids in their names, which users cannot find).
class FileLogSink : public google::LogSink {
 public:
  explicit FileLogSink(const std::string& path) : file_(std::fopen(path.c_str(), "w")) {
    PINA_INPUT_CHECK(file_ != nullptr, "cannot open log file '", path, "' for writing");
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
    std::fprintf(file_, "%s\n", text.c_str());
    std::fflush(file_);
  }

 private:
  std::FILE* file_;
};

}  // namespace

void LogToFile(const std::string& log_path) {
  static FileLogSink* sink = nullptr;  // Lives until the process exits.
  if (sink != nullptr) {
    google::RemoveLogSink(sink);
  }
  sink = new FileLogSink(log_path);
  google::AddLogSink(sink);
}

}  // namespace pina
