// OneSidedTerm: the inner term's residuals clamped to <= 0, its VJP weights
// and Jacobian rows masked to the active (negative) residuals.
#include "cost_functions/one_sided_term.h"

#include <glog/logging.h>

#include <algorithm>
#include <cstddef>
#include <utility>

namespace pina {

OneSidedTerm::OneSidedTerm(std::unique_ptr<const ResidualTerm> inner)
    : inner_(std::move(inner)) {
  CHECK(inner_ != nullptr);
}

bool OneSidedTerm::EvaluateWithWeightFunction(
    double const* const* parameters,
    int begin,
    int end,
    double* residuals,
    const WeightFunction& weight_function,
    double* const* gradients) const {
  const size_t size = static_cast<size_t>(end - begin) * residuals_per_sample();
  // The inner term hands its raw residuals to this function before its VJP:
  // the outer weights are those of the clamped residuals, zero where inactive.
  const WeightFunction masked = [&](const double* raw, double* weights) {
    std::vector<double> clamped(raw, raw + size);
    for (double& r : clamped) r = std::min(r, 0.0);
    weight_function(clamped.data(), weights);
    for (size_t i = 0; i < size; ++i) {
      if (!(raw[i] < 0.0)) weights[i] = 0.0;
    }
  };
  const bool ok = inner_->EvaluateWithWeightFunction(
      parameters, begin, end, residuals, masked, gradients);
  for (size_t i = 0; i < size; ++i) residuals[i] = std::min(residuals[i], 0.0);
  return ok;
}

bool OneSidedTerm::Evaluate(double const* const* parameters,
                            int begin,
                            int end,
                            double* residuals,
                            const double* residual_weights,
                            double* const* gradients) const {
  const size_t size = static_cast<size_t>(end - begin) * residuals_per_sample();
  if (residual_weights == nullptr) {
    const bool ok =
        inner_->Evaluate(parameters, begin, end, residuals, nullptr, nullptr);
    for (size_t i = 0; i < size; ++i) {
      residuals[i] = std::min(residuals[i], 0.0);
    }
    return ok;
  }
  return EvaluateWithWeightFunction(
      parameters,
      begin,
      end,
      residuals,
      [&](const double*, double* weights) {
        std::copy(residual_weights, residual_weights + size, weights);
      },
      gradients);
}

bool OneSidedTerm::EvaluateJacobians(double const* const* parameters,
                                     int begin,
                                     int end,
                                     double* residuals,
                                     double* const* jacobians) const {
  const bool ok =
      inner_->EvaluateJacobians(parameters, begin, end, residuals, jacobians);
  const std::vector<int>& sizes = parameter_block_sizes();
  const size_t size = static_cast<size_t>(end - begin) * residuals_per_sample();
  for (size_t i = 0; i < size; ++i) {
    if (residuals[i] < 0.0) continue;
    residuals[i] = 0.0;
    for (size_t b = 0; b < sizes.size(); ++b) {
      if (jacobians[b] == nullptr) continue;
      std::fill_n(jacobians[b] + i * sizes[b], sizes[b], 0.0);
    }
  }
  return ok;
}

}  // namespace pina
