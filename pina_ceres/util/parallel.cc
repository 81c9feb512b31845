#include "pina_ceres/util/parallel.h"

#include <omp.h>

#include <glog/logging.h>

namespace pina {
namespace {
int g_num_threads = 0;  // 0: OpenMP's default.
}  // namespace

int NumThreads() { return g_num_threads > 0 ? g_num_threads : omp_get_max_threads(); }

void SetNumThreads(int num_threads) {
  CHECK_GE(num_threads, 0);
  g_num_threads = num_threads;
}

}  // namespace pina
