// Closest points and signed distances to a triangle mesh: a bounding volume hierarchy over
// the triangles for fast queries (the proxy-body SDF of the training loss) and angle-weighted
// pseudo-normals for the sign.
#ifndef PINA_CERES_GEOMETRY_MESH_DISTANCE_H_
#define PINA_CERES_GEOMETRY_MESH_DISTANCE_H_

#include <cstdint>
#include <limits>
#include <vector>

#include <Eigen/Core>

#include "pina_ceres/geometry/triangle_mesh.h"

namespace pina {

// Which part of a triangle a closest point lies on (vertices and edges named by the
// triangle's corners 0, 1, 2 in face order).
enum class TriangleFeature : int8_t {
  kFace,
  kVertex0,
  kVertex1,
  kVertex2,
  kEdge01,
  kEdge12,
  kEdge20,
};

// Closest point to `query` on the triangle (a, b, c) (Ericson, Real-Time Collision
// Detection 5.1.5: Voronoi regions of the corners and edges, then the interior). Degenerate
// triangles (zero area) fall back to the closest point on their edges.
Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& query,
                                       const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b,
                                       const Eigen::Vector3d& c,
                                       TriangleFeature* feature = nullptr);

// Distance queries against a fixed triangle mesh. Construction builds a binary BVH (object
// median split on the longest centroid axis, leaves of <= 4 triangles, flat node array with
// both child boxes stored in the parent) and the pseudo-normals; O(F log F).
//
// The sign of SignedDistance uses angle-weighted pseudo-normals (Baerentzen and Aanaes, IEEE
// TVCG 2005): the normal of the face, edge (sum of the two face normals) or vertex (sum of
// incident face normals weighted by the corner angles) on which the closest point lies. The
// sign is exact for closed, consistently oriented (counter-clockwise from outside) manifold
// meshes; for open or non-manifold meshes it is a best effort (edge normals then sum all
// incident faces). WindingNumber is the robust but slow inside test for such meshes.
//
// The queries are thread safe (the object is immutable after construction).
class MeshDistanceField {
 public:
  explicit MeshDistanceField(const TriangleMesh& mesh);

  struct Closest {
    Eigen::Vector3d point = Eigen::Vector3d::Zero();
    int face = -1;  // Index into mesh.faces; -1 only for a mesh without faces.
    double distance = std::numeric_limits<double>::infinity();
    TriangleFeature feature = TriangleFeature::kFace;
  };

  Closest ClosestPoint(const Eigen::Vector3d& query) const;
  // The same result by testing every triangle (for tests and checks).
  Closest ClosestPointBruteForce(const Eigen::Vector3d& query) const;

  // Signed distance, negative inside. `gradient` (optional) gets its gradient, the unit
  // vector from the closest point to the query times the sign (the pseudo-normal when the
  // query lies on the surface).
  double SignedDistance(const Eigen::Vector3d& query, Eigen::Vector3d* gradient = nullptr) const;
  // Batched SignedDistance over ParallelFor. `gradients` may be null.
  void SignedDistances(const std::vector<Eigen::Vector3d>& queries,
                       std::vector<double>* sdf,
                       std::vector<Eigen::Vector3d>* gradients = nullptr) const;

  // Generalized winding number (Jacobson et al. 2013), by summing the solid angles of all
  // triangles: ~1 inside and ~0 outside a closed mesh, and meaningful for meshes with holes.
  // O(F) per query.
  double WindingNumber(const Eigen::Vector3d& query) const;

  // The pseudo-normal used for the sign at a closest point on `face` / `feature`.
  Eigen::Vector3d PseudoNormal(int face, TriangleFeature feature) const;

  int num_faces() const { return static_cast<int>(faces_.size()); }
  int num_nodes() const { return static_cast<int>(nodes_.size()); }

 private:
  // Two child boxes per node (single precision, relative to center_), so that one cache
  // line gives both children's distances.
  struct alignas(64) Node {
    float lo[3][2];  // [axis][child]
    float hi[3][2];
    // count > 0: leaf of `count` triangles starting at leaf triangle `child`; count == 0:
    // inner node `child`; count < 0: empty.
    int32_t child[2];
    int32_t count[2];
  };
  // Per triangle in leaf order: cheap single-precision lower bounds of its distance (plane
  // and bounding sphere, relative to center_), 32 bytes so that the traversal's working
  // set stays in cache; the exact test reads the double-precision corners only for the
  // triangles these bounds cannot reject.
  struct LeafBounds {
    float normal[3];
    float plane_offset;  // normal . a
    float center[3];
    float radius;
  };
  struct LeafTriangle {
    Eigen::Vector3d a, b, c;
  };
  struct BuildResult {
    int32_t child;
    int32_t count;
    Eigen::Vector3d lo, hi;
  };

  BuildResult Build(std::vector<int>* order,
                    const std::vector<Eigen::Vector3d>& centroids,
                    int begin,
                    int end,
                    int depth);
  void SetChild(int node, int slot, const BuildResult& result);

  std::vector<Eigen::Vector3d> vertices_;
  std::vector<Eigen::Vector3i> faces_;
  std::vector<Eigen::Vector3d> face_normals_;
  std::vector<Eigen::Vector3d> edge_normals_;    // 3 per face: edges 01, 12, 20.
  std::vector<Eigen::Vector3d> vertex_normals_;  // Angle weighted.
  std::vector<Node> nodes_;
  std::vector<LeafBounds> leaf_bounds_;
  std::vector<LeafTriangle> leaf_triangles_;
  std::vector<int> leaf_faces_;  // Face index of each leaf triangle.
  Eigen::Vector3d center_ = Eigen::Vector3d::Zero();
  double half_extent_ = 0;
  int max_depth_ = 0;
};

}  // namespace pina

#endif  // PINA_CERES_GEOMETRY_MESH_DISTANCE_H_
