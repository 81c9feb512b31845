#include "pina_ceres/geometry/triangle.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace pina {
namespace {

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
    // Degenerate (collinear or coincident corners): the closest point is on
    // an edge.
    const Eigen::Vector3d candidates[3] = {ClosestPointOnSegment(query, a, b),
                                           ClosestPointOnSegment(query, b, c),
                                           ClosestPointOnSegment(query, c, a)};
    const TriangleFeature edges[3] = {TriangleFeature::kEdge01,
                                      TriangleFeature::kEdge12,
                                      TriangleFeature::kEdge20};
    int best = 0;
    for (int k = 1; k < 3; ++k) {
      if ((candidates[k] - query).squaredNorm() <
          (candidates[best] - query).squaredNorm()) {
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
