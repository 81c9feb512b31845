// Portable random numbers: the same values from the same seed with every
// standard library. std::mt19937_64's output is fixed by the standard, but
// std::uniform_real_distribution's mapping to doubles is implementation
// defined, so samplers whose results must be reproducible everywhere (surface
// samples, the metrics' sample points) map the generator's output here.
#ifndef PINA_CERES_UTIL_RANDOM_H_
#define PINA_CERES_UTIL_RANDOM_H_

#include <random>

namespace pina {

// Uniform in [0, 1): the generator's top 53 bits times 2^-53 (every value a
// multiple of 2^-53, 1 never reached).
inline double Uniform01(std::mt19937_64* rng) {
  return static_cast<double>((*rng)() >> 11) * 0x1.0p-53;
}

}  // namespace pina

#endif  // PINA_CERES_UTIL_RANDOM_H_
