// MeshDistanceField's construction: the pseudo-normals (face, edge and
// angle-weighted vertex normals) and the BVH (the binary median-split build
// tree, collapsed into 4-wide nodes whose leaves are groups of up to 8
// triangles in single precision), and its refit to moved vertices. The queries
// are in mesh_distance_query.cc.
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

  // Edge pairing: the edges sorted by their vertex pair.
  std::vector<std::pair<uint64_t, int>> edges;  // (pair key, 3 * face + edge).
  edges.reserve(3 * faces_.size());
  for (int f = 0; f < num_faces; ++f) {
    for (int k = 0; k < 3; ++k) {
      const int v = faces_[f][k];
      const int next = faces_[f][(k + 1) % 3];
      const uint64_t lo = static_cast<uint32_t>(std::min(v, next));
      const uint64_t hi = static_cast<uint32_t>(std::max(v, next));
      edges.emplace_back((lo << 32) | hi, 3 * f + k);
    }
  }
  std::sort(edges.begin(), edges.end());
  edges_by_pair_.resize(edges.size());
  for (size_t i = 0; i < edges.size(); ++i) {
    edges_by_pair_[i] = edges[i].second;
    if (i == 0 || edges[i].first != edges[i - 1].first) {
      edge_runs_.push_back(static_cast<int>(i));
    }
  }
  edge_runs_.push_back(static_cast<int>(edges.size()));
  ComputePseudoNormals();

  // BVH over groups of triangles.
  SetFrame();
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
      SetSlotBox(tree[0].lo, tree[0].hi, 0, &nodes_[0]);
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
    Eigen::Vector3d box_lo =
        Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
    Eigen::Vector3d box_hi = -box_lo;
    if (slot < num_children) {
      const BuildNode& b = tree[children[slot]];
      if (b.leaf()) {
        child = MakeGroup(order, b.begin, b.end);
        count = b.end - b.begin;
      } else {
        child = Collapse(tree, children[slot], order);
        count = 0;
      }
      box_lo = b.lo;
      box_hi = b.hi;
    }
    Node& n = nodes_[node];
    n.child[slot] = child;
    n.count[slot] = count;
    if (count < 0) {
      for (int axis = 0; axis < 3; ++axis) {
        n.lo[axis][slot] = std::numeric_limits<float>::infinity();
        n.hi[axis][slot] = -std::numeric_limits<float>::infinity();
      }
    } else {
      SetSlotBox(box_lo, box_hi, slot, &n);
    }
  }
  return node;
}

MeshDistanceField::MeshDistanceField(
    const MeshDistanceField& topology,
    const std::vector<Eigen::Vector3d>& vertices)
    : vertices_(vertices),
      faces_(topology.faces_),
      edges_by_pair_(topology.edges_by_pair_),
      edge_runs_(topology.edge_runs_),
      nodes_(topology.nodes_),
      group_sizes_(topology.group_sizes_),
      leaf_faces_(topology.leaf_faces_) {
  PINA_INPUT_CHECK(vertices.size() == topology.vertices_.size(),
                   "a refitted mesh distance field expects ",
                   topology.vertices_.size(),
                   " vertices, got ",
                   vertices.size());
  ComputePseudoNormals();
  SetFrame();
  const int num_groups = static_cast<int>(group_sizes_.size());
  groups_.resize(num_groups);
  group_accurate_lanes_.resize(num_groups);
  leaf_triangles_.resize(static_cast<size_t>(num_groups) * kGroupSize);
  for (int group = 0; group < num_groups; ++group) FillGroup(group);
  if (!groups_.empty()) {
    Eigen::Vector3d lo, hi;
    RefitBoxes(0, &lo, &hi);
  }
}

void MeshDistanceField::SetFrame() {
  Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();
  if (!vertices_.empty()) lo = hi = vertices_[0];
  for (const Eigen::Vector3d& v : vertices_) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  center_ = 0.5 * (lo + hi);
  half_extent_ = 0.5 * (hi - lo).maxCoeff();
}

