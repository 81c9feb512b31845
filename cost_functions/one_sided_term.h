// A term's residuals kept only where they are negative: r' = min(r, 0). For
// inequality constraints such as the free-space term of stage 2 (a point the
// camera saw through has SDF >= margin: the inner term's residuals are
// weight (SDF - margin), and only a violation costs anything).
//
// The inner term is evaluated once per call (one forward pass: the mask comes
// from its residuals, inside the weight function of its fused VJP), and the
// derivatives of a sample with r >= 0 are zero (the kink at r = 0 is taken as
// the inactive side).
#ifndef PINA_CERES_COST_FUNCTIONS_ONE_SIDED_TERM_H_
#define PINA_CERES_COST_FUNCTIONS_ONE_SIDED_TERM_H_

#include <memory>
#include <vector>

#include "cost_functions/residual_term.h"

namespace pina {

class OneSidedTerm : public ResidualTerm {
 public:
  explicit OneSidedTerm(std::unique_ptr<const ResidualTerm> inner);

  const ResidualTerm& inner() const { return *inner_; }

  int num_samples() const override { return inner_->num_samples(); }
  int residuals_per_sample() const override {
    return inner_->residuals_per_sample();
  }
  const std::vector<int>& parameter_block_sizes() const override {
    return inner_->parameter_block_sizes();
  }
  bool Evaluate(double const* const* parameters,
                int begin,
                int end,
                double* residuals,
                const double* residual_weights,
                double* const* gradients) const override;
  bool EvaluateJacobians(double const* const* parameters,
                         int begin,
                         int end,
                         double* residuals,
                         double* const* jacobians) const override;
  bool EvaluateWithWeightFunction(double const* const* parameters,
                                  int begin,
                                  int end,
                                  double* residuals,
                                  const WeightFunction& weight_function,
                                  double* const* gradients) const override;

 private:
  std::unique_ptr<const ResidualTerm> inner_;
};

}  // namespace pina

#endif  // PINA_CERES_COST_FUNCTIONS_ONE_SIDED_TERM_H_
