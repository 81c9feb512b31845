// Stage 2's skinning prior and smoothness terms: targets from the diffused
// field, offsets, and the losses that make each a weighted mean.
#include "pina_ceres/fit/skinning_prior.h"

#include <glog/logging.h>

namespace pina {

void SkinningPriorTerms::AddTo(TermObjective* objective,
                               int skinning_block) const {
  if (prior != nullptr) {
    objective->AddTerm(
        "skinning_prior", prior.get(), {skinning_block}, prior_loss.get());
  }
  if (smoothness != nullptr) {
    objective->AddTerm("skinning_smoothness",
                       smoothness.get(),
                       {skinning_block},
                       smoothness_loss.get());
  }
}

SkinningPriorTerms MakeSkinningPriorTerms(const SkinningNetwork* network,
                                          const SkinningField& diffused,
                                          const Eigen::Matrix3Xd& points,
                                          double scale,
                                          const SkinningPriorOptions& options,
                                          std::mt19937_64* random) {
  const int count = static_cast<int>(points.cols());
  CHECK_GT(count, 0);
  // Squared residuals r = w - t with 1/2 (2 lambda scale / n) |r|^2 per
  // sample: lambda scale mean |w - t|^2.
  const auto mean_loss = [&](double lambda) {
    return std::make_unique<ceres::ScaledLoss>(
        nullptr, 2.0 * lambda * scale / count, ceres::TAKE_OWNERSHIP);
  };
  SkinningPriorTerms terms;
  if (options.weight > 0.0) {
    terms.prior = std::make_unique<SkinningWeightTerm>(
        network, points, diffused.Weights(points), 1.0);
    terms.prior_loss = mean_loss(options.weight);
  }
  if (options.smoothness_weight > 0.0) {
    std::normal_distribution<double> normal(0.0, options.smoothness_sigma);
    Eigen::Matrix3Xd offsets(3, count);
    for (int i = 0; i < offsets.size(); ++i)
      offsets.data()[i] = normal(*random);
    terms.smoothness = std::make_unique<SkinningSmoothnessTerm>(
        network, points, std::move(offsets), 1.0);
    terms.smoothness_loss = mean_loss(options.smoothness_weight);
  }
  return terms;
}

}  // namespace pina
