// The one interface every PINA loss term implements: a batch of samples (depth
// points, off-surface points, Eikonal points, frames), each with a few
// residuals, depending on a fixed list of parameter blocks (network weights, a
// frame's pose and translation).
//
// A term evaluates a range of samples at once, so network passes and root
// finding run batched, and returns vector-Jacobian products (VJPs) rather than
// Jacobians: a VJP over the 10^5 weights of a network costs one backward pass,
// a Jacobian one per residual. The two ways to optimise a term are built on
// this single implementation:
//   - training (fit/term_objective.h): all residuals, one VJP with the loss
//   derivative,
//     a ceres::FirstOrderFunction for ceres::GradientProblemSolver;
//   - a ceres::Problem (residual_term_cost_function.h): one residual block per
//   sample,
//     whose Jacobian rows are VJPs with unit weights.
#ifndef PINA_CERES_COST_FUNCTIONS_RESIDUAL_TERM_H_
#define PINA_CERES_COST_FUNCTIONS_RESIDUAL_TERM_H_

#include <vector>

namespace pina {

class ResidualTerm {
 public:
  virtual ~ResidualTerm() = default;

  virtual int num_samples() const = 0;
  virtual int residuals_per_sample() const = 0;
  // Sizes of the parameter blocks, in the order Evaluate() receives them.
  virtual const std::vector<int>& parameter_block_sizes() const = 0;

  // Residuals of samples [begin, end) at `parameters` (one pointer per block)
  // into residuals[(s - begin) * residuals_per_sample() + k]. When
  // `residual_weights` is not null (same layout as the residuals), also adds
  //   sum_{s, k} residual_weights[s, k] * d residual[s, k] / d block_b
  // into gradients[b] for every b whose gradients[b] is not null (gradients
  // itself may be null when residual_weights is). Must be thread safe: the
  // adapters call it concurrently for disjoint sample ranges. Returns false
  // when the residuals cannot be evaluated at these parameters (Ceres then
  // rejects the step).
  virtual bool Evaluate(double const* const* parameters,
                        int begin,
                        int end,
                        double* residuals,
                        const double* residual_weights,
                        double* const* gradients) const = 0;
};

}  // namespace pina

#endif  // PINA_CERES_COST_FUNCTIONS_RESIDUAL_TERM_H_
