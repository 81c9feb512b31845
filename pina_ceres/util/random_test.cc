// Uniform01: the documented mapping of the generator's bits, its range, and a
// uniform distribution (mean and deciles of many draws). StandardNormalPair:
// Box-Muller on two Uniform01 draws, and a standard normal distribution.
#include "pina_ceres/util/random.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <utility>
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

TEST(StandardNormalPair, BoxMullerOnTwoUniformDraws) {
  std::mt19937_64 rng(3), reference(3);
  for (int i = 0; i < 100; ++i) {
    const double u = Uniform01(&reference), v = Uniform01(&reference);
    const double radius = std::sqrt(-2.0 * std::log(1.0 - u));
    const std::pair<double, double> pair = StandardNormalPair(&rng);
    EXPECT_EQ(pair.first, radius * std::cos(2.0 * M_PI * v));
    EXPECT_EQ(pair.second, radius * std::sin(2.0 * M_PI * v));
  }
  std::mt19937_64 a(5), b(5);
  EXPECT_EQ(StandardNormal(&a), StandardNormalPair(&b).first);
}

TEST(StandardNormalPair, StandardNormalAndUncorrelated) {
  std::mt19937_64 rng(11);
  constexpr int kCount = 100000;
  double sum = 0, sum_squares = 0, product = 0;
  int within_one_sigma = 0;
  for (int i = 0; i < kCount; ++i) {
    const auto [x, y] = StandardNormalPair(&rng);
    sum += x + y;
    sum_squares += x * x + y * y;
    product += x * y;
    within_one_sigma += (std::abs(x) < 1) + (std::abs(y) < 1);
  }
  // 2N values: mean 0 (standard error ~0.0022), variance 1 (~0.0032), no
  // correlation within a pair (~0.0032), 68.27 % within one sigma (~0.1 %).
  EXPECT_NEAR(sum / (2 * kCount), 0.0, 0.01);
  EXPECT_NEAR(sum_squares / (2 * kCount), 1.0, 0.015);
  EXPECT_NEAR(product / kCount, 0.0, 0.015);
  EXPECT_NEAR(
      static_cast<double>(within_one_sigma) / (2 * kCount), 0.6827, 0.005);
}

}  // namespace
}  // namespace pina
