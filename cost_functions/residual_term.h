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

#include <cstddef>
#include <functional>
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

  // Residuals of [begin, end) and each sample's Jacobian rows for the blocks b
  // with jacobians[b] != null: row k of sample s at
  // jacobians[b] + ((s - begin) * residuals_per_sample() + k) * size_b
  // (row-major, zero-initialised by the caller). What Ceres residual blocks
  // need (ResidualTermCache). The default builds every row from a unit-weight
  // VJP of one sample (samples in parallel); terms whose rows for some blocks
  // come cheaper in one batched pass (the pose block of a deformed term)
  // override it.
  virtual bool EvaluateJacobians(double const* const* parameters,
                                 int begin,
                                 int end,
                                 double* residuals,
                                 double* const* jacobians) const;

  // Computes weights from residuals: (residuals, weights), both of the range's
  // layout.
  using WeightFunction =
      std::function<void(const double* residuals, double* weights)>;

  // Residuals of [begin, end) and, in the same pass, the VJP with the weights
  // `weight_function` derives from them (the training path: weights = d loss /
  // d r). The default calls Evaluate twice; batched terms override it to run
  // their forward pass once.
  virtual bool EvaluateWithWeightFunction(double const* const* parameters,
                                          int begin,
                                          int end,
                                          double* residuals,
                                          const WeightFunction& weight_function,
                                          double* const* gradients) const {
    if (!Evaluate(parameters, begin, end, residuals, nullptr, nullptr))
      return false;
    const size_t size =
        static_cast<size_t>(end - begin) * residuals_per_sample();
    std::vector<double> weights(size), scratch(size);
    weight_function(residuals, weights.data());
    return Evaluate(
        parameters, begin, end, scratch.data(), weights.data(), gradients);
  }
};

// The samples [begin, end) one FusedResidualTerm::Run() evaluates and what it
// returns for them: the residuals (Evaluate()'s layout) and, when asked, the
// VJP into `gradients` (as in Evaluate(); gradients[b] null for blocks not
// wanted). The VJP weights are either given (`residual_weights`, the Evaluate()
// path) or derived from the residuals by `weight_function` (the training path,
// EvaluateWithWeightFunction()): at most one of both is set, neither for
// residuals only.
struct SampleRange {
  int begin = 0;
  int end = 0;
  double* residuals = nullptr;
  const double* residual_weights = nullptr;
  const ResidualTerm::WeightFunction* weight_function = nullptr;
  double* const* gradients = nullptr;

  int count() const { return end - begin; }
  // Whether the Run() takes a VJP (so that its forward pass keeps what the
  // backward pass needs).
  bool takes_gradient() const {
    return residual_weights != nullptr || weight_function != nullptr;
  }
  // The VJP weights once the `size` residuals are written: `residual_weights`,
  // or those `weight_function` derives from them (kept in `storage`); null
  // when no gradient is wanted.
  const double* ResolveWeights(size_t size,
                               std::vector<double>* storage) const {
    if (weight_function == nullptr) return residual_weights;
    storage->resize(size);
    (*weight_function)(residuals, storage->data());
    return storage->data();
  }
};

// Base for batched terms written as one function
//   bool Run(double const* const* parameters, const SampleRange& range) const
// that runs the forward pass once, then takes the VJP with the range's weights.
// Both ResidualTerm entry points forward to it.
template <typename Derived>
class FusedResidualTerm : public ResidualTerm {
 public:
  bool Evaluate(double const* const* parameters,
                int begin,
                int end,
                double* residuals,
                const double* residual_weights,
                double* const* gradients) const final {
    return derived().Run(
        parameters,
        SampleRange{
            begin, end, residuals, residual_weights, nullptr, gradients});
  }
  bool EvaluateWithWeightFunction(double const* const* parameters,
                                  int begin,
                                  int end,
                                  double* residuals,
                                  const WeightFunction& weight_function,
                                  double* const* gradients) const final {
    return derived().Run(
        parameters,
        SampleRange{
            begin, end, residuals, nullptr, &weight_function, gradients});
  }

 private:
  const Derived& derived() const { return static_cast<const Derived&>(*this); }
};

}  // namespace pina

#endif  // PINA_CERES_COST_FUNCTIONS_RESIDUAL_TERM_H_
