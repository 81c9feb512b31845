// MeshDistanceField's queries: the traversal of the BVH (vectorised box and
// triangle-group distances, single queries and packets of 8), the exact test of
// the near candidates, signed distances (batches in Morton order), the
// pseudo-normals' lookup and winding numbers. One triangle's exact closest
// point is in triangle.cc, the Morton order in morton_order.cc, the
// construction in mesh_distance.cc.
#include <glog/logging.h>

#include <Eigen/Core>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <vector>

#include "pina_ceres/geometry/mesh_distance.h"
#include "pina_ceres/geometry/morton_order.h"
#include "pina_ceres/geometry/triangle.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Pruning margin relative to the coordinate magnitude (see GroupDistances2).
constexpr double kRelativeMargin = 5e-5;
// Batches are cut into chunks of consecutive Morton-ordered queries; a query
// passes its closest leaf on to the next one within its chunk.
constexpr int kChunkSize = 512;
constexpr int64_t kMinBatchToSort = 64;

// GCC/Clang vector extensions: 8 floats are one AVX register (two SSE registers
// without AVX), 4 floats one SSE register.
typedef float Float8 __attribute__((vector_size(32), aligned(32)));
typedef int32_t Int8 __attribute__((vector_size(32), aligned(32)));
typedef float Float4 __attribute__((vector_size(16), aligned(16)));
typedef int32_t Int4 __attribute__((vector_size(16), aligned(16)));

inline Float8 Clamp01(Float8 x) {
  const Float8 zero = {}, one = zero + 1.0f;
  x = x > zero ? x : zero;
  return x < one ? x : one;
}

// Field indices of TriangleGroup::value (checked against the class's enum in
// VisitGroup, which may name the private type).
// clang-format off
enum GroupField {
  kAx, kAy, kAz, kUx, kUy, kUz, kVx, kVy, kVz, kNx, kNy, kNz,
  kIuu, kIuv, kIvv, kInvUU, kInvVV, kUUmUV, kInvWW, kNumGroupFields
};
// clang-format on

// Approximate squared distances from q (relative to the field's centre) to the
// triangles of a group, all lanes at once. For a triangle with corner a and
// edges u = b - a, v = c - a, the barycentric coordinates (s, t) of q's
// projection onto the plane decide whether the projection lies inside. If so,
// the result is the squared plane distance (n . (q - a))^2; otherwise the
// closest point is on an edge, and the result is the minimum over the three
// clamped segment projections. Each candidate is the squared norm of a
// difference computed directly (no cancellation of large terms).
//
// Error analysis (eps = 2^-24, M = |q| + max |vertex|, relative to the
// centre): float rounding moves the corners by <= 2 eps M; the edge and plane
// distances then carry errors of a few eps M. The interior test can only
// misclassify when the true projection is within 2 eps M / sin^2(angle at a)
// of an edge, which changes the result by no more than that; the largest angle
// is at a, and needles (sin^2 < kNeedleSin2, see MakeGroup) have zero
// interior coefficients, so s = t = 0 always counts as inside and they get the
// plane distance, a lower bound. Degenerate and nearly collinear triangles
// have a zero normal (bound 0: always tested exactly). So for the accurate
// lanes |sqrt(result) - distance| < 50 eps M < kRelativeMargin M, and for the
// others sqrt(result) < distance + 50 eps M.
inline Float8 GroupDistances2(const float (&g)[kNumGroupFields][8],
                              float qx,
                              float qy,
                              float qz) {
  auto field = [&g](int f) { return *reinterpret_cast<const Float8*>(g[f]); };
  const Float8 zero = {};
  const Float8 px = qx - field(kAx), py = qy - field(kAy), pz = qz - field(kAz);
  const Float8 ux = field(kUx), uy = field(kUy), uz = field(kUz);
  const Float8 vx = field(kVx), vy = field(kVy), vz = field(kVz);
  const Float8 d1 = ux * px + uy * py + uz * pz;
  const Float8 d2 = vx * px + vy * py + vz * pz;
  // Projection (s, t) onto the plane: [uu uv; uv vv] (s, t) = (d1, d2).
  const Float8 s = d1 * field(kIvv) - d2 * field(kIuv);
  const Float8 t = d2 * field(kIuu) - d1 * field(kIuv);
  const Int8 inside = (s >= zero) & (t >= zero) & (s + t <= zero + 1.0f);
  const Float8 plane = field(kNx) * px + field(kNy) * py + field(kNz) * pz;
  // Edge a-b.
  const Float8 sab = Clamp01(d1 * field(kInvUU));
  const Float8 ex = px - sab * ux, ey = py - sab * uy, ez = pz - sab * uz;
  const Float8 edge_ab = ex * ex + ey * ey + ez * ez;
  // Edge a-c.
  const Float8 tac = Clamp01(d2 * field(kInvVV));
  const Float8 fx = px - tac * vx, fy = py - tac * vy, fz = pz - tac * vz;
  const Float8 edge_ac = fx * fx + fy * fy + fz * fz;
  // Edge b-c: (q - b) . (c - b) = d2 - d1 + uu - uv.
  const Float8 wbc = Clamp01((d2 - d1 + field(kUUmUV)) * field(kInvWW));
  const Float8 gx = px - ux - wbc * (vx - ux), gy = py - uy - wbc * (vy - uy),
               gz = pz - uz - wbc * (vz - uz);
  const Float8 edge_bc = gx * gx + gy * gy + gz * gz;
  Float8 edge = edge_ab < edge_ac ? edge_ab : edge_ac;
  edge = edge < edge_bc ? edge : edge_bc;
  return inside ? plane * plane : edge;
}

