// The geometry of one triangle, shared by the mesh queries built on it: the
// closest point to a query (mesh_distance.h's exact test), the signed solid
// angle it subtends (the winding numbers of mesh_distance.h and
// eval/winding_number.h sum it) and barycentric coordinates (interpolating
// vertex data at a closest or rendered surface point).
#ifndef PINA_CERES_GEOMETRY_TRIANGLE_H_
#define PINA_CERES_GEOMETRY_TRIANGLE_H_

#include <Eigen/Core>
#include <cstdint>

namespace pina {

// Which part of a triangle a closest point lies on (vertices and edges named by
// the triangle's corners 0, 1, 2 in face order).
enum class TriangleFeature : int8_t {
  kFace,
  kVertex0,
  kVertex1,
  kVertex2,
  kEdge01,
  kEdge12,
  kEdge20,
};

// Closest point to `query` on the triangle (a, b, c) (Ericson, Real-Time
// Collision Detection 5.1.5: Voronoi regions of the corners and edges, then the
// interior). Degenerate triangles (zero area) fall back to the closest point on
// their edges.
Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& query,
                                       const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b,
                                       const Eigen::Vector3d& c,
                                       TriangleFeature* feature = nullptr);

// Signed solid angle of the triangle (a, b, c) seen from `query` (Van Oosterom
// and Strackee 1983), in [-2 pi, 2 pi]; positive when the query lies behind
// the triangle (on the side its counter-clockwise normal points away from), so
// the angles of a closed mesh sum to 4 pi inside.
double TriangleSolidAngle(const Eigen::Vector3d& query,
                          const Eigen::Vector3d& a,
                          const Eigen::Vector3d& b,
                          const Eigen::Vector3d& c);

// Barycentric coordinates (weights of a, b, c; they sum to 1) of the
// projection of `p` onto the plane of the triangle (a, b, c), clamped to the
// triangle: outside it the negative weights become 0 and the others are
// rescaled to sum 1. Exact for the points callers pass (a closest point on the
// triangle, a rendered point of it), where no weight is negative. A degenerate
// triangle (zero area, or angles below ~1e-7 rad) gives (1/3, 1/3, 1/3).
Eigen::Vector3d BarycentricCoordinates(const Eigen::Vector3d& p,
                                       const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b,
                                       const Eigen::Vector3d& c);

}  // namespace pina

#endif  // PINA_CERES_GEOMETRY_TRIANGLE_H_
