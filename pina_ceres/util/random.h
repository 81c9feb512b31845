// Portable random numbers: the same values from the same seed with every
// standard library. std::mt19937_64's output is fixed by the standard, but
// std::uniform_real_distribution's and std::normal_distribution's mappings to
// doubles are implementation defined, so samplers whose results must be
// reproducible everywhere (surface samples, the metrics' sample points, the
// synthetic sensor noise) map the generator's output here.
#ifndef PINA_CERES_UTIL_RANDOM_H_
#define PINA_CERES_UTIL_RANDOM_H_

#include <cmath>
#include <random>
#include <utility>

namespace pina {

// Uniform in [0, 1): the generator's top 53 bits times 2^-53 (every value a
// multiple of 2^-53, 1 never reached).
inline double Uniform01(std::mt19937_64* rng) {
  return static_cast<double>((*rng)() >> 11) * 0x1.0p-53;
}

// Two independent standard normal values: Box-Muller on two Uniform01 draws.
inline std::pair<double, double> StandardNormalPair(std::mt19937_64* rng) {
  const double radius = std::sqrt(-2.0 * std::log(1.0 - Uniform01(rng)));
  const double angle = 2.0 * M_PI * Uniform01(rng);
  return {radius * std::cos(angle), radius * std::sin(angle)};
}

// One standard normal value (the first of a StandardNormalPair).
inline double StandardNormal(std::mt19937_64* rng) {
  return StandardNormalPair(rng).first;
}

}  // namespace pina

#endif  // PINA_CERES_UTIL_RANDOM_H_