// Bit l set where lane l of the comparison result is true.
inline int LaneMask(Int8 condition) {
#ifdef __AVX__
  return __builtin_ia32_movmskps256(reinterpret_cast<Float8>(condition));
#else
  int mask = 0;
  for (int lane = 0; lane < 8; ++lane) mask |= (condition[lane] & 1) << lane;
  return mask;
#endif
}

// Smallest lane.
inline float MinLane(Float8 x) {
  const Float4 lo = {x[0], x[1], x[2], x[3]}, hi = {x[4], x[5], x[6], x[7]};
  Float4 m = lo < hi ? lo : hi;
  const Float4 swapped = {m[2], m[3], m[0], m[1]};
  m = m < swapped ? m : swapped;
  return std::min(m[0], m[1]);
}

}  // namespace

// The search runs on the float distances only: it keeps the smallest accurate
// one, A, and every triangle whose float distance is within 2 margins of A at
// the time it is seen (the candidates). Accurate float distances are within one
// margin of the exact distance, so the exact minimum d* is <= A + margin, and
// the exact closest triangle (whose float value, accurate or a lower bound, is
// <= d* + margin <= A + 2 margin) is among the candidates; boxes and triangles
// farther than A + 2 margin can be skipped. The exact double-precision test
// then runs on the candidates only, which are the near-ties around the closest
// point (typically the 1-6 triangles around an edge or vertex).
struct MeshDistanceField::Search {
  struct Candidate {
    float distance2;  // Float approximation.
    int32_t leaf;
  };
  static constexpr int kInlineCandidates = 64;

  Eigen::Vector3d query;
  float qx, qy, qz;
  double margin;
  float best_approximate2 = std::numeric_limits<float>::infinity();
  // Squared (A + 2 margin).
  float threshold2 = std::numeric_limits<float>::infinity();
  int num_candidates = 0;
  Candidate candidates[kInlineCandidates];
  std::vector<Candidate>
      overflow;  // Only for pathological ties (many equal distances).

  void UpdateThreshold() {
    const double reach =
        std::sqrt(static_cast<double>(best_approximate2)) + 2 * margin;
    threshold2 = static_cast<float>(reach * reach * (1 + 1e-6));
  }
  void Add(float distance2, int leaf) {
    if (num_candidates == kInlineCandidates) {
      // Drop the candidates that the threshold has ruled out since they were
      // added.
      int kept = 0;
      for (int i = 0; i < num_candidates; ++i) {
        if (candidates[i].distance2 <= threshold2)
          candidates[kept++] = candidates[i];
      }
      num_candidates = kept;
      if (num_candidates == kInlineCandidates) {
        overflow.insert(
            overflow.end(), candidates, candidates + num_candidates);
        num_candidates = 0;
      }
    }
    candidates[num_candidates++] = {distance2, leaf};
  }
};

