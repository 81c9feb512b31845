#include "pina_ceres/geometry/triangle.h"

#include <Eigen/Geometry>
#include <cmath>

namespace pina {

double TriangleSolidAngle(const Eigen::Vector3d& query,
                          const Eigen::Vector3d& a,
                          const Eigen::Vector3d& b,
                          const Eigen::Vector3d& c) {
  const Eigen::Vector3d qa = a - query;
  const Eigen::Vector3d qb = b - query;
  const Eigen::Vector3d qc = c - query;
  const double la = qa.norm(), lb = qb.norm(), lc = qc.norm();
  const double numerator = qa.dot(qb.cross(qc));
  const double denominator =
      la * lb * lc + qa.dot(qb) * lc + qa.dot(qc) * lb + qb.dot(qc) * la;
  return 2.0 * std::atan2(numerator, denominator);
}

}  // namespace pina
