// The geometry of one triangle, shared by the mesh queries built on it: the
// signed solid angle it subtends (the winding numbers of mesh_distance.h and
// eval/winding_number.h sum it).
#ifndef PINA_CERES_GEOMETRY_TRIANGLE_H_
#define PINA_CERES_GEOMETRY_TRIANGLE_H_

#include <Eigen/Core>

namespace pina {

// Signed solid angle of the triangle (a, b, c) seen from `query` (Van Oosterom
// and Strackee 1983), in [-2 pi, 2 pi]; positive when the query lies behind
// the triangle (on the side its counter-clockwise normal points away from), so
// the angles of a closed mesh sum to 4 pi inside.
double TriangleSolidAngle(const Eigen::Vector3d& query,
                          const Eigen::Vector3d& a,
                          const Eigen::Vector3d& b,
                          const Eigen::Vector3d& c);

}  // namespace pina

#endif  // PINA_CERES_GEOMETRY_TRIANGLE_H_
