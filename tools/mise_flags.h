// The MISE flags of the tools that extract meshes from a learned avatar
// (pina_fit, pina_animate, pina_export), defined once in mise_flags.cc, which
// tools/CMakeLists.txt compiles into each of them (the library does not define
// them: every tool would register them). Each tool's --help lists them among
// its own flags (util/tool_main.h):
//   --mise_base_resolution --mise_upsampling_steps
#ifndef PINA_CERES_TOOLS_MISE_FLAGS_H_
#define PINA_CERES_TOOLS_MISE_FLAGS_H_

#include "pina_ceres/geometry/mise.h"

namespace pina {

// The flags' MiseOptions (after gflags parsed the command line), checked by
// MiseOptionsFromFlagValues: InputError naming the flag when one is out of
// range.
MiseOptions MiseOptionsFromFlags();

}  // namespace pina

#endif  // PINA_CERES_TOOLS_MISE_FLAGS_H_
