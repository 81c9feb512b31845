// MeshDistanceField: BVH construction and traversal, pseudo-normals, winding numbers.
#include "pina_ceres/geometry/mesh_distance.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include <Eigen/Geometry>
#include <glog/logging.h>

#include "pina_ceres/util/error.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

#ifdef PINA_MESH_DISTANCE_STATS
#define STAT(x) x
#else
#define STAT(x)
#endif

constexpr int kLeafSize = 4;
constexpr int kMaxDepth = 60;
constexpr double kPi = 3.14159265358979323846;

Eigen::Vector3d ClosestPointOnSegment(const Eigen::Vector3d& query,
                                      const Eigen::Vector3d& a,
                                      const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double length2 = ab.squaredNorm();
  if (length2 <= 0) return a;
  const double t = std::clamp((query - a).dot(ab) / length2, 0.0, 1.0);
  return a + t * ab;
}

}  // namespace

Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& query,
                                       const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b,
                                       const Eigen::Vector3d& c,
                                       TriangleFeature* feature) {
  TriangleFeature unused;
  if (feature == nullptr) feature = &unused;
  const Eigen::Vector3d ab = b - a;
  const Eigen::Vector3d ac = c - a;
  const Eigen::Vector3d ap = query - a;
  const double d1 = ab.dot(ap);
  const double d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) {
    *feature = TriangleFeature::kVertex0;
    return a;
  }
  const Eigen::Vector3d bp = query - b;
  const double d3 = ab.dot(bp);
  const double d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) {
    *feature = TriangleFeature::kVertex1;
    return b;
  }
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    *feature = TriangleFeature::kEdge01;
    return a + (d1 / (d1 - d3)) * ab;
  }
  const Eigen::Vector3d cp = query - c;
  const double d5 = ab.dot(cp);
  const double d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) {
    *feature = TriangleFeature::kVertex2;
    return c;
  }
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    *feature = TriangleFeature::kEdge20;
    return a + (d2 / (d2 - d6)) * ac;
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0) {
    *feature = TriangleFeature::kEdge12;
    return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
  }
  const double sum = va + vb + vc;
  if (!(sum > 0)) {
    // Degenerate (collinear or coincident corners): the closest point is on an edge.
    const Eigen::Vector3d candidates[3] = {ClosestPointOnSegment(query, a, b),
                                           ClosestPointOnSegment(query, b, c),
                                           ClosestPointOnSegment(query, c, a)};
    const TriangleFeature edges[3] = {
        TriangleFeature::kEdge01, TriangleFeature::kEdge12, TriangleFeature::kEdge20};
    int best = 0;
    for (int k = 1; k < 3; ++k) {
      if ((candidates[k] - query).squaredNorm() < (candidates[best] - query).squaredNorm()) {
        best = k;
      }
    }
    *feature = edges[best];
    return candidates[best];
  }
  *feature = TriangleFeature::kFace;
  const double inverse = 1.0 / sum;
  return a + ab * (vb * inverse) + ac * (vc * inverse);
}

