// The training path of PINA's losses: a sum of ResidualTerms (cost_functions/
// residual_term.h) over one flat parameter vector, as a
// ceres::FirstOrderFunction for ceres::GradientProblemSolver (L-BFGS). Networks
// with 10^5 weights train this way in full batch: one batched forward pass and
// one VJP per term and iteration, where a trust-region solver would build a
// residuals x weights Jacobian.
//
// The cost is exactly that of a ceres::Problem with one residual block per
// sample and the term's loss function:  cost = sum_t sum_s 1/2 rho_t(|r_ts|^2).
#ifndef PINA_CERES_FIT_TERM_OBJECTIVE_H_
#define PINA_CERES_FIT_TERM_OBJECTIVE_H_

#include <ceres/first_order_function.h>
#include <ceres/loss_function.h>

#include <string>
#include <vector>

#include "cost_functions/residual_term.h"

namespace pina {

class TermObjective : public ceres::FirstOrderFunction {
 public:
  // The flat parameter vector is the concatenation of blocks of these sizes.
  explicit TermObjective(const std::vector<int>& block_sizes);

  // `term` reads the blocks `block_indices` (one per term block, sizes must
  // match). `loss` may be null (squared residuals); neither is owned. `name`
  // labels the term in TermCosts().
  void AddTerm(const std::string& name,
               const ResidualTerm* term,
               const std::vector<int>& block_indices,
               const ceres::LossFunction* loss = nullptr);

  int NumParameters() const override { return num_parameters_; }
  int block_offset(int block) const { return block_offsets_[block]; }

  bool Evaluate(const double* parameters,
                double* cost,
                double* gradient) const override;

  // Each term's cost at `parameters`, in AddTerm order (for progress logs and
  // CSVs).
  std::vector<std::pair<std::string, double>> TermCosts(
      const double* parameters) const;

 private:
  struct Entry {
    std::string name;
    const ResidualTerm* term;
    std::vector<int> block_indices;
    const ceres::LossFunction* loss;
  };
  // Cost of one term; with `gradient`, adds the term's gradient into it.
  bool EvaluateTerm(const Entry& entry,
                    const double* parameters,
                    double* cost,
                    double* gradient) const;

  std::vector<int> block_sizes_;
  std::vector<int> block_offsets_;
  int num_parameters_ = 0;
  std::vector<Entry> entries_;
};

}  // namespace pina

#endif  // PINA_CERES_FIT_TERM_OBJECTIVE_H_