void MeshDistanceField::VisitGroup(int group, Search* search) const {
  static_assert(int{TriangleGroup::kNumFields} == int{kNumGroupFields} &&
                    int{TriangleGroup::kNx} == int{kNx} &&
                    int{TriangleGroup::kInteriorUU} == int{kIuu} &&
                    int{TriangleGroup::kInverseWW} == int{kInvWW} &&
                    kGroupSize == 8,
                "GroupDistances2 layout");
  const Float8 distances2 =
      GroupDistances2(groups_[group].value, search->qx, search->qy, search->qz);
  const int valid = (1 << group_sizes_[group]) - 1;
  int lanes = LaneMask(distances2 <= Float8{} + search->threshold2) & valid;
  if (lanes == 0) return;
  // Smallest accurate float distance of the group (lanes that are unused or
  // only lower bounds count as infinitely far).
  const Int8 used =
      (Int8{1, 2, 4, 8, 16, 32, 64, 128} & group_accurate_lanes_[group]) != 0;
  const float nearest = MinLane(
      used ? distances2 : Float8{} + std::numeric_limits<float>::infinity());
  if (nearest < search->best_approximate2) {
    search->best_approximate2 = nearest;
    search->UpdateThreshold();
    lanes &= LaneMask(distances2 <= Float8{} + search->threshold2);
  }
  for (; lanes != 0; lanes &= lanes - 1) {
    const int lane = __builtin_ctz(lanes);
    search->Add(distances2[lane], group * kGroupSize + lane);
  }
}

void MeshDistanceField::StartSearch(const Eigen::Vector3d& query,
                                    Search* search) const {
  search->query = query;
  const Eigen::Vector3d relative = query - center_;
  search->qx = static_cast<float>(relative.x());
  search->qy = static_cast<float>(relative.y());
  search->qz = static_cast<float>(relative.z());
  search->margin =
      kRelativeMargin * (relative.norm() + std::sqrt(3.0) * half_extent_);
}

MeshDistanceField::Closest MeshDistanceField::FinishSearch(
    Search* search_pointer, int* group) const {
  Search& search = *search_pointer;
  const Eigen::Vector3d& query = search.query;
  Closest closest;
  // Exact tests of the candidates still within the threshold, nearest (float)
  // first; once the exact distance d is known, candidates with float distance >
  // d + margin cannot be closer.
  Search::Candidate* candidates = search.candidates;
  int num_candidates = search.num_candidates;
  if (!search.overflow.empty()) {
    search.overflow.insert(search.overflow.end(),
                           search.candidates,
                           search.candidates + search.num_candidates);
    candidates = search.overflow.data();
    num_candidates = static_cast<int>(search.overflow.size());
  }
  // The candidate with the smallest float distance first: its exact distance d
  // usually rules out all the others (float distance > d + margin). The rest in
  // any order: ties are broken by leaf index, so the order does not change the
  // result.
  int nearest = 0;
  for (int i = 1; i < num_candidates; ++i) {
    if (candidates[i].distance2 < candidates[nearest].distance2) nearest = i;
  }
  double best2 = std::numeric_limits<double>::infinity();
  float exact_threshold2 = search.threshold2;
  int best_leaf = -1;
  auto test = [&](const Search::Candidate& c) {
    if (!(c.distance2 <= exact_threshold2)) return;
    const LeafTriangle& t = leaf_triangles_[c.leaf];
    TriangleFeature feature;
    const Eigen::Vector3d point =
        ClosestPointOnTriangle(query, t.a, t.b, t.c, &feature);
    const double distance2 = (point - query).squaredNorm();
    if (distance2 < best2 || (distance2 == best2 && c.leaf < best_leaf)) {
      best2 = distance2;
      best_leaf = c.leaf;
      closest.point = point;
      closest.feature = feature;
      const double reach = std::sqrt(distance2) + search.margin;
      exact_threshold2 = std::min(
          exact_threshold2, static_cast<float>(reach * reach * (1 + 1e-6)));
    }
  };
  if (num_candidates > 0) test(candidates[nearest]);
  for (int i = 0; i < num_candidates; ++i) {
    if (i != nearest) test(candidates[i]);
  }
  CHECK_GE(best_leaf, 0);
  closest.face = leaf_faces_[best_leaf];
  closest.distance = std::sqrt(best2);
  *group = best_leaf / kGroupSize;
  return closest;
}

