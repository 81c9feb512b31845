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

Eigen::Vector3d BarycentricCoordinates(const Eigen::Vector3d& p,
                                       const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b,
                                       const Eigen::Vector3d& c) {
  // The normal equations of p - a ~ v (b - a) + w (c - a).
  const Eigen::Vector3d e0 = b - a, e1 = c - a, d = p - a;
  const double d00 = e0.dot(e0), d01 = e0.dot(e1), d11 = e1.dot(e1);
  const double d20 = d.dot(e0), d21 = d.dot(e1);
  // d00 d11 sin^2(angle at a): relative to d00 d11, so the test does not
  // depend on the triangle's size.
  const double denominator = d00 * d11 - d01 * d01;
  constexpr double kMinSinSquared = 1e-14;
  if (!(denominator > kMinSinSquared * d00 * d11)) {
    return Eigen::Vector3d::Constant(1.0 / 3.0);
  }
  const double v = (d11 * d20 - d01 * d21) / denominator;
  const double w = (d00 * d21 - d01 * d20) / denominator;
  const Eigen::Vector3d clamped =
      Eigen::Vector3d(1.0 - v - w, v, w).cwiseMax(0.0);
  return clamped / clamped.sum();
}

}  // namespace pina
