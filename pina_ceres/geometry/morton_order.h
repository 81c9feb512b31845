// Morton (Z-curve) order of points in space: sorted by the interleaved bits
// of their cells on a 1024^3 grid over their bounding box, points that are
// near each other are mostly near each other in the order too, so consecutive
// queries of a spatial index touch the same parts of it
// (MeshDistanceField::SignedDistances runs its batches in this order).
#ifndef PINA_CERES_GEOMETRY_MORTON_ORDER_H_
#define PINA_CERES_GEOMETRY_MORTON_ORDER_H_

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace pina {

// The 30-bit Morton code of a cell (x, y, z), each in 0..1023: bit 3k + axis
// of the code is bit k of the axis's coordinate.
uint32_t MortonCode(uint32_t x, uint32_t y, uint32_t z);

// The indices of `points` (fewer than 2^32) in Morton order: cells are cubes
// (the bounding box's longest side / 1023) over the bounding box of the finite
// points; a non-finite coordinate counts as cell 0 on its axis. Stable: points
// in the same cell keep their order. O(n) (radix sort); the codes are computed
// on NumThreads() threads.
std::vector<uint32_t> MortonOrder(const std::vector<Eigen::Vector3d>& points);

}  // namespace pina

#endif  // PINA_CERES_GEOMETRY_MORTON_ORDER_H_