MeshDistanceField::Closest MeshDistanceField::ClosestPointWithHint(
    const Eigen::Vector3d& query, int* hint) const {
  if (faces_.empty()) return Closest();
  Search search;
  StartSearch(query, &search);
  if (*hint >= 0) VisitGroup(*hint, &search);

  // Depth first, nearest child first: leaf children are visited right away in
  // order of their box distance, the nearest inner child is descended into, the
  // other inner children are pushed (with their box distances, to be skipped if
  // the bound has shrunk below them by the time they are popped).
  struct Entry {
    int32_t node;
    float distance2;
  };
  Entry stack[(kNodeWidth - 1) * kMaxDepth + 8];
  int top = 0;
  const Float4 qx = Float4{} + search.qx, qy = Float4{} + search.qy,
               qz = Float4{} + search.qz;
  const Float4 zero = {};
  int current = 0;
  while (true) {
    const Node& node = nodes_[current];
    auto load = [](const float* p) {
      return *reinterpret_cast<const Float4*>(p);
    };
    Float4 dx = load(node.lo[0]) - qx, dy = load(node.lo[1]) - qy,
           dz = load(node.lo[2]) - qz;
    const Float4 ex = qx - load(node.hi[0]), ey = qy - load(node.hi[1]),
                 ez = qz - load(node.hi[2]);
    dx = dx > ex ? dx : ex;
    dy = dy > ey ? dy : ey;
    dz = dz > ez ? dz : ez;
    dx = dx > zero ? dx : zero;
    dy = dy > zero ? dy : zero;
    dz = dz > zero ? dz : zero;
    const Float4 distance2 = dx * dx + dy * dy + dz * dz;
    const Int4 count = *reinterpret_cast<const Int4*>(node.count);
    const Int4 open =
        (distance2 <= Float4{} + search.threshold2) & (count >= Int4{});
    // The open children sorted by distance (insertion sort of <= 4).
    int slots[kNodeWidth];
    int num_open = 0;
    for (int slot = 0; slot < kNodeWidth; ++slot) {
      if (!open[slot]) continue;
      int k = num_open++;
      while (k > 0 && distance2[slots[k - 1]] > distance2[slot]) {
        slots[k] = slots[k - 1];
        --k;
      }
      slots[k] = slot;
    }
    int next = -1;
    for (int k = 0; k < num_open; ++k) {
      const int slot = slots[k];
      if (count[slot] > 0) {
        if (node.child[slot] != *hint && distance2[slot] <= search.threshold2) {
          VisitGroup(node.child[slot], &search);
        }
      } else if (next < 0) {
        next = slot;
      }
    }
    // Inner children beyond the nearest, farthest pushed first.
    for (int k = num_open - 1; k >= 0; --k) {
      const int slot = slots[k];
      if (slot == next || count[slot] != 0) continue;
      if (distance2[slot] <= search.threshold2) {
        stack[top++] = {node.child[slot], distance2[slot]};
      }
    }
    if (next >= 0 && distance2[next] <= search.threshold2) {
      current = node.child[next];
      continue;
    }
    while (top > 0 && stack[top - 1].distance2 > search.threshold2) --top;
    if (top == 0) break;
    current = stack[--top].node;
  }
  return FinishSearch(&search, hint);
}

