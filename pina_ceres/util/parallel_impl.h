// Template implementation of ParallelFor; include parallel.h instead.
#ifndef PINA_CERES_UTIL_PARALLEL_IMPL_H_
#define PINA_CERES_UTIL_PARALLEL_IMPL_H_

#include <exception>
#include <mutex>

namespace pina {

template <typename Body>
void ParallelFor(int64_t begin, int64_t end, const Body& body) {
  std::exception_ptr first_error;
  std::mutex error_mutex;
#pragma omp parallel for schedule(static) num_threads(NumThreads())
  for (int64_t i = begin; i < end; ++i) {
    try {
      body(i);
    } catch (...) {
      std::lock_guard<std::mutex> lock(error_mutex);
      if (!first_error) first_error = std::current_exception();
    }
  }
  if (first_error) std::rethrow_exception(first_error);
}

}  // namespace pina

#endif  // PINA_CERES_UTIL_PARALLEL_IMPL_H_