MeshDistanceField::MeshDistanceField(const TriangleMesh& mesh)
    : vertices_(mesh.vertices), faces_(mesh.faces) {
  const int num_faces = mesh.num_faces();
  const int num_vertices = mesh.num_vertices();
  for (int f = 0; f < num_faces; ++f) {
    for (int k = 0; k < 3; ++k) {
      PINA_INPUT_CHECK(faces_[f][k] >= 0 && faces_[f][k] < num_vertices,
                       "mesh face ",
                       f,
                       " references vertex ",
                       faces_[f][k],
                       " of ",
                       num_vertices);
    }
  }

  // Face normals, angle-weighted vertex normals, and edge normals (sum of the normals of the
  // faces sharing the edge, found by sorting the edges by their vertex pair).
  face_normals_.resize(num_faces);
  vertex_normals_.assign(num_vertices, Eigen::Vector3d::Zero());
  std::vector<std::pair<uint64_t, int>> edges;  // (vertex pair key, 3 * face + edge).
  edges.reserve(3 * static_cast<size_t>(num_faces));
  for (int f = 0; f < num_faces; ++f) {
    face_normals_[f] = mesh.FaceNormal(f);
    for (int k = 0; k < 3; ++k) {
      const int v = faces_[f][k];
      const int next = faces_[f][(k + 1) % 3];
      const int previous = faces_[f][(k + 2) % 3];
      const Eigen::Vector3d u = vertices_[next] - vertices_[v];
      const Eigen::Vector3d w = vertices_[previous] - vertices_[v];
      const double angle = std::atan2(u.cross(w).norm(), u.dot(w));
      vertex_normals_[v] += angle * face_normals_[f];
      const uint64_t lo = static_cast<uint32_t>(std::min(v, next));
      const uint64_t hi = static_cast<uint32_t>(std::max(v, next));
      edges.emplace_back((lo << 32) | hi, 3 * f + k);
    }
  }
  for (Eigen::Vector3d& n : vertex_normals_) {
    const double norm = n.norm();
    if (norm > 0) n /= norm;
  }
  std::sort(edges.begin(), edges.end());
  edge_normals_.assign(3 * static_cast<size_t>(num_faces), Eigen::Vector3d::Zero());
  for (size_t i = 0; i < edges.size();) {
    size_t j = i;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    while (j < edges.size() && edges[j].first == edges[i].first) {
      sum += face_normals_[edges[j].second / 3];
      ++j;
    }
    const double norm = sum.norm();
    if (norm > 0) sum /= norm;
    for (size_t k = i; k < j; ++k) edge_normals_[edges[k].second] = sum;
    i = j;
  }

  // BVH.
  Eigen::Vector3d lo, hi;
  mesh.BoundingBox(&lo, &hi);
  center_ = 0.5 * (lo + hi);
  half_extent_ = 0.5 * (hi - lo).maxCoeff();
  std::vector<Eigen::Vector3d> centroids(num_faces);
  std::vector<int> order(num_faces);
  for (int f = 0; f < num_faces; ++f) {
    centroids[f] =
        (vertices_[faces_[f][0]] + vertices_[faces_[f][1]] + vertices_[faces_[f][2]]) / 3.0;
    order[f] = f;
  }
  nodes_.reserve(std::max(1, 2 * num_faces / kLeafSize + 1));
  nodes_.emplace_back();  // The root.
  if (num_faces <= kLeafSize) {
    // One leaf (or nothing) under the root; the other slot stays empty.
    BuildResult empty{0, -1, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
    SetChild(0, 1, empty);
    if (num_faces == 0) {
      SetChild(0, 0, empty);
    } else {
      SetChild(0, 0, Build(&order, centroids, 0, num_faces, 1));
    }
  } else {
    // Build() makes node 0 itself when the range needs an inner node; undo the placeholder.
    nodes_.clear();
    Build(&order, centroids, 0, num_faces, 0);
  }
  leaf_triangles_.resize(num_faces);
  leaf_bounds_.resize(num_faces);
  leaf_faces_ = order;
  for (int i = 0; i < num_faces; ++i) {
    const Eigen::Vector3i& face = faces_[order[i]];
    LeafTriangle& t = leaf_triangles_[i];
    t.a = vertices_[face[0]];
    t.b = vertices_[face[1]];
    t.c = vertices_[face[2]];
    const Eigen::Vector3d a = t.a - center_, b = t.b - center_, c = t.c - center_;
    const Eigen::Vector3d& normal = face_normals_[order[i]];
    // Centre of the bounding box: not the smallest sphere, but cheap and never wrong.
    const Eigen::Vector3d center = 0.5 * (a.cwiseMin(b).cwiseMin(c) + a.cwiseMax(b).cwiseMax(c));
    const double radius = std::max({(a - center).norm(), (b - center).norm(), (c - center).norm()});
    LeafBounds& bounds = leaf_bounds_[i];
    for (int k = 0; k < 3; ++k) {
      bounds.normal[k] = static_cast<float>(normal[k]);
      bounds.center[k] = static_cast<float>(center[k]);
    }
    bounds.plane_offset = static_cast<float>(normal.dot(a));
    bounds.radius = static_cast<float>(radius);
  }
}

void MeshDistanceField::SetChild(int node, int slot, const BuildResult& result) {
  Node& n = nodes_[node];
  n.child[slot] = result.child;
  n.count[slot] = result.count;
  for (int axis = 0; axis < 3; ++axis) {
    if (result.count < 0) {
      n.lo[axis][slot] = std::numeric_limits<float>::infinity();
      n.hi[axis][slot] = -std::numeric_limits<float>::infinity();
    } else {
      // Rounded outwards; the traversal adds a margin for the query's rounding.
      n.lo[axis][slot] = std::nextafter(static_cast<float>(result.lo[axis] - center_[axis]),
                                        -std::numeric_limits<float>::infinity());
      n.hi[axis][slot] = std::nextafter(static_cast<float>(result.hi[axis] - center_[axis]),
                                        std::numeric_limits<float>::infinity());
    }
  }
}

MeshDistanceField::BuildResult MeshDistanceField::Build(
    std::vector<int>* order,
    const std::vector<Eigen::Vector3d>& centroids,
    int begin,
    int end,
    int depth) {
  BuildResult result;
  result.lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  result.hi = -result.lo;
  Eigen::Vector3d centroid_lo = result.lo, centroid_hi = result.hi;
  for (int i = begin; i < end; ++i) {
    const int f = (*order)[i];
    for (int k = 0; k < 3; ++k) {
      result.lo = result.lo.cwiseMin(vertices_[faces_[f][k]]);
      result.hi = result.hi.cwiseMax(vertices_[faces_[f][k]]);
    }
    centroid_lo = centroid_lo.cwiseMin(centroids[f]);
    centroid_hi = centroid_hi.cwiseMax(centroids[f]);
  }
  if (end - begin <= kLeafSize || depth >= kMaxDepth) {
    CHECK_LE(end - begin, kLeafSize * 64) << "BVH too deep";
    result.child = begin;
    result.count = end - begin;
    max_depth_ = std::max(max_depth_, depth);
    return result;
  }
  int axis = 0;
  (centroid_hi - centroid_lo).maxCoeff(&axis);
  const int middle = begin + (end - begin) / 2;
  std::nth_element(order->begin() + begin,
                   order->begin() + middle,
                   order->begin() + end,
                   [&](int f, int g) { return centroids[f][axis] < centroids[g][axis]; });
  const int node = static_cast<int>(nodes_.size());
  nodes_.emplace_back();
  const BuildResult left = Build(order, centroids, begin, middle, depth + 1);
  const BuildResult right = Build(order, centroids, middle, end, depth + 1);
  SetChild(node, 0, left);
  SetChild(node, 1, right);
  result.child = node;
  result.count = 0;
  return result;
}

MeshDistanceField::Closest MeshDistanceField::ClosestPoint(const Eigen::Vector3d& query) const {
  Closest closest;
  if (faces_.empty()) return closest;
  const Eigen::Vector3d relative = query - center_;
  const float qx = static_cast<float>(relative.x());
  const float qy = static_cast<float>(relative.y());
  const float qz = static_cast<float>(relative.z());
  // The float box distances may be off by the rounding of the query and the boxes (relative
  // 2^-24 of the coordinates) and of the arithmetic: prune only boxes farther than the best
  // distance plus that margin, so the result equals the exact minimum.
  const double margin = 2e-6 * (relative.cwiseAbs().maxCoeff() + half_extent_);
  double best2 = std::numeric_limits<double>::infinity();
  float bound = std::numeric_limits<float>::infinity();
  int best_leaf = -1;

  struct Entry {
    int32_t node;
    float distance2;
  };
  Entry stack[2 * kMaxDepth + 8];
  int top = 0;
  stack[top++] = {0, 0.0f};

  // Rejection threshold: the best distance plus the float margin.
  float threshold = std::numeric_limits<float>::infinity();
  auto visit_leaf = [&](int first, int count) {
    for (int i = first; i < first + count; ++i) {
      STAT(g_leaf_triangles++);
      const LeafBounds& bounds = leaf_bounds_[i];
      // The distance to the triangle is at least the distance to its plane ...
      const float plane = bounds.normal[0] * qx + bounds.normal[1] * qy +
                          bounds.normal[2] * qz - bounds.plane_offset;
      if (std::abs(plane) > threshold) continue;
      // ... and at least the distance to its bounding sphere.
      const float cx = qx - bounds.center[0], cy = qy - bounds.center[1],
                  cz = qz - bounds.center[2];
      const float reach = bounds.radius + threshold;
      if (cx * cx + cy * cy + cz * cz > reach * reach) continue;
      STAT(g_exact++);
      const LeafTriangle& t = leaf_triangles_[i];
      TriangleFeature feature;
      const Eigen::Vector3d point = ClosestPointOnTriangle(query, t.a, t.b, t.c, &feature);
      const double distance2 = (point - query).squaredNorm();
      if (distance2 < best2) {
        best2 = distance2;
        best_leaf = i;
        closest.point = point;
        closest.feature = feature;
        const double padded = (std::sqrt(distance2) + margin) * (1 + 1e-6);
        threshold = static_cast<float>(padded);
        bound = static_cast<float>(padded * padded);
      }
    }
  };

  while (top > 0) {
    const Entry entry = stack[--top];
    if (entry.distance2 > bound) continue;
    const Node& node = nodes_[entry.node];
    STAT(g_nodes++);
    float distance2[2];
    for (int c = 0; c < 2; ++c) {
      const float dx = std::max(std::max(node.lo[0][c] - qx, qx - node.hi[0][c]), 0.0f);
      const float dy = std::max(std::max(node.lo[1][c] - qy, qy - node.hi[1][c]), 0.0f);
      const float dz = std::max(std::max(node.lo[2][c] - qz, qz - node.hi[2][c]), 0.0f);
      distance2[c] = dx * dx + dy * dy + dz * dz;
    }
    const int near = distance2[1] < distance2[0] ? 1 : 0;
    const int far = 1 - near;
    if (node.count[near] > 0 && distance2[near] <= bound) {
      visit_leaf(node.child[near], node.count[near]);
    }
    if (distance2[far] <= bound) {
      if (node.count[far] > 0) {
        visit_leaf(node.child[far], node.count[far]);
      } else if (node.count[far] == 0) {
        stack[top++] = {node.child[far], distance2[far]};
      }
    }
    if (node.count[near] == 0 && distance2[near] <= bound) {
      stack[top++] = {node.child[near], distance2[near]};
    }
  }
  if (best_leaf >= 0) {
    closest.face = leaf_faces_[best_leaf];
    closest.distance = std::sqrt(best2);
  }
  return closest;
}

MeshDistanceField::Closest MeshDistanceField::ClosestPointBruteForce(
    const Eigen::Vector3d& query) const {
  Closest closest;
  double best2 = std::numeric_limits<double>::infinity();
  for (int f = 0; f < num_faces(); ++f) {
    TriangleFeature feature;
    const Eigen::Vector3d point = ClosestPointOnTriangle(query,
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

Eigen::Vector3d MeshDistanceField::PseudoNormal(int face, TriangleFeature feature) const {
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

double MeshDistanceField::SignedDistance(const Eigen::Vector3d& query,
                                         Eigen::Vector3d* gradient) const {
  CHECK(!faces_.empty()) << "SignedDistance on a mesh without faces";
  const Closest closest = ClosestPoint(query);
  const Eigen::Vector3d normal = PseudoNormal(closest.face, closest.feature);
  const Eigen::Vector3d offset = query - closest.point;
  const double sign = offset.dot(normal) < 0 ? -1.0 : 1.0;
  if (gradient != nullptr) {
    // Below ~1e-12 m the direction of the offset is rounding noise.
    *gradient = closest.distance > 1e-12 ? Eigen::Vector3d(sign * offset / closest.distance)
                                         : normal;
  }
  return sign * closest.distance;
}

void MeshDistanceField::SignedDistances(const std::vector<Eigen::Vector3d>& queries,
                                        std::vector<double>* sdf,
                                        std::vector<Eigen::Vector3d>* gradients) const {
  CHECK(sdf != nullptr);
  sdf->resize(queries.size());
  if (gradients != nullptr) gradients->resize(queries.size());
  ParallelFor(0, static_cast<int64_t>(queries.size()), [&](int64_t i) {
    (*sdf)[i] = SignedDistance(queries[i], gradients != nullptr ? &(*gradients)[i] : nullptr);
  });
}

double MeshDistanceField::WindingNumber(const Eigen::Vector3d& query) const {
  // Solid angle of each triangle seen from the query (Van Oosterom and Strackee 1983).
  double solid_angle = 0;
  for (const Eigen::Vector3i& face : faces_) {
    const Eigen::Vector3d a = vertices_[face[0]] - query;
    const Eigen::Vector3d b = vertices_[face[1]] - query;
    const Eigen::Vector3d c = vertices_[face[2]] - query;
    const double la = a.norm(), lb = b.norm(), lc = c.norm();
    const double numerator = a.dot(b.cross(c));
    const double denominator = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
    solid_angle += 2.0 * std::atan2(numerator, denominator);
  }
  return solid_angle / (4.0 * kPi);
}

}  // namespace pina
