#include "cost_functions/canonical_terms.h"

#include <glog/logging.h>

namespace pina {
namespace {

// The pose conditioning input: one 69 x 1 column shared by all points, or none.
Eigen::MatrixXd PoseColumn(const ShapeNetwork& network,
                           const Eigen::VectorXd& body_pose) {
  if (!network.options().pose_conditioning) return Eigen::MatrixXd();
  CHECK_EQ(body_pose.size(), kBodyPoseDim);
  return body_pose;
}

}  // namespace

CanonicalSdfTerm::CanonicalSdfTerm(const ShapeNetwork* network,
                                   Eigen::Matrix3Xd points,
                                   Eigen::VectorXd target_sdf,
                                   Eigen::VectorXd body_pose,
                                   double weight)
    : CanonicalTerm(network, std::move(points), weight),
      target_sdf_(std::move(target_sdf)),
      body_pose_(PoseColumn(*network, body_pose)) {
  CHECK_EQ(points_.cols(), target_sdf_.size());
}

bool CanonicalSdfTerm::Run(double const* const* parameters,
                           const SampleRange& range) const {
  const int count = range.count();
  const Eigen::MatrixXd points = points_.middleCols(range.begin, count);
  ShapeNetwork::Workspace workspace;
  Eigen::MatrixXd values;
  network_->Values(parameters[0],
                   points,
                   body_pose_,
                   &values,
                   range.takes_gradient() ? &workspace : nullptr);
  Eigen::Map<Eigen::VectorXd> r(range.residuals, count);
  r = weight_ *
      (values.row(0).transpose() - target_sdf_.segment(range.begin, count));
  std::vector<double> storage;
  const double* weights = GradientWeights(range, count, &storage);
  if (weights == nullptr) return r.allFinite();
  const Eigen::MatrixXd value_gradient =
      weight_ * Eigen::Map<const Eigen::RowVectorXd>(weights, count);
  network_->Backward(parameters[0],
                     workspace,
                     value_gradient,
                     Eigen::MatrixXd(),
                     range.gradients[0],
                     nullptr,
                     nullptr);
  return r.allFinite();
}

EikonalTerm::EikonalTerm(const ShapeNetwork* network,
                         Eigen::Matrix3Xd points,
                         Eigen::VectorXd body_pose,
                         double weight)
    : CanonicalTerm(network, std::move(points), weight),
      body_pose_(PoseColumn(*network, body_pose)) {}

bool EikonalTerm::Run(double const* const* parameters,
                      const SampleRange& range) const {
  const int count = range.count();
  const Eigen::MatrixXd points = points_.middleCols(range.begin, count);
  ShapeNetwork::Workspace workspace;
  Eigen::MatrixXd values, spatial_gradients;
  network_->ValuesAndGradients(parameters[0],
                               points,
                               body_pose_,
                               &values,
                               &spatial_gradients,
                               &workspace);
  Eigen::Map<Eigen::VectorXd> r(range.residuals, count);
  r = weight_ * EikonalResidual(spatial_gradients);
  std::vector<double> storage;
  const double* weights = GradientWeights(range, count, &storage);
  if (weights == nullptr) return r.allFinite();
  const Eigen::VectorXd residual_gradient =
      weight_ * Eigen::Map<const Eigen::VectorXd>(weights, count);
  const Eigen::MatrixXd gradient_gradient =
      EikonalResidualBackward(spatial_gradients, residual_gradient);
  network_->Backward(parameters[0],
                     workspace,
                     Eigen::MatrixXd::Zero(1, count),
                     gradient_gradient,
                     range.gradients[0],
                     nullptr,
                     nullptr);
  return r.allFinite();
}

SkinningWeightTerm::SkinningWeightTerm(const SkinningNetwork* network,
                                       Eigen::Matrix3Xd points,
                                       Eigen::MatrixXd target_weights,
                                       double weight)
    : CanonicalTerm(network, std::move(points), weight),
      target_weights_(std::move(target_weights)) {
  CHECK_EQ(target_weights_.rows(), network->num_bones());
  CHECK_EQ(target_weights_.cols(), points_.cols());
}

bool SkinningWeightTerm::Run(double const* const* parameters,
                             const SampleRange& range) const {
  const int count = range.count();
  const int num_bones = network_->num_bones();
  const Eigen::MatrixXd points = points_.middleCols(range.begin, count);
  SkinningNetwork::Workspace workspace;
  Eigen::MatrixXd weights;
  network_->Weights(parameters[0],
                    points,
                    &weights,
                    range.takes_gradient() ? &workspace : nullptr);
  Eigen::Map<Eigen::MatrixXd> r(range.residuals, num_bones, count);
  r = weight_ * (weights - target_weights_.middleCols(range.begin, count));
  std::vector<double> storage;
  const double* residual_weights =
      GradientWeights(range, static_cast<size_t>(num_bones) * count, &storage);
  if (residual_weights == nullptr) return r.allFinite();
  const Eigen::MatrixXd weight_gradient =
      weight_ *
      Eigen::Map<const Eigen::MatrixXd>(residual_weights, num_bones, count);
  network_->Backward(parameters[0],
                     workspace,
                     weight_gradient,
                     Eigen::MatrixXd(),
                     range.gradients[0],
                     nullptr);
  return r.allFinite();
}

SkinningSmoothnessTerm::SkinningSmoothnessTerm(const SkinningNetwork* network,
                                               Eigen::Matrix3Xd points,
                                               Eigen::Matrix3Xd offsets,
                                               double weight)
    : CanonicalTerm(network, std::move(points), weight),
      offsets_(std::move(offsets)) {
  CHECK_EQ(offsets_.cols(), points_.cols());
}

bool SkinningSmoothnessTerm::Run(double const* const* parameters,
                                 const SampleRange& range) const {
  const int count = range.count();
  const int num_bones = network_->num_bones();
  // [x_s | x_s + delta_s] in one pass.
  Eigen::MatrixXd points(3, 2 * count);
  points.leftCols(count) = points_.middleCols(range.begin, count);
  points.rightCols(count) =
      points.leftCols(count) + offsets_.middleCols(range.begin, count);
  SkinningNetwork::Workspace workspace;
  Eigen::MatrixXd weights;
  network_->Weights(parameters[0],
                    points,
                    &weights,
                    range.takes_gradient() ? &workspace : nullptr);
  Eigen::Map<Eigen::MatrixXd> r(range.residuals, num_bones, count);
  r = weight_ * (weights.leftCols(count) - weights.rightCols(count));
  std::vector<double> storage;
  const double* residual_weights =
      GradientWeights(range, static_cast<size_t>(num_bones) * count, &storage);
  if (residual_weights == nullptr) return r.allFinite();
  Eigen::MatrixXd weight_gradient(num_bones, 2 * count);
  weight_gradient.leftCols(count) =
      weight_ *
      Eigen::Map<const Eigen::MatrixXd>(residual_weights, num_bones, count);
  weight_gradient.rightCols(count) = -weight_gradient.leftCols(count);
  network_->Backward(parameters[0],
                     workspace,
                     weight_gradient,
                     Eigen::MatrixXd(),
                     range.gradients[0],
                     nullptr);
  return r.allFinite();
}

}  // namespace pina