void MeshDistanceField::ClosestPointsPacket(const Eigen::Vector3d* queries,
                                            int count,
                                            int* hint,
                                            Closest* closest) const {
  CHECK(count >= 1 && count <= 8);
  CHECK(!faces_.empty());
  Search search[8];
  // Query coordinates and bounds by lane; unused lanes get a negative bound
  // (never open).
  alignas(32) float x[8], y[8], z[8], threshold2[8];
  for (int lane = 0; lane < 8; ++lane) {
    const int q = std::min(lane, count - 1);
    if (lane < count) {
      StartSearch(queries[q], &search[q]);
      if (*hint >= 0) VisitGroup(*hint, &search[q]);
    }
    x[lane] = search[q].qx;
    y[lane] = search[q].qy;
    z[lane] = search[q].qz;
    threshold2[lane] = lane < count ? search[q].threshold2 : -1.0f;
  }
  auto load8 = [](const float* p) {
    return *reinterpret_cast<const Float8*>(p);
  };
  const Float8 qx = load8(x), qy = load8(y), qz = load8(z);
  const Float8 zero = {};

  struct alignas(32) Entry {
    Float8 distance2;
    int32_t node;
  };
  Entry stack[(kNodeWidth - 1) * kMaxDepth + 8];
  int top = 0;
  int current = 0;
  while (true) {
    const Node& node = nodes_[current];
    const Float8 bound2 = load8(threshold2);
    Float8 distance2[kNodeWidth];
    int lanes[kNodeWidth];
    float order_key[kNodeWidth];
    int slots[kNodeWidth];
    int num_open = 0;
    for (int slot = 0; slot < kNodeWidth; ++slot) {
      if (node.count[slot] < 0) continue;
      Float8 dx = node.lo[0][slot] - qx, dy = node.lo[1][slot] - qy,
             dz = node.lo[2][slot] - qz;
      const Float8 ex = qx - node.hi[0][slot], ey = qy - node.hi[1][slot],
                   ez = qz - node.hi[2][slot];
      dx = dx > ex ? dx : ex;
      dy = dy > ey ? dy : ey;
      dz = dz > ez ? dz : ez;
      dx = dx > zero ? dx : zero;
      dy = dy > zero ? dy : zero;
      dz = dz > zero ? dz : zero;
      const Float8 d2 = dx * dx + dy * dy + dz * dz;
      const Int8 open = d2 <= bound2;
      const int mask = LaneMask(open);
      if (mask == 0) continue;
      distance2[slot] = d2;
      lanes[slot] = mask;
      // Visiting order: by the nearest open query.
      const float key =
          MinLane(open ? d2 : zero + std::numeric_limits<float>::infinity());
      order_key[slot] = key;
      int k = num_open++;
      while (k > 0 && order_key[slots[k - 1]] > key) {
        slots[k] = slots[k - 1];
        --k;
      }
      slots[k] = slot;
    }
    int next = -1;
    for (int k = 0; k < num_open; ++k) {
      const int slot = slots[k];
      if (node.count[slot] > 0) {
        if (node.child[slot] == *hint) continue;
        for (int mask = lanes[slot]; mask != 0; mask &= mask - 1) {
          const int lane = __builtin_ctz(mask);
          if (distance2[slot][lane] <= threshold2[lane]) {
            VisitGroup(node.child[slot], &search[lane]);
            threshold2[lane] = search[lane].threshold2;
          }
        }
      } else if (next < 0) {
        next = slot;
      }
    }
    // Inner children beyond the nearest, farthest pushed first.
    for (int k = num_open - 1; k >= 0; --k) {
      const int slot = slots[k];
      if (slot == next || node.count[slot] != 0) continue;
      stack[top].distance2 = distance2[slot];
      stack[top].node = node.child[slot];
      ++top;
    }
    if (next >= 0) {
      current = node.child[next];
      continue;
    }
    while (top > 0 &&
           LaneMask(stack[top - 1].distance2 <= load8(threshold2)) == 0)
      --top;
    if (top == 0) break;
    current = stack[--top].node;
  }
  int group = *hint;
  for (int q = 0; q < count; ++q) closest[q] = FinishSearch(&search[q], &group);
  *hint = group;
}

MeshDistanceField::Closest MeshDistanceField::ClosestPoint(
    const Eigen::Vector3d& query) const {
  int hint = -1;
  return ClosestPointWithHint(query, &hint);
}

MeshDistanceField::Closest MeshDistanceField::ClosestPointBruteForce(
    const Eigen::Vector3d& query) const {
  Closest closest;
  double best2 = std::numeric_limits<double>::infinity();
  for (int f = 0; f < num_faces(); ++f) {
    TriangleFeature feature;
    const Eigen::Vector3d point =
        ClosestPointOnTriangle(query,
                               vertices_[faces_[f][0]],
                               vertices_[faces_[f][1]],
                               vertices_[faces_[f][2]],
                               &feature);
    const double distance2 = (point - query).squaredNorm();
    if (distance2 < best2) {
      best2 = distance2;
      closest.point = point;
      closest.face = f;
      closest.feature = feature;
    }
  }
  if (closest.face >= 0) closest.distance = std::sqrt(best2);
  return closest;
}

Eigen::Vector3d MeshDistanceField::PseudoNormal(int face,
                                                TriangleFeature feature) const {
  CHECK_GE(face, 0);
  CHECK_LT(face, num_faces());
  switch (feature) {
    case TriangleFeature::kFace:
      return face_normals_[face];
    case TriangleFeature::kVertex0:
      return vertex_normals_[faces_[face][0]];
    case TriangleFeature::kVertex1:
      return vertex_normals_[faces_[face][1]];
    case TriangleFeature::kVertex2:
      return vertex_normals_[faces_[face][2]];
    case TriangleFeature::kEdge01:
      return edge_normals_[3 * face + 0];
    case TriangleFeature::kEdge12:
      return edge_normals_[3 * face + 1];
    case TriangleFeature::kEdge20:
      return edge_normals_[3 * face + 2];
  }
  return face_normals_[face];
}

