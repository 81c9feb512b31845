// ResidualTerm samples as Ceres residual blocks, with an optional evaluation
// callback that evaluates every sample once per evaluation point (batched) so
// that each residual block only copies its results.
//
//   ResidualTermCache cache;                    // Outlives the Problem.
//   ceres::Problem::Options options;
//   options.evaluation_callback = &cache;
//   ceres::Problem problem(options);
//   const int term = cache.AddTerm(&sdf_term, {pose, translation});
//   for (int s = 0; s < sdf_term.num_samples(); ++s)
//     problem.AddResidualBlock(new ResidualTermCostFunction(&sdf_term, s,
//     &cache, term),
//                              loss, {pose, translation});
//   cache.SetProblem(&problem);                 // To skip Jacobians of
//   constant blocks.
#ifndef PINA_CERES_COST_FUNCTIONS_RESIDUAL_TERM_COST_FUNCTION_H_
#define PINA_CERES_COST_FUNCTIONS_RESIDUAL_TERM_COST_FUNCTION_H_

#include <ceres/cost_function.h>
#include <ceres/evaluation_callback.h>
#include <ceres/problem.h>

#include <vector>

#include "cost_functions/residual_term.h"

namespace pina {

// Evaluates the registered terms at the parameter blocks' current values
// whenever Ceres moves to a new evaluation point: all residuals in one batched
// call per term and, when Ceres asks for Jacobians, each sample's Jacobian rows
// (VJPs with unit weights; samples in parallel) for the blocks that are not
// constant. Memory: residuals_per_sample x block size doubles per sample and
// variable block.
class ResidualTermCache : public ceres::EvaluationCallback {
 public:
  // Registers `term` (not owned, must outlive the cache) evaluated at
  // `parameters`; returns the index for ResidualTermCostFunction.
  int AddTerm(const ResidualTerm* term, const std::vector<double*>& parameters);
  // With a problem, Jacobians of blocks it holds constant are not computed.
  void SetProblem(const ceres::Problem* problem) { problem_ = problem; }

  void PrepareForEvaluation(bool evaluate_jacobians,
                            bool new_evaluation_point) override;

  // Results of the last PrepareForEvaluation. false when the term's evaluation
  // failed.
  bool ok(int term) const { return entries_[term].ok; }
  const double* residuals(int term, int sample) const;
  // Row-major residuals_per_sample x block size, or null when not computed.
  const double* jacobian(int term, int sample, int block) const;

 private:
  struct Entry {
    const ResidualTerm* term = nullptr;
    std::vector<double*> parameters;
    std::vector<double> residuals;
    std::vector<std::vector<double>>
        jacobians;  // Per block: samples x rows x size.
    bool has_jacobians = false;
    bool ok = false;
  };
  void Evaluate(bool evaluate_jacobians, Entry* entry) const;

  std::vector<Entry> entries_;
  const ceres::Problem* problem_ = nullptr;
};

// Jacobian rows of one sample from unit-weight VJPs: jacobians[b] (row-major
// residuals_per_sample x size_b, null to skip) for sample `sample` of `term`.
bool EvaluateSampleWithJacobians(const ResidualTerm& term,
                                 double const* const* parameters,
                                 int sample,
                                 double* residuals,
                                 double** jacobians);

// Sample `sample` of `term` as a residual block over the term's parameter
// blocks. With a cache (and the cache's index of the term) it copies the cached
// results; without one it evaluates the sample by itself (simple, but nothing
// is batched).
class ResidualTermCostFunction : public ceres::CostFunction {
 public:
  ResidualTermCostFunction(const ResidualTerm* term,
                           int sample,
                           const ResidualTermCache* cache = nullptr,
                           int cache_index = -1);

  bool Evaluate(double const* const* parameters,
                double* residuals,
                double** jacobians) const override;

 private:
  const ResidualTerm* term_;
  int sample_;
  const ResidualTermCache* cache_;
  int cache_index_;
};

}  // namespace pina

#endif  // PINA_CERES_COST_FUNCTIONS_RESIDUAL_TERM_COST_FUNCTION_H_
