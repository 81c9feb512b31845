// One triangle's geometry against closed forms: the solid angle of an octant
// and its sign.
#include "pina_ceres/geometry/triangle.h"

#include <gtest/gtest.h>

namespace pina {
namespace {

constexpr double kPi = 3.14159265358979323846;

TEST(TriangleSolidAngle, OctantOfTheUnitSphereIsAnEighth) {
  // The flat triangle through (1,0,0), (0,1,0), (0,0,1) subtends one octant
  // (4 pi / 8) from the origin, and is counter-clockwise seen from outside.
  const double angle = TriangleSolidAngle(Eigen::Vector3d::Zero(),
                                          Eigen::Vector3d::UnitX(),
                                          Eigen::Vector3d::UnitY(),
                                          Eigen::Vector3d::UnitZ());
  EXPECT_NEAR(angle, 4 * kPi / 8, 1e-12);
  // From the other side of the plane the sign flips.
  const double behind = TriangleSolidAngle(Eigen::Vector3d::Constant(2.0),
                                           Eigen::Vector3d::UnitX(),
                                           Eigen::Vector3d::UnitY(),
                                           Eigen::Vector3d::UnitZ());
  EXPECT_LT(behind, 0);
}

}  // namespace
}  // namespace pina
