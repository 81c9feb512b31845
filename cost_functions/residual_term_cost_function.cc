#include "cost_functions/residual_term_cost_function.h"

#include <glog/logging.h>

#include <algorithm>
#include <atomic>
#include <cstring>

#include "pina_ceres/util/parallel.h"

namespace pina {

bool EvaluateSampleWithJacobians(const ResidualTerm& term,
                                 double const* const* parameters,
                                 int sample,
                                 double* residuals,
                                 double** jacobians) {
  const int num_rows = term.residuals_per_sample();
  const std::vector<int>& sizes = term.parameter_block_sizes();
  const int num_blocks = static_cast<int>(sizes.size());
  if (!term.Evaluate(
          parameters, sample, sample + 1, residuals, nullptr, nullptr)) {
    return false;
  }
  if (jacobians == nullptr) return true;
  std::vector<double> unit(num_rows, 0.0);
  std::vector<double> scratch_residuals(num_rows);
  std::vector<double*> rows(num_blocks);
  for (int k = 0; k < num_rows; ++k) {
    for (int b = 0; b < num_blocks; ++b) {
      rows[b] = jacobians[b] == nullptr ? nullptr : jacobians[b] + k * sizes[b];
      if (rows[b] != nullptr) std::fill(rows[b], rows[b] + sizes[b], 0.0);
    }
    unit[k] = 1.0;
    if (!term.Evaluate(parameters,
                       sample,
                       sample + 1,
                       scratch_residuals.data(),
                       unit.data(),
                       rows.data())) {
      return false;
    }
    unit[k] = 0.0;
  }
  return true;
}

bool ResidualTerm::EvaluateJacobians(double const* const* parameters,
                                     int begin,
                                     int end,
                                     double* residuals,
                                     double* const* jacobians) const {
  const int num_rows = residuals_per_sample();
  const std::vector<int>& sizes = parameter_block_sizes();
  const int num_blocks = static_cast<int>(sizes.size());
  std::atomic<bool> all_ok(true);
  ParallelFor(begin, end, [&](int64_t sample) {
    const size_t offset = static_cast<size_t>(sample - begin) * num_rows;
    std::vector<double*> rows(num_blocks, nullptr);
    for (int b = 0; b < num_blocks; ++b) {
      if (jacobians[b] != nullptr) rows[b] = jacobians[b] + offset * sizes[b];
    }
    if (!EvaluateSampleWithJacobians(*this,
                                     parameters,
                                     static_cast<int>(sample),
                                     residuals + offset,
                                     rows.data())) {
      all_ok = false;
    }
  });
  return all_ok;
}

int ResidualTermCache::AddTerm(const ResidualTerm* term,
                               const std::vector<double*>& parameters) {
  CHECK(term != nullptr);
  CHECK_EQ(parameters.size(), term->parameter_block_sizes().size());
  Entry entry;
  entry.term = term;
  entry.parameters = parameters;
  entries_.push_back(std::move(entry));
  return static_cast<int>(entries_.size()) - 1;
}

void ResidualTermCache::PrepareForEvaluation(bool evaluate_jacobians,
                                             bool new_evaluation_point) {
  for (Entry& entry : entries_) {
    // The same point again, and the Jacobians it needs are there already.
    if (!new_evaluation_point && entry.ok &&
        (entry.has_jacobians || !evaluate_jacobians)) {
      continue;
    }
    Evaluate(evaluate_jacobians, &entry);
  }
}

void ResidualTermCache::Evaluate(bool evaluate_jacobians, Entry* entry) const {
  const ResidualTerm& term = *entry->term;
  const int num_samples = term.num_samples();
  const int num_rows = term.residuals_per_sample();
  const std::vector<int>& sizes = term.parameter_block_sizes();
  const int num_blocks = static_cast<int>(sizes.size());
  entry->residuals.resize(static_cast<size_t>(num_samples) * num_rows);
  entry->has_jacobians = false;
  entry->jacobians.assign(num_blocks, {});
  if (!evaluate_jacobians) {
    entry->ok = term.Evaluate(entry->parameters.data(),
                              0,
                              num_samples,
                              entry->residuals.data(),
                              nullptr,
                              nullptr);
    return;
  }
  std::vector<double*> jacobians(num_blocks, nullptr);
  for (int b = 0; b < num_blocks; ++b) {
    const bool constant =
        problem_ != nullptr &&
        problem_->HasParameterBlock(entry->parameters[b]) &&
        problem_->IsParameterBlockConstant(entry->parameters[b]);
    if (constant) continue;
    entry->jacobians[b].assign(
        static_cast<size_t>(num_samples) * num_rows * sizes[b], 0.0);
    jacobians[b] = entry->jacobians[b].data();
  }
  entry->ok = term.EvaluateJacobians(entry->parameters.data(),
                                     0,
                                     num_samples,
                                     entry->residuals.data(),
                                     jacobians.data());
  entry->has_jacobians = entry->ok;
}

const double* ResidualTermCache::residuals(int term, int sample) const {
  const Entry& entry = entries_.at(term);
  return entry.residuals.data() +
         static_cast<size_t>(sample) * entry.term->residuals_per_sample();
}

const double* ResidualTermCache::jacobian(int term,
                                          int sample,
                                          int block) const {
  const Entry& entry = entries_.at(term);
  if (!entry.has_jacobians || entry.jacobians[block].empty()) return nullptr;
  return entry.jacobians[block].data() +
         static_cast<size_t>(sample) * entry.term->residuals_per_sample() *
             entry.term->parameter_block_sizes()[block];
}

ResidualTermCostFunction::ResidualTermCostFunction(
    const ResidualTerm* term,
    int sample,
    const ResidualTermCache* cache,
    int cache_index)
    : term_(term), sample_(sample), cache_(cache), cache_index_(cache_index) {
  CHECK(term != nullptr);
  CHECK(sample >= 0 && sample < term->num_samples());
  CHECK(cache == nullptr || cache_index >= 0);
  set_num_residuals(term->residuals_per_sample());
  for (int size : term->parameter_block_sizes()) {
    mutable_parameter_block_sizes()->push_back(size);
  }
}

bool ResidualTermCostFunction::Evaluate(double const* const* parameters,
                                        double* residuals,
                                        double** jacobians) const {
  if (cache_ == nullptr) {
    return EvaluateSampleWithJacobians(
        *term_, parameters, sample_, residuals, jacobians);
  }
  if (!cache_->ok(cache_index_)) return false;
  const int num_rows = num_residuals();
  std::memcpy(residuals,
              cache_->residuals(cache_index_, sample_),
              num_rows * sizeof(double));
  if (jacobians == nullptr) return true;
  const std::vector<int>& sizes = term_->parameter_block_sizes();
  for (size_t b = 0; b < sizes.size(); ++b) {
    if (jacobians[b] == nullptr) continue;
    const double* cached =
        cache_->jacobian(cache_index_, sample_, static_cast<int>(b));
    // Ceres asked for a block the cache skipped (e.g. no SetProblem and a new
    // block): evaluate this sample directly rather than fail.
    if (cached == nullptr) {
      return EvaluateSampleWithJacobians(
          *term_, parameters, sample_, residuals, jacobians);
    }
    std::memcpy(jacobians[b], cached, num_rows * sizes[b] * sizeof(double));
  }
  return true;
}

}  // namespace pina
