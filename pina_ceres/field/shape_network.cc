#include "pina_ceres/field/shape_network.h"

#include <glog/logging.h>

#include <cmath>

namespace pina {
namespace {

MlpOptions MakeMlpOptions(const ShapeNetworkOptions& options) {
  MlpOptions mlp;
  mlp.input_dim = 3 * (1 + 2 * options.num_frequencies) +
                  (options.pose_conditioning ? kBodyPoseDim : 0);
  mlp.output_dim = 1;
  mlp.hidden_widths = options.hidden_widths;
  mlp.skip_layers = options.skip_layers;
  mlp.softplus_beta = options.softplus_beta;
  return mlp;
}

}  // namespace

ShapeNetwork::ShapeNetwork(const ShapeNetworkOptions& options)
    : options_(options),
      encoding_(3, options.num_frequencies),
      mlp_(MakeMlpOptions(options)) {}

void ShapeNetwork::InitializeGeometric(double radius,
                                       uint64_t seed,
                                       double* parameters,
                                       bool spherical_quadrature) const {
  // PositionalEncoding keeps x first, so the spatial inputs are rows 0..2.
  mlp_.InitializeGeometric(
      GeometricInit{radius, 3, spherical_quadrature}, seed, parameters);
}

void ShapeNetwork::MakeInputs(const Eigen::MatrixXd& points,
                              const Eigen::MatrixXd& body_poses,
                              Workspace* workspace) const {
  const int num_points = static_cast<int>(points.cols());
  const int feature_rows = encoding_.output_dim();
  Eigen::MatrixXd* inputs = &workspace->inputs;
  inputs->resize(input_dim(), num_points);
  inputs->topRows(feature_rows) = workspace->features;
  workspace->pose_columns = 0;
  if (options_.pose_conditioning) {
    CHECK_EQ(body_poses.rows(), kBodyPoseDim);
    CHECK(body_poses.cols() == 1 || body_poses.cols() == num_points)
        << "body_poses must be 69 x 1 or 69 x N";
    if (body_poses.cols() == 1) {
      inputs->bottomRows(kBodyPoseDim) =
          (body_poses / M_PI).replicate(1, num_points);
    } else {
      inputs->bottomRows(kBodyPoseDim) = body_poses / M_PI;
    }
    workspace->pose_columns = static_cast<int>(body_poses.cols());
  }
  workspace->points = points;
}

void ShapeNetwork::Values(const double* parameters,
                          const Eigen::MatrixXd& points,
                          const Eigen::MatrixXd& body_poses,
                          Eigen::MatrixXd* values,
                          Workspace* workspace,
                          Precision precision) const {
  CHECK_EQ(points.rows(), 3);
  Workspace local;
  Workspace* ws = workspace != nullptr ? workspace : &local;
  encoding_.Encode(points, &ws->features);
  MakeInputs(points, body_poses, ws);
  ws->has_gradients = false;
  mlp_.Forward(parameters,
               ws->inputs,
               values,
               workspace != nullptr ? &ws->mlp : nullptr,
               precision);
}

void ShapeNetwork::ValuesAndGradients(const double* parameters,
                                      const Eigen::MatrixXd& points,
                                      const Eigen::MatrixXd& body_poses,
                                      Eigen::MatrixXd* values,
                                      Eigen::MatrixXd* gradients,
                                      Workspace* workspace) const {
  CHECK_EQ(points.rows(), 3);
  const int num_points = static_cast<int>(points.cols());
  Workspace local;
  Workspace* ws = workspace != nullptr ? workspace : &local;
  encoding_.EncodeWithTangents(points, &ws->features, &ws->tangents);
  MakeInputs(points, body_poses, ws);
  ws->has_gradients = true;
  // Output tangents 1 x 3N, point-major: the memory of the 3 x N gradients.
  mlp_.ForwardWithTangents(parameters,
                           ws->inputs,
                           ws->tangents,
                           3,
                           values,
                           &ws->output_tangents,
                           workspace != nullptr ? &ws->mlp : nullptr);
  *gradients = Eigen::Map<const Eigen::MatrixXd>(
      ws->output_tangents.data(), 3, num_points);
}

void ShapeNetwork::Backward(const double* parameters,
                            const Workspace& workspace,
                            const Eigen::MatrixXd& value_gradient,
                            const Eigen::MatrixXd& gradient_gradient,
                            double* parameter_gradient,
                            Eigen::MatrixXd* point_gradient,
                            Eigen::MatrixXd* pose_gradient) const {
  const int num_points = static_cast<int>(workspace.points.cols());
  CHECK_EQ(value_gradient.rows(), 1);
  CHECK_EQ(value_gradient.cols(), num_points);
  const bool has_gradient_gradient = gradient_gradient.size() > 0;
  if (has_gradient_gradient) {
    CHECK(workspace.has_gradients)
        << "a loss on the gradients needs ValuesAndGradients()";
    CHECK_EQ(gradient_gradient.rows(), 3);
    CHECK_EQ(gradient_gradient.cols(), num_points);
  }
  const bool want_inputs =
      point_gradient != nullptr || pose_gradient != nullptr;
  Eigen::MatrixXd& input_gradient = workspace.input_gradient;
  Eigen::MatrixXd& tangent_gradient = workspace.tangent_gradient;
  if (has_gradient_gradient) {
    // 3 x N is the memory of the 1 x 3N point-major output tangents.
    const Eigen::MatrixXd output_tangent_gradient =
        Eigen::Map<const Eigen::MatrixXd>(
            gradient_gradient.data(), 1, 3 * num_points);
    mlp_.BackwardWithTangents(
        parameters,
        workspace.mlp,
        value_gradient,
        output_tangent_gradient,
        parameter_gradient,
        want_inputs ? &input_gradient : nullptr,
        point_gradient != nullptr ? &tangent_gradient : nullptr);
  } else {
    mlp_.Backward(parameters,
                  workspace.mlp,
                  value_gradient,
                  parameter_gradient,
                  want_inputs ? &input_gradient : nullptr);
  }
  const int feature_rows = encoding_.output_dim();
  if (point_gradient != nullptr) {
    if (has_gradient_gradient) {
      encoding_.BackwardWithTangents(workspace.points,
                                     input_gradient.topRows(feature_rows),
                                     tangent_gradient,
                                     point_gradient);
    } else {
      encoding_.Backward(workspace.points,
                         input_gradient.topRows(feature_rows),
                         point_gradient);
    }
  }
  if (pose_gradient != nullptr) {
    if (workspace.pose_columns == 0) {
      pose_gradient->resize(0, 0);
    } else if (workspace.pose_columns == 1) {
      *pose_gradient =
          input_gradient.bottomRows(kBodyPoseDim).rowwise().sum() / M_PI;
    } else {
      *pose_gradient = input_gradient.bottomRows(kBodyPoseDim) / M_PI;
    }
  }
}

Eigen::VectorXd EikonalResidual(const Eigen::MatrixXd& gradients) {
  CHECK_EQ(gradients.rows(), 3);
  return gradients.colwise().norm().transpose().array() - 1.0;
}

Eigen::MatrixXd EikonalResidualBackward(
    const Eigen::MatrixXd& gradients,
    const Eigen::VectorXd& residual_gradient) {
  CHECK_EQ(gradients.rows(), 3);
  CHECK_EQ(residual_gradient.size(), gradients.cols());
  Eigen::MatrixXd result(3, gradients.cols());
  for (int n = 0; n < gradients.cols(); ++n) {
    const double norm = gradients.col(n).norm();
    // |g| is not differentiable at 0; 0 is a subgradient.
    const double scale = norm > 0.0 ? residual_gradient[n] / norm : 0.0;
    result.col(n) = scale * gradients.col(n);
  }
  return result;
}

}  // namespace pina
