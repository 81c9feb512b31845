// Small numeric helpers shared across modules.
#ifndef PINA_CERES_UTIL_MATH_H_
#define PINA_CERES_UTIL_MATH_H_

#include <algorithm>
#include <cmath>

namespace pina {

// Radians per degree.
constexpr double kDegree = M_PI / 180.0;

// Hermite smooth step: 0 for x <= edge0, 1 for x >= edge1 (edge0 < edge1),
// 3t^2 - 2t^3 of t = (x - edge0) / (edge1 - edge0) in between.
inline double SmoothStep(double edge0, double edge1, double x) {
  const double t = std::clamp((x - edge0) / (edge1 - edge0), 0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}

}  // namespace pina

#endif  // PINA_CERES_UTIL_MATH_H_
