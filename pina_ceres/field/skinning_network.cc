#include "pina_ceres/field/skinning_network.h"

#include <glog/logging.h>

namespace pina {
namespace {

MlpOptions MakeMlpOptions(const SkinningNetworkOptions& options) {
  CHECK_GT(options.num_bones, 1);
  CHECK_GT(options.logit_scale, 0.0);
  MlpOptions mlp;
  mlp.input_dim = 3;
  mlp.output_dim = options.num_bones;
  mlp.hidden_widths = options.hidden_widths;
  mlp.skip_layers = options.skip_layers;
  mlp.softplus_beta = options.softplus_beta;
  return mlp;
}

}  // namespace

SkinningNetwork::SkinningNetwork(const SkinningNetworkOptions& options)
    : options_(options), mlp_(MakeMlpOptions(options)) {}

void SkinningNetwork::Initialize(uint64_t seed, double* parameters) const {
  mlp_.InitializeParameters(seed, parameters);
  const Mlp::Layer& last = mlp_.layers().back();
  Eigen::Map<Eigen::VectorXd>(parameters + last.weight_offset,
                              last.in * last.out) /= options_.logit_scale;
}

void SkinningNetwork::Softmax(const Eigen::MatrixXd& logits,
                              Workspace* workspace) const {
  // Shifting by the column maximum keeps exp() in range.
  Eigen::MatrixXd& weights = workspace->weights;
  weights = options_.logit_scale * logits;
  weights.rowwise() -= weights.colwise().maxCoeff();
  weights = weights.array().exp().matrix();
  weights.array().rowwise() /= weights.colwise().sum().array();
}

void SkinningNetwork::Weights(const double* parameters,
                              const Eigen::MatrixXd& points,
                              Eigen::MatrixXd* weights,
                              Workspace* workspace,
                              Precision precision) const {
  CHECK_EQ(points.rows(), 3);
  Workspace local;
  Workspace* ws = workspace != nullptr ? workspace : &local;
  Eigen::MatrixXd logits;
  mlp_.Forward(parameters,
               points,
               &logits,
               workspace != nullptr ? &ws->mlp : nullptr,
               precision);
  Softmax(logits, ws);
  ws->has_jacobians = false;
  ws->logit_tangents.resize(0, 0);
  *weights = ws->weights;
}

void SkinningNetwork::WeightsAndJacobians(const double* parameters,
                                          const Eigen::MatrixXd& points,
                                          Eigen::MatrixXd* weights,
                                          Eigen::MatrixXd* jacobians,
                                          Workspace* workspace,
                                          Precision precision) const {
  CHECK_EQ(points.rows(), 3);
  const int num_points = static_cast<int>(points.cols());
  Workspace local;
  Workspace* ws = workspace != nullptr ? workspace : &local;
  Eigen::MatrixXd logits;
  mlp_.ForwardWithTangents(parameters,
                           points,
                           Mlp::IdentityTangents(3, num_points),
                           3,
                           &logits,
                           &ws->logit_tangents,
                           workspace != nullptr ? &ws->mlp : nullptr,
                           precision);
  ws->logit_tangents *= options_.logit_scale;
  Softmax(logits, ws);
  ws->has_jacobians = true;
  *weights = ws->weights;
  // dw/dx_j = w .* u_j - w (w . u_j) for the scaled-logit tangents u_j.
  jacobians->resize(options_.num_bones, 3 * num_points);
  for (int n = 0; n < num_points; ++n) {
    const auto w = ws->weights.col(n);
    for (int j = 0; j < 3; ++j) {
      const auto u = ws->logit_tangents.col(3 * n + j);
      jacobians->col(3 * n + j) = w.cwiseProduct(u) - w * w.dot(u);
    }
  }
}

void SkinningNetwork::Backward(const double* parameters,
                               const Workspace& workspace,
                               const Eigen::MatrixXd& weight_gradient,
                               const Eigen::MatrixXd& jacobian_gradient,
                               double* parameter_gradient,
                               Eigen::MatrixXd* point_gradient) const {
  const Eigen::MatrixXd& weights = workspace.weights;
  const int num_points = static_cast<int>(weights.cols());
  const int bones = options_.num_bones;
  const double scale = options_.logit_scale;
  CHECK_EQ(weight_gradient.rows(), bones);
  CHECK_EQ(weight_gradient.cols(), num_points);
  const bool has_jacobian_gradient = jacobian_gradient.size() > 0;
  if (has_jacobian_gradient) {
    CHECK(workspace.has_jacobians)
        << "a loss on the Jacobians needs WeightsAndJacobians()";
    CHECK_EQ(jacobian_gradient.rows(), bones);
    CHECK_EQ(jacobian_gradient.cols(), 3 * num_points);
  }
  // Gradients with respect to the unscaled logits o and their tangents do.
  Eigen::MatrixXd logit_gradient(bones, num_points);
  Eigen::MatrixXd logit_tangent_gradient;
  if (has_jacobian_gradient)
    logit_tangent_gradient.resize(bones, 3 * num_points);
  Eigen::VectorXd effective(bones);
  for (int n = 0; n < num_points; ++n) {
    const auto w = weights.col(n);
    effective = weight_gradient.col(n);
    if (has_jacobian_gradient) {
      // J_j = w .* u_j - w (w . u_j), u_j = scale do_j. Through u_j (the
      // softmax Jacobian is symmetric) and through w:
      //   dL/du_j = w .* G_j - w (w . G_j),
      //   dL/dw += G_j .* u_j - (w . u_j) G_j - (w . G_j) u_j.
      for (int j = 0; j < 3; ++j) {
        const auto u = workspace.logit_tangents.col(3 * n + j);
        const auto g = jacobian_gradient.col(3 * n + j);
        const double wu = w.dot(u);
        const double wg = w.dot(g);
        logit_tangent_gradient.col(3 * n + j) =
            scale * (w.cwiseProduct(g) - wg * w);
        effective += g.cwiseProduct(u) - wu * g - wg * u;
      }
    }
    // Softmax VJP: dL/dlogits = w .* (e - w . e), times the scale.
    logit_gradient.col(n) =
        scale * w.cwiseProduct((effective.array() - w.dot(effective)).matrix());
  }
  // The input tangents are the identity (constant): no gradient needed.
  mlp_.BackwardWithTangents(parameters,
                            workspace.mlp,
                            logit_gradient,
                            logit_tangent_gradient,
                            parameter_gradient,
                            point_gradient,
                            nullptr);
}

}  // namespace pina
