// MeshDistanceField's construction: the pseudo-normals (face, edge and
// angle-weighted vertex normals) and the BVH (the binary median-split build
// tree, collapsed into 4-wide nodes whose leaves are groups of up to 8
// triangles in single precision). The queries are in mesh_distance_query.cc.
#include "pina_ceres/geometry/mesh_distance.h"

#include <glog/logging.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "pina_ceres/util/error.h"

namespace pina {
namespace {

// sin^2 of the largest corner angle below which a triangle counts as a needle:
// its float interior test is ill conditioned, so it only gets the plane
// distance as lower bound.
constexpr double kNeedleSin2 = 0.05;

}  // namespace

// A node of the binary build tree; a leaf (children -1) holds the faces
// order[begin, end).
struct MeshDistanceField::BuildNode {
  Eigen::Vector3d lo, hi;
  int children[2] = {-1, -1};
  int begin = 0, end = 0;

  bool leaf() const { return children[0] < 0; }
  double area() const {
    const Eigen::Vector3d d = hi - lo;
    return d.x() * d.y() + d.y() * d.z() + d.z() * d.x();
  }
};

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

  // Face normals, angle-weighted vertex normals, and edge normals (sum of the
  // normals of the faces sharing the edge, found by sorting the edges by their
  // vertex pair).
  face_normals_.resize(num_faces);
  vertex_normals_.assign(num_vertices, Eigen::Vector3d::Zero());
  // (vertex pair key, 3 * face + edge).
  std::vector<std::pair<uint64_t, int>> edges;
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
  edge_normals_.assign(3 * static_cast<size_t>(num_faces),
                       Eigen::Vector3d::Zero());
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

  // BVH over groups of triangles.
  Eigen::Vector3d lo, hi;
  mesh.BoundingBox(&lo, &hi);
  center_ = 0.5 * (lo + hi);
  half_extent_ = 0.5 * (hi - lo).maxCoeff();
  std::vector<Eigen::Vector3d> centroids(num_faces);
  std::vector<int> order(num_faces);
  for (int f = 0; f < num_faces; ++f) {
    centroids[f] = (vertices_[faces_[f][0]] + vertices_[faces_[f][1]] +
                    vertices_[faces_[f][2]]) /
                   3.0;
    order[f] = f;
  }
  const int num_groups = (num_faces + kGroupSize - 1) / kGroupSize;
  groups_.reserve(num_groups);
  group_sizes_.reserve(num_groups);
  group_accurate_lanes_.reserve(num_groups);
  leaf_triangles_.reserve(static_cast<size_t>(num_groups) * kGroupSize);
  leaf_faces_.reserve(static_cast<size_t>(num_groups) * kGroupSize);
  std::vector<BuildNode> tree;
  tree.reserve(2 * static_cast<size_t>(num_groups) + 1);
  if (num_faces > 0) BuildTree(centroids, 0, num_faces, 0, &order, &tree);
  if (num_faces > kGroupSize) {
    Collapse(tree, 0, order);  // Node 0, the root.
  } else {
    // The root holds the only group (or nothing).
    Node& root = nodes_.emplace_back();
    for (int slot = 0; slot < kNodeWidth; ++slot) {
      for (int axis = 0; axis < 3; ++axis) {
        root.lo[axis][slot] = std::numeric_limits<float>::infinity();
        root.hi[axis][slot] = -std::numeric_limits<float>::infinity();
      }
      root.child[slot] = 0;
      root.count[slot] = -1;
    }
    if (num_faces > 0) {
      nodes_[0].child[0] = MakeGroup(order, 0, num_faces);
      nodes_[0].count[0] = num_faces;
      for (int axis = 0; axis < 3; ++axis) {
        nodes_[0].lo[axis][0] =
            std::nextafter(static_cast<float>(tree[0].lo[axis] - center_[axis]),
                           -std::numeric_limits<float>::infinity());
        nodes_[0].hi[axis][0] =
            std::nextafter(static_cast<float>(tree[0].hi[axis] - center_[axis]),
                           std::numeric_limits<float>::infinity());
      }
    }
  }
}

