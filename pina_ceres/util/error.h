// Errors in user input (files, flags, data) versus programmer errors.
//
// Programmer errors use glog's CHECK and abort. Anything a user can cause (a missing file,
// a depth PNG of the wrong type, arrays of the wrong shape) throws pina::InputError with a
// one-line message that names the file and what was expected. Tools catch it at main()
// (see RunTool in util/tool_main.h), print it and exit with status 1.
#ifndef PINA_CERES_UTIL_ERROR_H_
#define PINA_CERES_UTIL_ERROR_H_

#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

namespace pina {

class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Concatenates any streamable values into one string.
template <typename... Args>
std::string StrCat(Args&&... args) {
  std::ostringstream stream;
  (stream << ... << std::forward<Args>(args));
  return stream.str();
}

}  // namespace pina

// Throws pina::InputError(StrCat(...)) when `condition` is false.
#define PINA_INPUT_CHECK(condition, ...)                        \
  do {                                                          \
    if (!(condition)) {                                         \
      throw ::pina::InputError(::pina::StrCat(__VA_ARGS__));   \
    }                                                           \
  } while (false)

#endif  // PINA_CERES_UTIL_ERROR_H_
