// Closest points and signed distances to a triangle mesh: a bounding volume
// hierarchy over the triangles for fast queries (the proxy-body SDF of the
// training loss) and angle-weighted pseudo-normals for the sign.
#ifndef PINA_CERES_GEOMETRY_MESH_DISTANCE_H_
#define PINA_CERES_GEOMETRY_MESH_DISTANCE_H_

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <vector>

#include "pina_ceres/geometry/triangle.h"  // TriangleFeature, ClosestPointOnTriangle.
#include "pina_ceres/geometry/triangle_mesh.h"

namespace pina {

// Distance queries against a fixed triangle mesh. Construction builds a BVH
// (object median splits on the longest centroid axis, collapsed into 4-wide
// nodes that store their children's boxes) whose leaves are groups of up to 8
// triangles stored side by side in single precision, and the pseudo-normals;
// O(F log F).
//
// A query descends the tree nearest child first, pruning with squared
// single-precision box distances; a leaf computes float distances to its 8
// triangles at once (SIMD). The search keeps the triangles whose float
// distance is within a rounding margin of the best one, and only those get the
// exact double-precision ClosestPointOnTriangle at the end. The margin covers
// the float rounding, so the result is the exact minimum over all triangles,
// equal to ClosestPointBruteForce's distance; ties between triangles at exactly
// the same distance go to the first in leaf order, so every query path
// (single, batched) returns the same triangle and bit-identical results.
//
// The sign of SignedDistance uses angle-weighted pseudo-normals (Baerentzen and
// Aanaes, IEEE TVCG 2005): the normal of the face, edge (sum of the two face
// normals) or vertex (sum of incident face normals weighted by the corner
// angles) on which the closest point lies. The sign is exact for closed,
// consistently oriented (counter-clockwise from outside) manifold meshes; for
// open or non-manifold meshes it is a best effort (edge normals then sum all
// incident faces). WindingNumber is the robust but slow inside test for such
// meshes.
//
// The queries are thread safe (the object is immutable after construction).
class MeshDistanceField {
 public:
  explicit MeshDistanceField(const TriangleMesh& mesh);
  // The field of `topology`'s mesh with its vertices moved to `vertices` (a
  // posed body from the rest body's field): keeps the tree's grouping of the
  // faces and the edge pairing, and only recomputes the normals, the leaf
  // triangles and the boxes (bottom up); O(F), several times faster than a
  // build. The queries are as exact as a built field's (the tree only
  // prunes); a tree grouped for another shape prunes a little less. With
  // `topology`'s own vertices the result equals `topology` bit for bit.
  // Reports an input error unless `vertices` has the mesh's vertex count.
  MeshDistanceField(const MeshDistanceField& topology,
                    const std::vector<Eigen::Vector3d>& vertices);

  struct Closest {
    Eigen::Vector3d point = Eigen::Vector3d::Zero();
    int face = -1;  // Index into mesh.faces; -1 only for a mesh without faces.
    double distance = std::numeric_limits<double>::infinity();
    TriangleFeature feature = TriangleFeature::kFace;
  };

  Closest ClosestPoint(const Eigen::Vector3d& query) const;
  // The same result by testing every triangle (for tests and checks).
  Closest ClosestPointBruteForce(const Eigen::Vector3d& query) const;

  // Signed distance, negative inside. `gradient` (optional) gets its gradient,
  // the unit vector from the closest point to the query times the sign (the
  // pseudo-normal when the query lies on the surface).
  double SignedDistance(const Eigen::Vector3d& query,
                        Eigen::Vector3d* gradient = nullptr) const;
  // SignedDistance for many queries, bit-identical to calling it per query
  // but several times faster for large batches: the queries are sorted in
  // Morton (Z-curve) order and run in packets of 8 neighbours that traverse the
  // tree together (box tests vectorised over the queries), each packet starting
  // from the leaf that held its predecessor's closest triangle (a tight initial
  // bound that prunes most of the tree). Runs on NumThreads() threads.
  // `gradients` may be null.
  void SignedDistances(const std::vector<Eigen::Vector3d>& queries,
                       std::vector<double>* sdf,
                       std::vector<Eigen::Vector3d>* gradients = nullptr) const;

  // Generalized winding number (Jacobson et al. 2013), by summing the solid
  // angles of all triangles: ~1 inside and ~0 outside a closed mesh, and
  // meaningful for meshes with holes. O(F) per query.
  double WindingNumber(const Eigen::Vector3d& query) const;

  // The pseudo-normal used for the sign at a closest point on `face` /
  // `feature`.
  Eigen::Vector3d PseudoNormal(int face, TriangleFeature feature) const;

  int num_faces() const { return static_cast<int>(faces_.size()); }
  int num_nodes() const { return static_cast<int>(nodes_.size()); }

 private:
  static constexpr int kGroupSize = 8;
  static constexpr int kNodeWidth = 4;
  // Deepest build tree (BuildTree checks it); sizes the traversal's stacks.
  static constexpr int kMaxDepth = 60;

