// A small nonlinear ResidualTerm with known derivatives, for the tests of the
// term adapters (Ceres residual blocks, the training objective).
#ifndef PINA_CERES_TESTS_TOY_RESIDUAL_TERM_H_
#define PINA_CERES_TESTS_TOY_RESIDUAL_TERM_H_

#include <cmath>
#include <vector>

#include "cost_functions/residual_term.h"

namespace pina {

// Samples (x_s, y_s); blocks "curve" (a, b) and "offset" (c); two residuals per
// sample:
//   r0 = a exp(b x) + c - y,   r1 = 0.1 (a - b c x).
class ToyResidualTerm : public ResidualTerm {
 public:
  ToyResidualTerm(std::vector<double> x, std::vector<double> y)
      : x_(std::move(x)), y_(std::move(y)) {}

  int num_samples() const override { return static_cast<int>(x_.size()); }
  int residuals_per_sample() const override { return 2; }
  const std::vector<int>& parameter_block_sizes() const override {
    return sizes_;
  }

  bool Evaluate(double const* const* parameters,
                int begin,
                int end,
                double* residuals,
                const double* residual_weights,
                double* const* gradients) const override {
    const double a = parameters[0][0], b = parameters[0][1],
                 c = parameters[1][0];
    for (int s = begin; s < end; ++s) {
      const double x = x_[s];
      const double e = std::exp(b * x);
      double* r = residuals + 2 * (s - begin);
      r[0] = a * e + c - y_[s];
      r[1] = 0.1 * (a - b * c * x);
      if (residual_weights == nullptr) continue;
      const double w0 = residual_weights[2 * (s - begin)];
      const double w1 = residual_weights[2 * (s - begin) + 1];
      if (gradients[0] != nullptr) {
        gradients[0][0] += w0 * e + w1 * 0.1;
        gradients[0][1] += w0 * a * x * e - w1 * 0.1 * c * x;
      }
      if (gradients[1] != nullptr) gradients[1][0] += w0 - w1 * 0.1 * b * x;
    }
    return true;
  }

 private:
  std::vector<double> x_, y_;
  std::vector<int> sizes_ = {2, 1};
};

}  // namespace pina

#endif  // PINA_CERES_TESTS_TOY_RESIDUAL_TERM_H_
