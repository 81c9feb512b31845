#include "tests/test_util.h"

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <random>

#include "pina_ceres/util/file.h"

namespace pina {

ToolRun RunTool(const std::string& binary,
                const std::string& cwd,
                const std::string& arguments,
                const std::string& environment) {
  const std::string out_path = JoinPath(cwd, "stdout.txt");
  const std::string err_path = JoinPath(cwd, "stderr.txt");
  // Without OMP_WAIT_POLICY a tool re-executes itself once to set it
  // (util/tool_main.h), which costs a second start-up (0.15-0.3 s) per run.
  const std::string wait_policy =
      environment.find("OMP_WAIT_POLICY") == std::string::npos
          ? "OMP_WAIT_POLICY=PASSIVE "
          : "";
  const std::string command = "cd '" + cwd + "' && " + wait_policy +
                              environment + " '" + binary + "' " + arguments +
                              " >'" + out_path + "' 2>'" + err_path + "'";
  const int status = std::system(command.c_str());
  ToolRun result;
  result.exit_status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  result.out = ReadFileToString(out_path);
  result.err = ReadFileToString(err_path);
  std::filesystem::remove(out_path);
  std::filesystem::remove(err_path);
  return result;
}

std::string MakeTestDir() {
  const testing::TestInfo* info =
      testing::UnitTest::GetInstance()->current_test_info();
  std::string name = "pina_test";
  if (info != nullptr) {
    name += std::string("_") + info->test_suite_name() + "_" + info->name();
  }
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

Eigen::MatrixXd NumericJacobian(
    const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& f,
    const Eigen::VectorXd& x,
    double h) {
  const Eigen::VectorXd f0 = f(x);
  Eigen::MatrixXd jacobian(f0.size(), x.size());
  for (int j = 0; j < x.size(); ++j) {
    Eigen::VectorXd plus = x, minus = x;
    plus[j] += h;
    minus[j] -= h;
    jacobian.col(j) = (f(plus) - f(minus)) / (2.0 * h);
  }
  return jacobian;
}

double RelativeError(const Eigen::MatrixXd& actual,
                     const Eigen::MatrixXd& expected) {
  return (actual - expected).norm() / std::max(1e-12, expected.norm());
}

Eigen::MatrixXd RandomMatrix(int rows, int cols, double sigma, uint64_t seed) {
  std::mt19937_64 random(seed);
  std::normal_distribution<double> normal(0.0, sigma);
  Eigen::MatrixXd matrix(rows, cols);
  for (int i = 0; i < matrix.size(); ++i) matrix.data()[i] = normal(random);
  return matrix;
}

double ExpectJacobiansMatchCentralDifferences(
    const ceres::CostFunction& cost,
    const std::vector<double*>& parameters,
    double step,
    double tolerance) {
  const std::vector<int32_t>& block_sizes = cost.parameter_block_sizes();
  EXPECT_EQ(block_sizes.size(), parameters.size());
  const int num_residuals = cost.num_residuals();
  using RowMajorMatrix =
      Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  std::vector<RowMajorMatrix> jacobians;
  std::vector<double*> jacobian_pointers;
  for (int32_t size : block_sizes) {
    jacobians.emplace_back(num_residuals, size);
  }
  for (RowMajorMatrix& jacobian : jacobians)
    jacobian_pointers.push_back(jacobian.data());
  Eigen::VectorXd residuals(num_residuals);
  EXPECT_TRUE(cost.Evaluate(
      parameters.data(), residuals.data(), jacobian_pointers.data()));

  double worst = 0.0;
  Eigen::VectorXd plus(num_residuals), minus(num_residuals);
  for (size_t block = 0; block < parameters.size(); ++block) {
    RowMajorMatrix numeric(num_residuals, block_sizes[block]);
    for (int j = 0; j < block_sizes[block]; ++j) {
      double& x = parameters[block][j];
      const double saved = x;
      x = saved + step;
      EXPECT_TRUE(cost.Evaluate(parameters.data(), plus.data(), nullptr));
      x = saved - step;
      EXPECT_TRUE(cost.Evaluate(parameters.data(), minus.data(), nullptr));
      x = saved;
      numeric.col(j) = (plus - minus) / (2.0 * step);
    }
    const double error =
        (jacobians[block] - numeric).norm() / std::max(numeric.norm(), 1e-12);
    EXPECT_LE(error, tolerance)
        << "parameter block " << block << "\nanalytic:\n"
        << jacobians[block] << "\nnumeric:\n"
        << numeric;
    worst = std::max(worst, error);
  }
  return worst;
}

void ExpectOneLineError(const ToolRun& result, const std::string& expected) {
  EXPECT_EQ(result.exit_status, 1) << result.err;
  EXPECT_EQ(std::count(result.err.begin(), result.err.end(), '\n'), 1)
      << result.err;
  EXPECT_EQ(result.err.rfind("error: ", 0), 0u) << result.err;
  EXPECT_NE(result.err.find(expected), std::string::npos) << result.err;
}

}  // namespace pina