double MeshDistanceField::SignedDistanceOf(const Eigen::Vector3d& query,
                                           const Closest& closest,
                                           Eigen::Vector3d* gradient) const {
  const Eigen::Vector3d normal = PseudoNormal(closest.face, closest.feature);
  const Eigen::Vector3d offset = query - closest.point;
  const double sign = offset.dot(normal) < 0 ? -1.0 : 1.0;
  if (gradient != nullptr) {
    // Below ~1e-12 m the direction of the offset is rounding noise.
    *gradient = closest.distance > 1e-12
                    ? Eigen::Vector3d(sign * offset / closest.distance)
                    : normal;
  }
  return sign * closest.distance;
}

double MeshDistanceField::SignedDistance(const Eigen::Vector3d& query,
                                         Eigen::Vector3d* gradient) const {
  CHECK(!faces_.empty()) << "SignedDistance on a mesh without faces";
  return SignedDistanceOf(query, ClosestPoint(query), gradient);
}

void MeshDistanceField::SignedDistances(
    const std::vector<Eigen::Vector3d>& queries,
    std::vector<double>* sdf,
    std::vector<Eigen::Vector3d>* gradients) const {
  CHECK(sdf != nullptr);
  const int64_t n = static_cast<int64_t>(queries.size());
  CHECK_LT(n, int64_t{1} << 32);
  sdf->resize(n);
  if (gradients != nullptr) gradients->resize(n);
  if (n == 0) return;
  CHECK(!faces_.empty()) << "SignedDistances on a mesh without faces";
  if (n < kMinBatchToSort) {
    ParallelFor(0, n, [&](int64_t i) {
      (*sdf)[i] = SignedDistance(
          queries[i], gradients != nullptr ? &(*gradients)[i] : nullptr);
    });
    return;
  }

  // Gathered into Morton order first (neighbouring queries share most of
  // their search), and before the query loop: the gathering loads are
  // independent (the memory system overlaps their cache misses), unlike loads
  // inside the query loop.
  const std::vector<uint32_t> order = MortonOrder(queries);
  std::vector<Eigen::Vector3d> sorted(n);
  ParallelFor(0, n, [&](int64_t j) { sorted[j] = queries[order[j]]; });
  std::vector<double> sorted_sdf(n);
  std::vector<Eigen::Vector3d> sorted_gradients(gradients != nullptr ? n : 0);

  // Chunks are handed out through an atomic counter, so a thread that gets
  // less CPU (a busy machine) does less of the work. The results do not depend
  // on the assignment: every chunk starts without a hint.
  const int64_t num_chunks = (n + kChunkSize - 1) / kChunkSize;
  const int64_t num_workers =
      std::max<int64_t>(1, std::min<int64_t>(NumThreads(), num_chunks));
  std::atomic<int64_t> next_chunk{0};
  ParallelFor(0, num_workers, [&](int64_t) {
    for (int64_t chunk = next_chunk++; chunk < num_chunks;
         chunk = next_chunk++) {
      int hint = -1;
      const int64_t end = std::min(n, (chunk + 1) * kChunkSize);
      for (int64_t j = chunk * kChunkSize; j < end; j += 8) {
        const int count = static_cast<int>(std::min<int64_t>(8, end - j));
        Closest closest[8];
        ClosestPointsPacket(&sorted[j], count, &hint, closest);
        for (int k = 0; k < count; ++k) {
          sorted_sdf[j + k] = SignedDistanceOf(
              sorted[j + k],
              closest[k],
              gradients != nullptr ? &sorted_gradients[j + k] : nullptr);
        }
      }
    }
  });
  ParallelFor(0, n, [&](int64_t j) {
    const int64_t i = order[j];
    (*sdf)[i] = sorted_sdf[j];
    if (gradients != nullptr) (*gradients)[i] = sorted_gradients[j];
  });
}

double MeshDistanceField::WindingNumber(const Eigen::Vector3d& query) const {
  double solid_angle = 0;
  for (const Eigen::Vector3i& face : faces_) {
    solid_angle += TriangleSolidAngle(
        query, vertices_[face[0]], vertices_[face[1]], vertices_[face[2]]);
  }
  return solid_angle / (4.0 * kPi);
}

}  // namespace pina
