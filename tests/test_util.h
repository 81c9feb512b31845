// Helpers shared by tests: scratch folders, input-error messages and
// central-difference Jacobians.
#ifndef PINA_CERES_TESTS_TEST_UTIL_H_
#define PINA_CERES_TESTS_TEST_UTIL_H_

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <functional>
#include <string>

#include "pina_ceres/util/error.h"

namespace pina {

// A fresh, empty folder under the system temp dir, unique to the calling test.
std::string MakeTestDir();

// Runs `function`, which must throw InputError, and returns the error's message
// (a test failure and "" when nothing is thrown).
template <typename Function>
std::string InputErrorMessage(const Function& function) {
  try {
    function();
  } catch (const InputError& error) {
    return error.what();
  }
  ADD_FAILURE() << "no InputError thrown";
  return "";
}

// Central-difference Jacobian of f: R^n -> R^m at x, with step h.
Eigen::MatrixXd NumericJacobian(
    const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& f,
    const Eigen::VectorXd& x,
    double h = 1e-6);

}  // namespace pina

#endif  // PINA_CERES_TESTS_TEST_UTIL_H_
