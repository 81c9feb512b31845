// Uniform01: the documented mapping of the generator's bits, its range, and a
// uniform distribution (mean and deciles of many draws).
#include "pina_ceres/util/random.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

namespace pina {
namespace {

TEST(Uniform01, TopFiftyThreeBitsOfTheGenerator) {
  std::mt19937_64 rng(42), reference(42);
  for (int i = 0; i < 100; ++i) {
    const uint64_t bits = reference() >> 11;
    EXPECT_EQ(Uniform01(&rng), std::ldexp(static_cast<double>(bits), -53));
  }
}

TEST(Uniform01, UniformOnTheUnitInterval) {
  std::mt19937_64 rng(7);
  constexpr int kCount = 100000;
  std::vector<int> deciles(10, 0);
  double sum = 0;
  for (int i = 0; i < kCount; ++i) {
    const double u = Uniform01(&rng);
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    sum += u;
    ++deciles[static_cast<int>(u * 10)];
  }
  // Mean 1/2 with standard error sqrt(1/12 / N) ~ 0.0009; deciles N/10 with
  // standard deviation ~95.
  EXPECT_NEAR(sum / kCount, 0.5, 0.005);
  for (const int count : deciles) EXPECT_NEAR(count, kCount / 10, 600);
}

}  // namespace
}  // namespace pina
