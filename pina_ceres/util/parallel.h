// Parallel loops. OpenMP with a static schedule: the work items of pina_ceres (points,
// pixels, frames) are uniform enough that static chunks beat dynamic scheduling overhead.
#ifndef PINA_CERES_UTIL_PARALLEL_H_
#define PINA_CERES_UTIL_PARALLEL_H_

#include <cstdint>

namespace pina {

// Number of threads parallel loops use (OpenMP's default unless SetNumThreads was called).
int NumThreads();
void SetNumThreads(int num_threads);

// Runs body(i) for i in [begin, end) on NumThreads() threads. `body` must be thread safe.
// Exceptions thrown by `body` are rethrown (the first one) after the loop.
template <typename Body>
void ParallelFor(int64_t begin, int64_t end, const Body& body);

}  // namespace pina

#include "pina_ceres/util/parallel_impl.h"

#endif  // PINA_CERES_UTIL_PARALLEL_H_
