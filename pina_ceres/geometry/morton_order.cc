#include "pina_ceres/geometry/morton_order.h"

#include <glog/logging.h>

#include <algorithm>
#include <limits>

#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

// Spreads the low 10 bits of x to every third bit.
uint32_t SpreadBits10(uint32_t x) {
  x &= 0x3ff;
  x = (x | (x << 16)) & 0x030000ff;
  x = (x | (x << 8)) & 0x0300f00f;
  x = (x | (x << 4)) & 0x030c30c3;
  x = (x | (x << 2)) & 0x09249249;
  return x;
}

// Sorts keys by their bits 32..61 (a 30-bit Morton code above a 32-bit index):
// three counting-sort passes of 10 bits, O(n), stable.
void RadixSortMortonKeys(std::vector<uint64_t>* keys) {
  std::vector<uint64_t> buffer(keys->size());
  std::vector<uint32_t> offsets(1024);
  for (int pass = 0; pass < 3; ++pass) {
    const int shift = 32 + 10 * pass;
    std::fill(offsets.begin(), offsets.end(), 0);
    for (const uint64_t key : *keys) ++offsets[(key >> shift) & 1023];
    uint32_t sum = 0;
    for (uint32_t& offset : offsets) {
      const uint32_t count = offset;
      offset = sum;
      sum += count;
    }
    for (const uint64_t key : *keys)
      buffer[offsets[(key >> shift) & 1023]++] = key;
    keys->swap(buffer);
  }
}

}  // namespace

uint32_t MortonCode(uint32_t x, uint32_t y, uint32_t z) {
  return SpreadBits10(x) | SpreadBits10(y) << 1 | SpreadBits10(z) << 2;
}

std::vector<uint32_t> MortonOrder(const std::vector<Eigen::Vector3d>& points) {
  const int64_t n = static_cast<int64_t>(points.size());
  CHECK_LT(n, int64_t{1} << 32);
  Eigen::Vector3d lo =
      Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (const Eigen::Vector3d& p : points) {
    if (!p.allFinite()) continue;
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const double extent = (hi - lo).maxCoeff();
  const double scale = extent > 0 ? 1023.0 / extent : 0.0;
  std::vector<uint64_t> keys(n);
  ParallelFor(0, n, [&](int64_t i) {
    uint32_t cells[3];
    for (int axis = 0; axis < 3; ++axis) {
      // NaN for non-finite coordinates, which go to cell 0.
      const double cell = (points[i][axis] - lo[axis]) * scale;
      cells[axis] =
          cell > 0 ? static_cast<uint32_t>(std::min(cell, 1023.0)) : 0;
    }
    keys[i] = (static_cast<uint64_t>(MortonCode(cells[0], cells[1], cells[2]))
               << 32) |
              static_cast<uint64_t>(i);
  });
  RadixSortMortonKeys(&keys);
  std::vector<uint32_t> order(n);
  for (int64_t j = 0; j < n; ++j) {
    order[j] = static_cast<uint32_t>(keys[j] & 0xffffffffu);
  }
  return order;
}

}  // namespace pina
