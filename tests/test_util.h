// Helpers shared by tests: scratch folders, input-error messages, running a
// tool, and central-difference Jacobians.
#ifndef PINA_CERES_TESTS_TEST_UTIL_H_
#define PINA_CERES_TESTS_TEST_UTIL_H_

#include <ceres/cost_function.h>
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <functional>
#include <string>
#include <vector>

#include "pina_ceres/util/error.h"

namespace pina {

// A fresh, empty folder under the system temp dir, unique to the calling test.
std::string MakeTestDir();

// ||actual - expected||_F / max(||expected||_F, 1e-12).
double RelativeError(const Eigen::MatrixXd& actual,
                     const Eigen::MatrixXd& expected);

// A rows x cols matrix of N(0, sigma^2) entries, deterministic for `seed`.
Eigen::MatrixXd RandomMatrix(int rows, int cols, double sigma, uint64_t seed);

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

// What a tool run printed and returned.
struct ToolRun {
  int exit_status = -1;  // -1 when the process did not exit normally.
  std::string out;
  std::string err;
};

// Runs `binary` with `arguments` (one shell-quoted string) from the folder
// `cwd`, capturing stdout and stderr through files in `cwd`. `environment`
// (e.g. "OMP_NUM_THREADS=1") prefixes the command, after
// OMP_WAIT_POLICY=PASSIVE unless it names OMP_WAIT_POLICY itself (e.g.
// "env -u OMP_WAIT_POLICY", to test a tool's own choice).
ToolRun RunTool(const std::string& binary,
                const std::string& cwd,
                const std::string& arguments,
                const std::string& environment = "");

// The tools' bad-input contract: exit status 1 and exactly one line on stderr,
// "error: ..." containing `expected`.
void ExpectOneLineError(const ToolRun& result, const std::string& expected);

// Central-difference Jacobian of f: R^n -> R^m at x, with step h.
Eigen::MatrixXd NumericJacobian(
    const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& f,
    const Eigen::VectorXd& x,
    double h = 1e-6);

// Compares the analytic Jacobians of `cost` at `parameters` with central
// differences of step `step` for every parameter block: a test failure unless,
// per block,
// ||J - J_numeric||_F <= tolerance * max(||J_numeric||_F, 1e-12). Returns the
// largest relative error. (ceres::GradientChecker is avoided: Debian's libceres
// and this project's -march=native code must not free each other's Eigen heap
// objects, and its step is not ours to choose.)
double ExpectJacobiansMatchCentralDifferences(
    const ceres::CostFunction& cost,
    const std::vector<double*>& parameters,
    double step,
    double tolerance);

}  // namespace pina

#endif  // PINA_CERES_TESTS_TEST_UTIL_H_