int MeshDistanceField::BuildTree(const std::vector<Eigen::Vector3d>& centroids,
                                 int begin,
                                 int end,
                                 int depth,
                                 std::vector<int>* order,
                                 std::vector<BuildNode>* tree) const {
  CHECK_LE(depth, kMaxDepth) << "BVH too deep";
  const int index = static_cast<int>(tree->size());
  tree->emplace_back();
  BuildNode node;
  node.begin = begin;
  node.end = end;
  node.lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  node.hi = -node.lo;
  Eigen::Vector3d centroid_lo = node.lo, centroid_hi = node.hi;
  for (int i = begin; i < end; ++i) {
    const int f = (*order)[i];
    for (int k = 0; k < 3; ++k) {
      node.lo = node.lo.cwiseMin(vertices_[faces_[f][k]]);
      node.hi = node.hi.cwiseMax(vertices_[faces_[f][k]]);
    }
    centroid_lo = centroid_lo.cwiseMin(centroids[f]);
    centroid_hi = centroid_hi.cwiseMax(centroids[f]);
  }
  if (end - begin > kGroupSize) {
    int axis = 0;
    (centroid_hi - centroid_lo).maxCoeff(&axis);
    // The left half gets a whole number of full groups, so that all groups but
    // one per subtree are full.
    const int num_groups = (end - begin + kGroupSize - 1) / kGroupSize;
    const int middle = begin + kGroupSize * ((num_groups + 1) / 2);
    std::nth_element(
        order->begin() + begin,
        order->begin() + middle,
        order->begin() + end,
        [&](int f, int g) { return centroids[f][axis] < centroids[g][axis]; });
    node.children[0] =
        BuildTree(centroids, begin, middle, depth + 1, order, tree);
    node.children[1] =
        BuildTree(centroids, middle, end, depth + 1, order, tree);
  }
  (*tree)[index] = node;
  return index;
}

int MeshDistanceField::Collapse(const std::vector<BuildNode>& tree,
                                int index,
                                const std::vector<int>& order) {
  // Open the inner child of largest surface area until there are four children
  // (or only leaves).
  int children[kNodeWidth] = {tree[index].children[0], tree[index].children[1]};
  int num_children = 2;
  while (num_children < kNodeWidth) {
    int widest = -1;
    for (int k = 0; k < num_children; ++k) {
      if (tree[children[k]].leaf()) continue;
      if (widest < 0 ||
          tree[children[k]].area() > tree[children[widest]].area())
        widest = k;
    }
    if (widest < 0) break;
    const int opened = children[widest];
    children[widest] = tree[opened].children[0];
    children[num_children++] = tree[opened].children[1];
  }
  const int node = static_cast<int>(nodes_.size());
  nodes_.emplace_back();
  for (int slot = 0; slot < kNodeWidth; ++slot) {
    int32_t child = 0, count = -1;
    float box_lo[3], box_hi[3];
    for (int axis = 0; axis < 3; ++axis) {
      box_lo[axis] = std::numeric_limits<float>::infinity();
      box_hi[axis] = -std::numeric_limits<float>::infinity();
    }
    if (slot < num_children) {
      const BuildNode& b = tree[children[slot]];
      if (b.leaf()) {
        child = MakeGroup(order, b.begin, b.end);
        count = b.end - b.begin;
      } else {
        child = Collapse(tree, children[slot], order);
        count = 0;
      }
      for (int axis = 0; axis < 3; ++axis) {
        // Rounded outwards; the traversal's margin covers the query's rounding.
        box_lo[axis] =
            std::nextafter(static_cast<float>(b.lo[axis] - center_[axis]),
                           -std::numeric_limits<float>::infinity());
        box_hi[axis] =
            std::nextafter(static_cast<float>(b.hi[axis] - center_[axis]),
                           std::numeric_limits<float>::infinity());
      }
    }
    Node& n = nodes_[node];
    n.child[slot] = child;
    n.count[slot] = count;
    for (int axis = 0; axis < 3; ++axis) {
      n.lo[axis][slot] = box_lo[axis];
      n.hi[axis][slot] = box_hi[axis];
    }
  }
  return node;
}

