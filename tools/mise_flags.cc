#include "tools/mise_flags.h"

#include <gflags/gflags.h>

DEFINE_int32(mise_base_resolution,
             32,
             "MISE cells along the canonical box's longest side, coarsest.");
DEFINE_int32(mise_upsampling_steps,
             2,
             "MISE subdivisions (final cells = base * 2^steps).");

namespace pina {

MiseOptions MiseOptionsFromFlags() {
  return MiseOptionsFromFlagValues(FLAGS_mise_base_resolution,
                                   FLAGS_mise_upsampling_steps);
}

}  // namespace pina
