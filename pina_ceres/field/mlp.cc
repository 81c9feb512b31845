#include "pina_ceres/field/mlp.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <random>

namespace pina {
namespace {

const double kInverseSqrt2 = 1.0 / std::sqrt(2.0);

// softplus_beta(z) = log(1 + exp(beta z)) / beta, computed without overflow.
double Softplus(double z, double beta) {
  const double bz = beta * z;
  return bz > 20.0 ? z : std::log1p(std::exp(bz)) / beta;
}

// d softplus / dz = sigmoid(beta z).
double SoftplusDerivative(double z, double beta) {
  const double bz = beta * z;
  return bz >= 0 ? 1.0 / (1.0 + std::exp(-bz))
                 : std::exp(bz) / (1.0 + std::exp(bz));
}

}  // namespace

Mlp::Mlp(const MlpOptions& options) : options_(options) {
  CHECK_GT(options.input_dim, 0);
  CHECK_GT(options.output_dim, 0);
  CHECK_GT(options.softplus_beta, 0.0);
  const int num_layers = static_cast<int>(options.hidden_widths.size()) + 1;
  for (int skip : options.skip_layers) {
    CHECK(skip >= 1 && skip < num_layers)
        << "skip layer " << skip << " out of range";
  }
  int previous_width = options.input_dim;
  for (int l = 0; l < num_layers; ++l) {
    Layer layer;
    layer.skip_input =
        std::find(options.skip_layers.begin(), options.skip_layers.end(), l) !=
        options.skip_layers.end();
    layer.in = previous_width + (layer.skip_input ? options.input_dim : 0);
    layer.out =
        l + 1 < num_layers ? options.hidden_widths[l] : options.output_dim;
    CHECK_GT(layer.out, 0);
    layer.weight_offset = num_parameters_;
    layer.bias_offset = num_parameters_ + layer.in * layer.out;
    num_parameters_ = layer.bias_offset + layer.out;
    layers_.push_back(layer);
    previous_width = layer.out;
  }
}

void Mlp::InitializeParameters(uint64_t seed, double* parameters) const {
  std::mt19937_64 random(seed);
  for (const Layer& layer : layers_) {
    std::normal_distribution<double> weight(0.0, std::sqrt(2.0 / layer.in));
    for (int i = 0; i < layer.in * layer.out; ++i) {
      parameters[layer.weight_offset + i] = weight(random);
    }
    for (int i = 0; i < layer.out; ++i) parameters[layer.bias_offset + i] = 0.0;
  }
}

void Mlp::InitializeGeometric(const GeometricInit& init,
                              uint64_t seed,
                              double* parameters) const {
  CHECK_GT(init.spatial_dims, 0);
  CHECK_LE(init.spatial_dims, options_.input_dim);
  std::mt19937_64 random(seed);
  const int num_layers = static_cast<int>(layers_.size());
  for (int l = 0; l < num_layers; ++l) {
    const Layer& layer = layers_[l];
    Eigen::Map<Eigen::MatrixXd> weights(
        parameters + layer.weight_offset, layer.out, layer.in);
    Eigen::Map<Eigen::VectorXd> bias(parameters + layer.bias_offset, layer.out);
    if (l + 1 == num_layers) {
      std::normal_distribution<double> weight(std::sqrt(M_PI / layer.in), 1e-4);
      for (int i = 0; i < weights.size(); ++i)
        weights.data()[i] = weight(random);
      bias.setConstant(-init.radius);
      continue;
    }
    std::normal_distribution<double> weight(0.0, std::sqrt(2.0 / layer.out));
    for (int i = 0; i < weights.size(); ++i) weights.data()[i] = weight(random);
    bias.setZero();
    const int non_spatial = options_.input_dim - init.spatial_dims;
    if (l == 0) {
      weights.rightCols(non_spatial).setZero();
    } else if (layer.skip_input) {
      weights.rightCols(non_spatial).setZero();
    }
  }
}

void Mlp::Forward(const double* parameters,
                  const Eigen::MatrixXd& inputs,
                  Eigen::MatrixXd* outputs,
                  Workspace* workspace) const {
  CHECK_EQ(inputs.rows(), options_.input_dim);
  const int num_layers = static_cast<int>(layers_.size());
  const double beta = options_.softplus_beta;
  if (workspace != nullptr) {
    workspace->layer_inputs.resize(num_layers);
    workspace->pre_activations.resize(num_layers - 1);
  }
  Eigen::MatrixXd hidden = inputs;
  Eigen::MatrixXd layer_input;
  for (int l = 0; l < num_layers; ++l) {
    const Layer& layer = layers_[l];
    if (layer.skip_input) {
      layer_input.resize(layer.in, inputs.cols());
      layer_input.topRows(hidden.rows()) = hidden * kInverseSqrt2;
      layer_input.bottomRows(inputs.rows()) = inputs * kInverseSqrt2;
    } else {
      layer_input.swap(hidden);
    }
    const Eigen::Map<const Eigen::MatrixXd> weights(
        parameters + layer.weight_offset, layer.out, layer.in);
    const Eigen::Map<const Eigen::VectorXd> bias(parameters + layer.bias_offset,
                                                 layer.out);
    Eigen::MatrixXd pre_activation = weights * layer_input;
    pre_activation.colwise() += bias;
    if (l + 1 == num_layers) {
      *outputs = std::move(pre_activation);
    } else {
      hidden = pre_activation.unaryExpr(
          [beta](double z) { return Softplus(z, beta); });
      if (workspace != nullptr)
        workspace->pre_activations[l] = std::move(pre_activation);
    }
    if (workspace != nullptr)
      workspace->layer_inputs[l] = std::move(layer_input);
  }
}

void Mlp::Backward(const double* parameters,
                   const Workspace& workspace,
                   const Eigen::MatrixXd& output_gradient,
                   double* parameter_gradient,
                   Eigen::MatrixXd* input_gradient) const {
  const int num_layers = static_cast<int>(layers_.size());
  CHECK_EQ(static_cast<int>(workspace.layer_inputs.size()), num_layers)
      << "Backward() needs the workspace of a Forward() call";
  CHECK_EQ(output_gradient.rows(), options_.output_dim);
  const int num_points = static_cast<int>(output_gradient.cols());
  const double beta = options_.softplus_beta;
  Eigen::MatrixXd input_gradient_sum =
      Eigen::MatrixXd::Zero(options_.input_dim, num_points);
  Eigen::MatrixXd gradient = output_gradient;  // dL/d(layer output).
  for (int l = num_layers - 1; l >= 0; --l) {
    const Layer& layer = layers_[l];
    if (l + 1 < num_layers) {
      // dL/dz = dL/dh * softplus'(z).
      gradient.array() *= workspace.pre_activations[l]
                              .unaryExpr([beta](double z) {
                                return SoftplusDerivative(z, beta);
                              })
                              .array();
    }
    const Eigen::MatrixXd& layer_input = workspace.layer_inputs[l];
    if (parameter_gradient != nullptr) {
      Eigen::Map<Eigen::MatrixXd> weight_gradient(
          parameter_gradient + layer.weight_offset, layer.out, layer.in);
      Eigen::Map<Eigen::VectorXd> bias_gradient(
          parameter_gradient + layer.bias_offset, layer.out);
      weight_gradient.noalias() += gradient * layer_input.transpose();
      bias_gradient += gradient.rowwise().sum();
    }
    if (l == 0 && input_gradient == nullptr) break;
    const Eigen::Map<const Eigen::MatrixXd> weights(
        parameters + layer.weight_offset, layer.out, layer.in);
    Eigen::MatrixXd layer_input_gradient = weights.transpose() * gradient;
    if (layer.skip_input) {
      const int hidden_rows = layer.in - options_.input_dim;
      input_gradient_sum +=
          layer_input_gradient.bottomRows(options_.input_dim) * kInverseSqrt2;
      gradient = layer_input_gradient.topRows(hidden_rows) * kInverseSqrt2;
    } else {
      gradient = std::move(layer_input_gradient);
    }
  }
  if (input_gradient != nullptr)
    *input_gradient = input_gradient_sum + gradient;
}

PositionalEncoding::PositionalEncoding(int input_dim, int num_frequencies)
    : input_dim_(input_dim), num_frequencies_(num_frequencies) {
  CHECK_GT(input_dim, 0);
  CHECK_GE(num_frequencies, 0);
}

void PositionalEncoding::Encode(const Eigen::MatrixXd& x,
                                Eigen::MatrixXd* features) const {
  CHECK_EQ(x.rows(), input_dim_);
  features->resize(output_dim(), x.cols());
  features->topRows(input_dim_) = x;
  for (int k = 0; k < num_frequencies_; ++k) {
    const double frequency = std::ldexp(1.0, k);
    const int row = input_dim_ * (1 + 2 * k);
    features->middleRows(row, input_dim_) =
        (frequency * x).array().sin().matrix();
    features->middleRows(row + input_dim_, input_dim_) =
        (frequency * x).array().cos().matrix();
  }
}

void PositionalEncoding::Backward(const Eigen::MatrixXd& x,
                                  const Eigen::MatrixXd& feature_gradient,
                                  Eigen::MatrixXd* input_gradient) const {
  CHECK_EQ(feature_gradient.rows(), output_dim());
  *input_gradient = feature_gradient.topRows(input_dim_);
  for (int k = 0; k < num_frequencies_; ++k) {
    const double frequency = std::ldexp(1.0, k);
    const int row = input_dim_ * (1 + 2 * k);
    const Eigen::ArrayXXd phase = frequency * x.array();
    input_gradient->array() +=
        frequency *
        (feature_gradient.middleRows(row, input_dim_).array() * phase.cos() -
         feature_gradient.middleRows(row + input_dim_, input_dim_).array() *
             phase.sin());
  }
}

}  // namespace pina