  // Four child boxes per node (single precision, relative to center_, structure
  // of arrays: one SSE register per bound) in two cache lines.
  struct alignas(64) Node {
    float lo[3][kNodeWidth];  // [axis][child]
    float hi[3][kNodeWidth];
    // count > 0: leaf group `child` of `count` triangles; count == 0: inner
    // node `child`; count < 0: empty slot.
    int32_t child[kNodeWidth];
    int32_t count[kNodeWidth];
  };
  // Up to kGroupSize triangles, one per lane, in single precision relative to
  // center_, structure of arrays (one AVX register per field). The corners are
  // renamed so that `a` has the largest angle: the interior test is then well
  // conditioned unless the triangle is a needle (see GroupDistances2 in
  // mesh_distance_query.cc).
  struct alignas(64) TriangleGroup {
    // clang-format off
    enum Field {
      kAx, kAy, kAz,  // Corner a.
      kUx, kUy, kUz,  // u = b - a.
      kVx, kVy, kVz,  // v = c - a.
      kNx, kNy, kNz,  // Unit normal (0 when not reliable, see MakeGroup).
      kInteriorUU,    // (u.u, u.v, v.v) / det, det = (u.u)(v.v) - (u.v)^2;
      kInteriorUV,    // 0 for needles.
      kInteriorVV,
      kInverseUU,     // 1 / u.u (0 for zero length).
      kInverseVV,     // 1 / v.v.
      kUUMinusUV,     // u.u - u.v.
      kInverseWW,     // 1 / w.w, w = c - b.
      kNumFields
    };
    // clang-format on
    float value[kNumFields][kGroupSize];
  };
  // In face order (TriangleFeature names refer to it).
  struct LeafTriangle {
    Eigen::Vector3d a, b, c;
  };
  // Binary median-split tree, collapsed into the 4-wide nodes_ (defined in
  // mesh_distance.cc).
  struct BuildNode;
  // The state of one query: its float bound and candidate triangles (defined
  // in mesh_distance_query.cc).
  struct Search;

  // Median split on the longest centroid axis of faces order[begin, end);
  // returns the index of the new node in `tree`.
  int BuildTree(const std::vector<Eigen::Vector3d>& centroids,
                int begin,
                int end,
                int depth,
                std::vector<int>* order,
                std::vector<BuildNode>* tree) const;
  // Makes the 4-wide node for inner node `index` of `tree` (and its subtree);
  // returns its index in nodes_.
  int Collapse(const std::vector<BuildNode>& tree,
               int index,
               const std::vector<int>& order);
  int MakeGroup(const std::vector<int>& order, int begin, int end);
  // Fills groups_[group], its accurate lanes and its leaf triangles from the
  // faces in leaf_faces_ and the current vertices_ and center_.
  void FillGroup(int group);
  // Face normals, angle-weighted vertex normals and edge normals of vertices_
  // (edges paired by edge_runs_).
  void ComputePseudoNormals();
  // Recomputes the boxes of node `node` and its subtree from vertices_;
  // returns the union of its children's boxes.
  void RefitBoxes(int node, Eigen::Vector3d* lo, Eigen::Vector3d* hi);
  // Sets center_ and half_extent_ from vertices_'s bounding box.
  void SetFrame();
  // Stores the double box [lo, hi] in `slot` of `node`, in single precision
  // relative to center_, rounded outwards.
  void SetSlotBox(const Eigen::Vector3d& lo,
                  const Eigen::Vector3d& hi,
                  int slot,
                  Node* node) const;
  // ClosestPoint, starting with the triangles of group `*hint` when it is
  // >= 0; sets `*hint` to the group holding the result.
  Closest ClosestPointWithHint(const Eigen::Vector3d& query, int* hint) const;
  // The same for `count` <= 8 nearby queries at once: one traversal of the tree
  // with the box tests vectorised over the queries (each query still prunes
  // with its own bound, so the results equal ClosestPointWithHint's). `*hint`
  // as above, for the last query.
  void ClosestPointsPacket(const Eigen::Vector3d* queries,
                           int count,
                           int* hint,
                           Closest* closest) const;
  void StartSearch(const Eigen::Vector3d& query, Search* search) const;
  void VisitGroup(int group, Search* search) const;
  // The exact closest triangle among the search's candidates; `*group` gets its
  // group.
  Closest FinishSearch(Search* search, int* group) const;
  double SignedDistanceOf(const Eigen::Vector3d& query,
                          const Closest& closest,
                          Eigen::Vector3d* gradient) const;

  std::vector<Eigen::Vector3d> vertices_;
  std::vector<Eigen::Vector3i> faces_;
  std::vector<Eigen::Vector3d> face_normals_;
  std::vector<Eigen::Vector3d> edge_normals_;  // 3 per face: edges 01, 12, 20.
  std::vector<Eigen::Vector3d> vertex_normals_;  // Angle weighted.
  // The edges (3 * face + edge) sorted by their vertex pair, and where each
  // pair's run starts (plus a final end): the faces that share an edge.
  std::vector<int> edges_by_pair_;
  std::vector<int> edge_runs_;
  std::vector<Node> nodes_;
  std::vector<TriangleGroup> groups_;
  std::vector<int> group_sizes_;
  // Bit l set when lane l's float distance is accurate to the margin both ways
  // (not a needle or degenerate triangle, whose float value is only a lower
  // bound).
  std::vector<int> group_accurate_lanes_;
  // kGroupSize slots per group (leaf index = kGroupSize * group + lane); unused
  // slots hold face -1.
  std::vector<LeafTriangle> leaf_triangles_;
  std::vector<int> leaf_faces_;
  Eigen::Vector3d center_ = Eigen::Vector3d::Zero();
  double half_extent_ = 0;
};

}  // namespace pina

#endif  // PINA_CERES_GEOMETRY_MESH_DISTANCE_H_
