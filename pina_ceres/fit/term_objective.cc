#include "pina_ceres/fit/term_objective.h"

#include <glog/logging.h>

namespace pina {

TermObjective::TermObjective(const std::vector<int>& block_sizes)
    : block_sizes_(block_sizes) {
  for (int size : block_sizes) {
    CHECK_GT(size, 0);
    block_offsets_.push_back(num_parameters_);
    num_parameters_ += size;
  }
}

void TermObjective::AddTerm(const std::string& name,
                            const ResidualTerm* term,
                            const std::vector<int>& block_indices,
                            const ceres::LossFunction* loss) {
  CHECK(term != nullptr);
  const std::vector<int>& sizes = term->parameter_block_sizes();
  CHECK_EQ(sizes.size(), block_indices.size()) << name;
  for (size_t b = 0; b < sizes.size(); ++b) {
    CHECK(block_indices[b] >= 0 &&
          block_indices[b] < static_cast<int>(block_sizes_.size()))
        << name;
    CHECK_EQ(sizes[b], block_sizes_[block_indices[b]])
        << name << " block " << b;
  }
  entries_.push_back(Entry{name, term, block_indices, loss});
}

bool TermObjective::EvaluateTerm(const Entry& entry,
                                 const double* parameters,
                                 double* cost,
                                 double* gradient) const {
  const ResidualTerm& term = *entry.term;
  const int num_samples = term.num_samples();
  const int num_rows = term.residuals_per_sample();
  std::vector<const double*> blocks;
  std::vector<double*> gradients;
  for (int index : entry.block_indices) {
    blocks.push_back(parameters + block_offsets_[index]);
    gradients.push_back(gradient == nullptr ? nullptr
                                            : gradient + block_offsets_[index]);
  }
  std::vector<double> residuals(static_cast<size_t>(num_samples) * num_rows);
  // d cost / d r = rho'(|r|^2) r per sample (Ceres' convention: cost = 1/2
  // rho(|r|^2)).
  double term_cost = 0.0;
  const auto weight_function = [&](const double* all_residuals,
                                   double* weights) {
    for (int s = 0; s < num_samples; ++s) {
      const double* r = all_residuals + static_cast<size_t>(s) * num_rows;
      double squared_norm = 0.0;
      for (int k = 0; k < num_rows; ++k) squared_norm += r[k] * r[k];
      double rho[3] = {squared_norm, 1.0, 0.0};
      if (entry.loss != nullptr) entry.loss->Evaluate(squared_norm, rho);
      term_cost += 0.5 * rho[0];
      if (weights == nullptr) continue;
      for (int k = 0; k < num_rows; ++k) {
        weights[static_cast<size_t>(s) * num_rows + k] = rho[1] * r[k];
      }
    }
  };
  if (gradient == nullptr) {
    if (!term.Evaluate(blocks.data(),
                       0,
                       num_samples,
                       residuals.data(),
                       nullptr,
                       nullptr)) {
      return false;
    }
    weight_function(residuals.data(), nullptr);
  } else if (!term.EvaluateWithWeightFunction(blocks.data(),
                                              0,
                                              num_samples,
                                              residuals.data(),
                                              weight_function,
                                              gradients.data())) {
    return false;
  }
  *cost += term_cost;
  return true;
}

bool TermObjective::Evaluate(const double* parameters,
                             double* cost,
                             double* gradient) const {
  *cost = 0.0;
  if (gradient != nullptr) std::fill(gradient, gradient + num_parameters_, 0.0);
  for (const Entry& entry : entries_) {
    if (!EvaluateTerm(entry, parameters, cost, gradient)) return false;
  }
  return true;
}

std::vector<std::pair<std::string, double>> TermObjective::TermCosts(
    const double* parameters) const {
  std::vector<std::pair<std::string, double>> costs;
  for (const Entry& entry : entries_) {
    double cost = 0.0;
    if (!EvaluateTerm(entry, parameters, &cost, nullptr)) cost = -1.0;
    costs.emplace_back(entry.name, cost);
  }
  return costs;
}

}  // namespace pina