void MeshDistanceField::ComputePseudoNormals() {
  const int num_faces = static_cast<int>(faces_.size());
  face_normals_.resize(num_faces);
  vertex_normals_.assign(vertices_.size(), Eigen::Vector3d::Zero());
  for (int f = 0; f < num_faces; ++f) {
    const Eigen::Vector3d& a = vertices_[faces_[f][0]];
    const Eigen::Vector3d normal =
        (vertices_[faces_[f][1]] - a).cross(vertices_[faces_[f][2]] - a);
    const double norm = normal.norm();
    face_normals_[f] =
        norm > 0 ? Eigen::Vector3d(normal / norm) : Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) {
      const int v = faces_[f][k];
      const Eigen::Vector3d u =
          vertices_[faces_[f][(k + 1) % 3]] - vertices_[v];
      const Eigen::Vector3d w =
          vertices_[faces_[f][(k + 2) % 3]] - vertices_[v];
      const double angle = std::atan2(u.cross(w).norm(), u.dot(w));
      vertex_normals_[v] += angle * face_normals_[f];
    }
  }
  for (Eigen::Vector3d& n : vertex_normals_) {
    const double norm = n.norm();
    if (norm > 0) n /= norm;
  }
  // An edge's normal is the sum of the normals of the faces sharing it.
  edge_normals_.assign(3 * static_cast<size_t>(num_faces),
                       Eigen::Vector3d::Zero());
  for (size_t run = 0; run + 1 < edge_runs_.size(); ++run) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (int i = edge_runs_[run]; i < edge_runs_[run + 1]; ++i) {
      sum += face_normals_[edges_by_pair_[i] / 3];
    }
    const double norm = sum.norm();
    if (norm > 0) sum /= norm;
    for (int i = edge_runs_[run]; i < edge_runs_[run + 1]; ++i) {
      edge_normals_[edges_by_pair_[i]] = sum;
    }
  }
}

void MeshDistanceField::RefitBoxes(int node,
                                   Eigen::Vector3d* lo,
                                   Eigen::Vector3d* hi) {
  *lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  *hi = -*lo;
  for (int slot = 0; slot < kNodeWidth; ++slot) {
    const int32_t count = nodes_[node].count[slot];
    if (count < 0) continue;
    Eigen::Vector3d box_lo, box_hi;
    if (count == 0) {
      RefitBoxes(nodes_[node].child[slot], &box_lo, &box_hi);
    } else {
      box_lo =
          Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
      box_hi = -box_lo;
      const size_t first =
          static_cast<size_t>(nodes_[node].child[slot]) * kGroupSize;
      for (int lane = 0; lane < count; ++lane) {
        const Eigen::Vector3i& face = faces_[leaf_faces_[first + lane]];
        for (int k = 0; k < 3; ++k) {
          box_lo = box_lo.cwiseMin(vertices_[face[k]]);
          box_hi = box_hi.cwiseMax(vertices_[face[k]]);
        }
      }
    }
    SetSlotBox(box_lo, box_hi, slot, &nodes_[node]);
    *lo = lo->cwiseMin(box_lo);
    *hi = hi->cwiseMax(box_hi);
  }
}

void MeshDistanceField::SetSlotBox(const Eigen::Vector3d& lo,
                                   const Eigen::Vector3d& hi,
                                   int slot,
                                   Node* node) const {
  for (int axis = 0; axis < 3; ++axis) {
    // Rounded outwards; the traversal's margin covers the query's rounding.
    node->lo[axis][slot] =
        std::nextafter(static_cast<float>(lo[axis] - center_[axis]),
                       -std::numeric_limits<float>::infinity());
    node->hi[axis][slot] =
        std::nextafter(static_cast<float>(hi[axis] - center_[axis]),
                       std::numeric_limits<float>::infinity());
  }
}

int MeshDistanceField::MakeGroup(const std::vector<int>& order,
                                 int begin,
                                 int end) {
  CHECK_LE(end - begin, kGroupSize);
  const int group = static_cast<int>(groups_.size());
  groups_.emplace_back();
  group_sizes_.push_back(end - begin);
  group_accurate_lanes_.push_back(0);
  leaf_triangles_.resize(leaf_triangles_.size() + kGroupSize);
  leaf_faces_.resize(leaf_faces_.size() + kGroupSize, -1);
  for (int lane = 0; lane < end - begin; ++lane) {
    leaf_faces_[static_cast<size_t>(group) * kGroupSize + lane] =
        order[begin + lane];
  }
  FillGroup(group);
  return group;
}

void MeshDistanceField::FillGroup(int group) {
  TriangleGroup& g = groups_[group];
  int accurate_lanes = 0;
  for (auto& field : g.value)
    std::fill(std::begin(field), std::end(field), 0.0f);
  const size_t first = static_cast<size_t>(group) * kGroupSize;
  for (int lane = 0; lane < kGroupSize; ++lane) {
    leaf_triangles_[first + lane] = LeafTriangle{Eigen::Vector3d::Zero(),
                                                 Eigen::Vector3d::Zero(),
                                                 Eigen::Vector3d::Zero()};
  }
  for (int lane = 0; lane < group_sizes_[group]; ++lane) {
    const int f = leaf_faces_[first + lane];
    LeafTriangle& t = leaf_triangles_[first + lane];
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
  group_accurate_lanes_[group] = accurate_lanes;
}

}  // namespace pina
