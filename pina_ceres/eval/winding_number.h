// Robust inside/outside tests for triangle meshes by the generalized winding
// number (Jacobson et al., SIGGRAPH 2013), made fast with the hierarchical
// dipole approximation of Barill et al. ("Fast Winding Numbers for Soups and
// Clouds", SIGGRAPH 2018).
//
// The winding number w(q) = sum over triangles of their signed solid angle seen
// from q, divided by 4 pi, is 1 inside and 0 outside a closed, consistently
// oriented mesh, and degrades gracefully (a smooth value between 0 and 1) where
// the mesh has holes, gaps or overlaps: a small hole changes w only near the
// hole, so the test w > 0.5 stays correct elsewhere. That is why it classifies
// sample points for the volumetric IoU instead of the sign of a distance, which
// is unreliable for open meshes (an extracted avatar or a scan with holes).
#ifndef PINA_CERES_EVAL_WINDING_NUMBER_H_
#define PINA_CERES_EVAL_WINDING_NUMBER_H_

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "pina_ceres/geometry/triangle.h"  // TriangleSolidAngle.
#include "pina_ceres/geometry/triangle_mesh.h"

namespace pina {

// Winding numbers against a fixed mesh. Construction builds a binary bounding
// volume hierarchy over the triangles (median splits on the longest centroid
// axis, leaves of up to 8 triangles); every node stores the area-weighted
// centroid p of its triangles, the radius r of the ball around p that holds
// them, and their dipole moment N = sum_t a_t n_t (area times unit normal). A
// query q descends from the root: a node with |q - p| > beta * r is not opened
// and contributes its order-1 (dipole) far field
//   N . (p - q) / (4 pi |p - q|^3);
// a leaf that is too close contributes the exact solid angles of its
// triangles (TriangleSolidAngle, geometry/triangle.h). The dipole term's
// relative error on a patch of curvature radius R is about (r / R)^2 / 4, so
// with beta = 2 (Barill et al.'s default) w is off by up to a few 1e-2 deep
// inside a sphere (tested: < 0.1 on a lumpy sphere, with no point on the wrong
// side of 0.5). That never decides inside/outside: near the surface, where w
// crosses 0.5, the leaves are summed exactly. (A second-order term alone does
// not help: on curved patches it is of the same order as the neglected
// third-order one, so tests showed it worse.) O(F log F) construction, about
// O(log F) per query away from the surface. Immutable after construction, so
// the queries are thread safe.
class FastWindingNumber {
 public:
  explicit FastWindingNumber(const TriangleMesh& mesh, double beta = 2.0);

  double WindingNumber(const Eigen::Vector3d& query) const;
  // The exact sum over every triangle (for tests and checks); O(F).
  double ExactWindingNumber(const Eigen::Vector3d& query) const;
  bool IsInside(const Eigen::Vector3d& query) const {
    return WindingNumber(query) > 0.5;
  }

  // WindingNumber for many queries on NumThreads() threads.
  std::vector<double> WindingNumbers(
      const std::vector<Eigen::Vector3d>& queries) const;
  // IsInside for many queries (1 inside, 0 outside), on NumThreads() threads.
  std::vector<uint8_t> InsideFlags(
      const std::vector<Eigen::Vector3d>& queries) const;

  int num_faces() const { return static_cast<int>(leaf_corners_.size() / 3); }
  int num_nodes() const { return static_cast<int>(nodes_.size()); }

 private:
  struct Node {
    Eigen::Vector3d center;         // Area-weighted centroid of the triangles.
    Eigen::Vector3d dipole;         // Sum of area * unit normal.
    double far_radius_squared = 0;  // (beta * r)^2.
    // Leaf: triangles [first, first + count) of leaf_corners_ / 3; inner node
    // (count == 0): children first (the left one is the next node) and
    // `right`.
    int first = 0;
    int count = 0;
    int right = -1;
  };

  int Build(const std::vector<Eigen::Vector3d>& centroids,
            const std::vector<double>& areas,
            const std::vector<Eigen::Vector3d>& area_normals,
            const TriangleMesh& mesh,
            int begin,
            int end,
            std::vector<int>* order);

  double beta_;
  std::vector<Node> nodes_;
  // Corners a, b, c of each triangle in leaf order.
  std::vector<Eigen::Vector3d> leaf_corners_;
};

}  // namespace pina

#endif  // PINA_CERES_EVAL_WINDING_NUMBER_H_
