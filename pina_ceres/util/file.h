// File-system helpers: existence checks with clear errors, path joining, and
// atomic writes (write to a temporary file in the same folder, then rename), so
// that a crash or an error never leaves a partial output behind.
#ifndef PINA_CERES_UTIL_FILE_H_
#define PINA_CERES_UTIL_FILE_H_

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace pina {

// Throws InputError "<what> '<path>' does not exist" unless `path` is a regular
// file.
void RequireFile(const std::string& path, const std::string& what);
// Throws InputError unless `path` is a directory.
void RequireDirectory(const std::string& path, const std::string& what);
// Creates `path` and its parents; throws InputError when that fails.
void CreateDirectories(const std::string& path);

std::string JoinPath(const std::string& a, const std::string& b);
// Folder of a path ("" for a bare file name).
std::string ParentPath(const std::string& path);
// Resolves `path` against `base_dir` unless it is absolute or empty.
std::string ResolvePath(const std::string& base_dir, const std::string& path);

// Regular files in `dir` whose names end with `extension` (e.g. ".png"), sorted
// by name.
std::vector<std::string> ListFiles(const std::string& dir,
                                   const std::string& extension);

// Calls write(temp_path) and renames temp_path to `path` only if it returns
// without throwing; otherwise removes the temporary file and rethrows.
void WriteFileAtomically(
    const std::string& path,
    const std::function<void(const std::string& temp_path)>& write);

// Writes `contents` to `path` byte for byte (binary mode: no newline
// translation) through WriteFileAtomically: on any error `path` is left as it
// was and InputError names it.
void WriteStringAtomically(const std::string& path,
                           const std::string& contents);

// Reads a whole file into a string; throws InputError when it cannot be read.
std::string ReadFileToString(const std::string& path);

// "NNNNNN" + extension (frame 12, ".ply" -> "000012.ply"): the name of a
// frame's file in every per-frame folder the tools read and write.
std::string FrameFileName(int64_t frame, const std::string& extension);

}  // namespace pina

#endif  // PINA_CERES_UTIL_FILE_H_
