// Loss terms in canonical space, on the shape and skinning networks' weights:
// the Eikonal regulariser of PINA (eq. 11), the stage-1 pretraining targets
// of the proxy body (its signed distance, its skinning weights at its vertices,
// one-hot weights at its joints) and stage 2's skinning regularisers (target
// weights off the body, spatial smoothness). Each is a ResidualTerm
// (residual_term.h) over one parameter block, the network's weights; samples
// are fixed canonical points.
#ifndef PINA_CERES_COST_FUNCTIONS_CANONICAL_TERMS_H_
#define PINA_CERES_COST_FUNCTIONS_CANONICAL_TERMS_H_

#include <Eigen/Core>
#include <cstddef>
#include <utility>
#include <vector>

#include "cost_functions/residual_term.h"
#include "pina_ceres/field/shape_network.h"
#include "pina_ceres/field/skinning_network.h"

namespace pina {

// What the canonical terms share: the network, the fixed canonical points
// (3 x N, one sample each), the term's weight and the one parameter block, the
// network's weights. Network is ShapeNetwork or SkinningNetwork (not owned;
// must outlive the term).
template <typename Derived, typename Network>
class CanonicalTerm : public FusedResidualTerm<Derived> {
 public:
  int num_samples() const override { return static_cast<int>(points_.cols()); }
  const std::vector<int>& parameter_block_sizes() const override {
    return sizes_;
  }

 protected:
  CanonicalTerm(const Network* network, Eigen::Matrix3Xd points, double weight)
      : network_(network),
        points_(std::move(points)),
        weight_(weight),
        sizes_{network->num_parameters()} {}

  // The VJP weights of a Run() over `size` residuals (range.ResolveWeights,
  // kept in `storage`), or null when there is no gradient to take (no
  // weights, or no gradient wanted for the network's weights).
  static const double* GradientWeights(const SampleRange& range,
                                       size_t size,
                                       std::vector<double>* storage) {
    const double* weights = range.ResolveWeights(size, storage);
    return weights != nullptr && range.gradients[0] != nullptr ? weights
                                                               : nullptr;
  }

  const Network* network_;
  Eigen::Matrix3Xd points_;
  double weight_;
  std::vector<int> sizes_;
};

// r_s = weight (f_sdf(x_s, p) - sdf_s): the shape network reproduces target
// signed distances (pretraining: the canonical body mesh's). `body_pose` (69 x
// 1) conditions the network (ignored without pose conditioning).
class CanonicalSdfTerm : public CanonicalTerm<CanonicalSdfTerm, ShapeNetwork> {
 public:
  CanonicalSdfTerm(const ShapeNetwork* network,
                   Eigen::Matrix3Xd points,
                   Eigen::VectorXd target_sdf,
                   Eigen::VectorXd body_pose,
                   double weight);

  int residuals_per_sample() const override { return 1; }

 private:
  friend class FusedResidualTerm<CanonicalSdfTerm>;
  bool Run(double const* const* parameters, const SampleRange& range) const;

  Eigen::VectorXd target_sdf_;
  Eigen::MatrixXd body_pose_;
};

// r_s = weight (|grad_x f_sdf(x_s, p)| - 1) (PINA eq. 11 with squared loss;
// IGR).
class EikonalTerm : public CanonicalTerm<EikonalTerm, ShapeNetwork> {
 public:
  EikonalTerm(const ShapeNetwork* network,
              Eigen::Matrix3Xd points,
              Eigen::VectorXd body_pose,
              double weight);

  int residuals_per_sample() const override { return 1; }

 private:
  friend class FusedResidualTerm<EikonalTerm>;
  bool Run(double const* const* parameters, const SampleRange& range) const;

  Eigen::MatrixXd body_pose_;
};

// r_s = weight (w(x_s) - w_s) (num_bones residuals per sample): the skinning
// network reproduces target weights: the body model's at its canonical
// vertices, or one-hot weights at the joints (SNARF's bootstrap, without which
// training diverges).
class SkinningWeightTerm
    : public CanonicalTerm<SkinningWeightTerm, SkinningNetwork> {
 public:
  SkinningWeightTerm(const SkinningNetwork* network,
                     Eigen::Matrix3Xd points,
                     Eigen::MatrixXd target_weights,  // num_bones x N.
                     double weight);

  int residuals_per_sample() const override { return network_->num_bones(); }

 private:
  friend class FusedResidualTerm<SkinningWeightTerm>;
  bool Run(double const* const* parameters, const SampleRange& range) const;

  Eigen::MatrixXd target_weights_;
};

// r_s = weight (w(x_s) - w(x_s + delta_s)) (num_bones residuals per sample):
// spatial smoothness of the skinning weights, a finite difference of the
// field along fixed random offsets delta_s (cost ~ weight^2 |delta^T grad
// w|^2 / 2 for small offsets; unlike a penalty on grad w itself it needs no
// second derivatives of the network). One network pass over both point sets.
class SkinningSmoothnessTerm
    : public CanonicalTerm<SkinningSmoothnessTerm, SkinningNetwork> {
 public:
  // points, offsets: 3 x N.
  SkinningSmoothnessTerm(const SkinningNetwork* network,
                         Eigen::Matrix3Xd points,
                         Eigen::Matrix3Xd offsets,
                         double weight);

  int residuals_per_sample() const override { return network_->num_bones(); }

 private:
  friend class FusedResidualTerm<SkinningSmoothnessTerm>;
  bool Run(double const* const* parameters, const SampleRange& range) const;

  Eigen::Matrix3Xd offsets_;
};

}  // namespace pina

#endif  // PINA_CERES_COST_FUNCTIONS_CANONICAL_TERMS_H_
