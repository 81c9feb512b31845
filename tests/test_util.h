// Helpers shared by tests: scratch folders and central-difference Jacobians.
#ifndef PINA_CERES_TESTS_TEST_UTIL_H_
#define PINA_CERES_TESTS_TEST_UTIL_H_

#include <functional>
#include <string>

#include <Eigen/Core>

namespace pina {

// A fresh, empty folder under the system temp dir, unique to the calling test.
std::string MakeTestDir();

// Central-difference Jacobian of f: R^n -> R^m at x, with step h.
Eigen::MatrixXd NumericJacobian(
    const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& f,
    const Eigen::VectorXd& x,
    double h = 1e-6);

}  // namespace pina

#endif  // PINA_CERES_TESTS_TEST_UTIL_H_
