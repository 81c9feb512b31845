// Morton codes and order: the bit interleaving, a permutation that is stable
// and puts the cells of a 2 x 2 x 2 block in Z order, non-finite points in
// cell 0, and the locality it is for (consecutive points close in space).
#include "pina_ceres/geometry/morton_order.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>

namespace pina {
namespace {

TEST(MortonCode, InterleavesTheBitsXYZ) {
  EXPECT_EQ(MortonCode(0, 0, 0), 0u);
  EXPECT_EQ(MortonCode(1, 0, 0), 1u);
  EXPECT_EQ(MortonCode(0, 1, 0), 2u);
  EXPECT_EQ(MortonCode(0, 0, 1), 4u);
  EXPECT_EQ(MortonCode(3, 0, 0), 9u);  // Bits 0 and 3.
  EXPECT_EQ(MortonCode(0, 2, 1), 16u + 4u);
  EXPECT_EQ(MortonCode(1023, 1023, 1023), (1u << 30) - 1);
}

TEST(MortonOrder, ZOrderOfACubeStableAndNonFinitePointsFirst) {
  // The corners of a cube, listed in reverse Z order, with a duplicate of
  // the last corner and a point with a NaN coordinate.
  std::vector<Eigen::Vector3d> points;
  for (int code = 7; code >= 0; --code) {
    points.emplace_back(code & 1, (code >> 1) & 1, (code >> 2) & 1);
  }
  points.push_back(Eigen::Vector3d::Zero());  // Index 8, same cell as 7.
  points.emplace_back(std::numeric_limits<double>::quiet_NaN(), 0, 0);  // 9.
  const std::vector<uint32_t> order = MortonOrder(points);
  // Cell 0: corner (0, 0, 0) (index 7), its duplicate (8), then the NaN
  // point (9, cell 0 too); then codes 1..7 = indices 6..0.
  EXPECT_EQ(order, (std::vector<uint32_t>{7, 8, 9, 6, 5, 4, 3, 2, 1, 0}));
  EXPECT_TRUE(MortonOrder({}).empty());
  // One point, or all in one place: the identity.
  EXPECT_EQ(MortonOrder({Eigen::Vector3d::Ones(), Eigen::Vector3d::Ones()}),
            (std::vector<uint32_t>{0, 1}));
}

TEST(MortonOrder, ConsecutivePointsAreClose) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> uniform(-1, 1);
  std::vector<Eigen::Vector3d> points(20000);
  for (Eigen::Vector3d& p : points) {
    p = Eigen::Vector3d(uniform(rng), uniform(rng), 0.1 * uniform(rng));
  }
  const std::vector<uint32_t> order = MortonOrder(points);
  std::vector<uint32_t> sorted = order;
  std::sort(sorted.begin(), sorted.end());
  std::vector<uint32_t> identity(points.size());
  std::iota(identity.begin(), identity.end(), 0u);
  ASSERT_EQ(sorted, identity);  // A permutation.
  double morton_step = 0, random_step = 0;
  for (size_t j = 1; j < points.size(); ++j) {
    morton_step += (points[order[j]] - points[order[j - 1]]).norm();
    random_step += (points[j] - points[j - 1]).norm();
  }
  // Random neighbours are ~1 apart; along the Z curve a few cells.
  EXPECT_LT(morton_step, 0.05 * random_step)
      << morton_step / points.size() << " vs " << random_step / points.size();
}

}  // namespace
}  // namespace pina
