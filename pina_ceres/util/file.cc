#include "pina_ceres/util/file.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <system_error>

#include "pina_ceres/util/error.h"

namespace pina {
namespace fs = std::filesystem;

void RequireFile(const std::string& path, const std::string& what) {
  std::error_code error;
  PINA_INPUT_CHECK(fs::is_regular_file(path, error),
                   what,
                   " '",
                   path,
                   "' does not exist or is not a file");
}

void RequireDirectory(const std::string& path, const std::string& what) {
  std::error_code error;
  PINA_INPUT_CHECK(fs::is_directory(path, error),
                   what,
                   " '",
                   path,
                   "' does not exist or is not a folder");
}

void CreateDirectories(const std::string& path) {
  std::error_code error;
  fs::create_directories(path, error);
  PINA_INPUT_CHECK(!error && fs::is_directory(path),
                   "cannot create folder '",
                   path,
                   "': ",
                   error.message());
}

std::string JoinPath(const std::string& a, const std::string& b) {
  if (a.empty()) return b;
  return (fs::path(a) / b).string();
}

std::string ParentPath(const std::string& path) {
  return fs::path(path).parent_path().string();
}

std::string ResolvePath(const std::string& base_dir, const std::string& path) {
  if (path.empty() || fs::path(path).is_absolute() || base_dir.empty())
    return path;
  return (fs::path(base_dir) / path).lexically_normal().string();
}

std::vector<std::string> ListFiles(const std::string& dir,
                                   const std::string& extension) {
  RequireDirectory(dir, "folder");
  std::vector<std::string> files;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (!entry.is_regular_file()) continue;
    const std::string name = entry.path().filename().string();
    if (name.size() >= extension.size() &&
        name.compare(
            name.size() - extension.size(), extension.size(), extension) == 0) {
      files.push_back(entry.path().string());
    }
  }
  std::sort(files.begin(), files.end());
  return files;
}

void WriteFileAtomically(
    const std::string& path,
    const std::function<void(const std::string& temp_path)>& write) {
  const fs::path target(path);
  const fs::path temp =
      target.parent_path() / ("." + target.filename().string() + ".tmp");
  try {
    write(temp.string());
  } catch (...) {
    std::error_code ignored;
    fs::remove(temp, ignored);
    throw;
  }
  std::error_code error;
  fs::rename(temp, target, error);
  if (error) {
    fs::remove(temp, error);
    throw InputError(StrCat("cannot write '", path, "': ", error.message()));
  }
}

void WriteStringAtomically(const std::string& path,
                           const std::string& contents) {
  WriteFileAtomically(path, [&](const std::string& temp_path) {
    std::ofstream stream(temp_path, std::ios::binary | std::ios::trunc);
    PINA_INPUT_CHECK(stream.good(), "cannot open '", path, "' for writing");
    stream.write(contents.data(),
                 static_cast<std::streamsize>(contents.size()));
    stream.close();
    PINA_INPUT_CHECK(!stream.fail(), "cannot write '", path, "'");
  });
}

std::string ReadFileToString(const std::string& path) {
  RequireFile(path, "file");
  std::ifstream stream(path, std::ios::binary);
  PINA_INPUT_CHECK(stream.good(), "cannot open '", path, "' for reading");
  std::ostringstream contents;
  contents << stream.rdbuf();
  return contents.str();
}

std::string FrameFileName(int64_t frame, const std::string& extension) {
  char digits[24];
  std::snprintf(
      digits, sizeof(digits), "%06lld", static_cast<long long>(frame));
  return digits + extension;
}

}  // namespace pina