int MeshDistanceField::MakeGroup(const std::vector<int>& order,
                                 int begin,
                                 int end) {
  CHECK_LE(end - begin, kGroupSize);
  const int group = static_cast<int>(groups_.size());
  TriangleGroup& g = groups_.emplace_back();
  group_sizes_.push_back(end - begin);
  int accurate_lanes = 0;
  leaf_triangles_.resize(leaf_triangles_.size() + kGroupSize,
                         LeafTriangle{Eigen::Vector3d::Zero(),
                                      Eigen::Vector3d::Zero(),
                                      Eigen::Vector3d::Zero()});
  leaf_faces_.resize(leaf_faces_.size() + kGroupSize, -1);
  for (auto& field : g.value)
    std::fill(std::begin(field), std::end(field), 0.0f);
  for (int lane = 0; lane < end - begin; ++lane) {
    const int f = order[begin + lane];
    const size_t leaf = static_cast<size_t>(group) * kGroupSize + lane;
    leaf_faces_[leaf] = f;
    LeafTriangle& t = leaf_triangles_[leaf];
    t.a = vertices_[faces_[f][0]];
    t.b = vertices_[faces_[f][1]];
    t.c = vertices_[faces_[f][2]];
    // Corner `a` opposite the longest edge has the largest angle.
    const Eigen::Vector3d p[3] = {t.a - center_, t.b - center_, t.c - center_};
    int first = 0;
    double longest = -1;
    for (int k = 0; k < 3; ++k) {
      const double length2 = (p[(k + 2) % 3] - p[(k + 1) % 3]).squaredNorm();
      if (length2 > longest) {
        longest = length2;
        first = k;
      }
    }
    const Eigen::Vector3d a = p[first];
    const Eigen::Vector3d u = p[(first + 1) % 3] - a;
    const Eigen::Vector3d v = p[(first + 2) % 3] - a;
    const Eigen::Vector3d cross = u.cross(v);
    const double uu = u.squaredNorm(), uv = u.dot(v), vv = v.squaredNorm();
    // det = uu vv - uv^2, without the cancellation.
    const double det = cross.squaredNorm();
    const double cross_norm = std::sqrt(det);
    // The normal's direction error is ~ 1e-16 / sin(angle at a); below sin =
    // 1e-6 (nearly collinear corners, where the cross product is mostly
    // rounding) the triangle may not lie in the computed plane, so the plane
    // distance would not be a lower bound: such triangles get the bound 0 (a
    // zero normal) and are always tested exactly.
    const bool reliable_normal =
        std::isfinite(cross_norm) && cross_norm > 1e-6 * std::sqrt(uu * vv);
    const Eigen::Vector3d normal = reliable_normal
                                       ? Eigen::Vector3d(cross / cross_norm)
                                       : Eigen::Vector3d::Zero();
    // Coefficients that do not fit a float become 0, which is always safe: a
    // zero interior coefficient means "inside" (plane distance, a lower bound),
    // a zero inverse length means the edge's start point (a point on the
    // triangle).
    auto to_float = [](double x) {
      const float f = static_cast<float>(x);
      return std::isfinite(f) ? f : 0.0f;
    };
    float interior[3] = {0, 0, 0};
    if (reliable_normal && det >= kNeedleSin2 * uu * vv) {
      interior[0] = to_float(uu / det);
      interior[1] = to_float(uv / det);
      interior[2] = to_float(vv / det);
      if (interior[0] == 0 || interior[2] == 0)
        interior[0] = interior[1] = interior[2] = 0;
    }
    if (interior[0] != 0 && reliable_normal) accurate_lanes |= 1 << lane;
    const double ww = (v - u).squaredNorm();
    using F = TriangleGroup;
    const float values[F::kNumFields] = {static_cast<float>(a.x()),
                                         static_cast<float>(a.y()),
                                         static_cast<float>(a.z()),
                                         static_cast<float>(u.x()),
                                         static_cast<float>(u.y()),
                                         static_cast<float>(u.z()),
                                         static_cast<float>(v.x()),
                                         static_cast<float>(v.y()),
                                         static_cast<float>(v.z()),
                                         static_cast<float>(normal.x()),
                                         static_cast<float>(normal.y()),
                                         static_cast<float>(normal.z()),
                                         interior[0],
                                         interior[1],
                                         interior[2],
                                         uu > 0 ? to_float(1.0 / uu) : 0.0f,
                                         vv > 0 ? to_float(1.0 / vv) : 0.0f,
                                         static_cast<float>(uu - uv),
                                         ww > 0 ? to_float(1.0 / ww) : 0.0f};
    for (int field = 0; field < F::kNumFields; ++field)
      g.value[field][lane] = values[field];
  }
  group_accurate_lanes_.push_back(accurate_lanes);
  return group;
}

}  // namespace pina
