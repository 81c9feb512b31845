// Stage 2's skinning regularisers (issue 12): skinning that suits clothing
// away from the body. PINA's data terms only see the skinning weights through
// the posed surface, so canonical points off the body (a skirt) are free to
// take any bone's weights that explain a frame, e.g. a hand's where the hand
// touches the skirt. Two terms on the skinning network's weights w, at
// canonical points x drawn every round:
//   prior       lambda_skin    mean_x |w(x) - w_diffused(x)|^2
//   smoothness  lambda_smooth  mean_x |w(x) - w(x + delta_x)|^2,
//                              delta_x ~ N(0, sigma^2 I)
// where w_diffused is the body's weights diffused into the canonical volume
// (deform/diffused_skinning.h; solved once per fit, constant), so that
// clothing follows the body parts around it. The points: uniform in the
// canonical search box, and the canonical correspondences of observed points
// (fit/joint_fit.cc draws them), which put samples where the clothing is.
#ifndef PINA_CERES_FIT_SKINNING_PRIOR_H_
#define PINA_CERES_FIT_SKINNING_PRIOR_H_

#include <ceres/loss_function.h>

#include <Eigen/Core>
#include <memory>
#include <random>

#include "cost_functions/canonical_terms.h"
#include "pina_ceres/deform/diffused_skinning.h"
#include "pina_ceres/deform/skinning_field.h"
#include "pina_ceres/field/skinning_network.h"
#include "pina_ceres/fit/term_objective.h"

namespace pina {

struct SkinningPriorOptions {
  // lambda_skin and lambda_smooth above; both costs count once per frame
  // (they are multiplied by the number of frames) so that they weigh against
  // the per-frame data terms alike for any sequence length. 0 turns a term
  // off. Off by default: on the skirt scenario (BENCHMARKS.md, "Stage 2:
  // skinning prior") 0.03, 0.1 and 1 gave no better figures than 0 and left
  // the hand's blob where it was (the touched skirt's correspondences lie at
  // the canonical hand, where the diffused weights are the hand's too).
  double weight = 0.0;
  double smoothness_weight = 0.0;
  double smoothness_sigma = 0.02;  // Metres.
  // Canonical samples per round: uniform in the canonical search box, and the
  // correspondences of this many observed points per frame.
  int box_points = 1000;
  int root_points = 100;
  DiffusedSkinningOptions diffused;

  bool enabled() const { return weight > 0.0 || smoothness_weight > 0.0; }
};

// One round's terms; add them to the network step's objective with AddTo.
struct SkinningPriorTerms {
  std::unique_ptr<SkinningWeightTerm> prior;
  std::unique_ptr<SkinningSmoothnessTerm> smoothness;
  std::unique_ptr<ceres::LossFunction> prior_loss;
  std::unique_ptr<ceres::LossFunction> smoothness_loss;

  // Adds the terms that are on ("skinning_prior", "skinning_smoothness") on
  // block `skinning_block` of `objective`.
  void AddTo(TermObjective* objective, int skinning_block) const;
};

// The terms at canonical `points` (3 x N, N > 0) for `network` (not owned;
// must outlive the terms), targets from `diffused`, costs multiplied by
// `scale` (stage 2: the number of frames); `random` draws the smoothness
// offsets.
SkinningPriorTerms MakeSkinningPriorTerms(const SkinningNetwork* network,
                                          const SkinningField& diffused,
                                          const Eigen::Matrix3Xd& points,
                                          double scale,
                                          const SkinningPriorOptions& options,
                                          std::mt19937_64* random);

}  // namespace pina

#endif  // PINA_CERES_FIT_SKINNING_PRIOR_H_
