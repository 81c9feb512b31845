// A dense multilayer perceptron whose parameters live in one flat double array,
// so that the whole network (or each layer) can be a Ceres parameter block.
// Batched forward and backward passes are matrix-matrix products (points are
// columns).
//
// Layer l maps h_l (plus, at skip layers, the network input: [h_l, x] /
// sqrt(2), as in IGR/SNARF) to h_{l+1} = softplus_beta(W_l h_l + b_l); the last
// layer is linear. Parameter layout, layer by layer: W_l column-major (out x
// in), then b_l.
#ifndef PINA_CERES_FIELD_MLP_H_
#define PINA_CERES_FIELD_MLP_H_

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace pina {

struct MlpOptions {
  int input_dim = 3;
  int output_dim = 1;
  std::vector<int> hidden_widths = {256, 256, 256, 256};
  // Layers (0-based, 1 .. num_layers - 1) whose input is [h, x] / sqrt(2).
  std::vector<int> skip_layers;
  double softplus_beta = 100.0;
};

// Geometric initialisation (IGR, Atzmon & Lipman) of an SDF network: hidden
// weights N(0, sqrt(2 / out)), last layer N(sqrt(pi / in), 1e-4) with bias
// -radius, so that the network starts close to the SDF of a sphere of `radius`
// around the origin. Weights on the first `spatial_dims` inputs only
// (positional-encoding and conditioning inputs start at zero), as in IGR's
// multi-resolution variant.
struct GeometricInit {
  double radius = 0.5;
  int spatial_dims = 3;
};

class Mlp {
 public:
  struct Layer {
    int in = 0, out = 0;      // in includes the skip input where there is one.
    int weight_offset = 0;    // W (out x in, column-major) starts here.
    int bias_offset = 0;      // b (out) starts here.
    bool skip_input = false;  // Input is [h, x] / sqrt(2).
  };
  // Activations kept by Forward() for Backward().
  struct Workspace {
    std::vector<Eigen::MatrixXd>
        layer_inputs;  // Input of each layer (after skip concat).
    std::vector<Eigen::MatrixXd>
        pre_activations;  // W h + b of each hidden layer.
  };

  explicit Mlp(const MlpOptions& options);

  const MlpOptions& options() const { return options_; }
  const std::vector<Layer>& layers() const { return layers_; }
  int num_parameters() const { return num_parameters_; }

  // Default initialisation: W ~ N(0, sqrt(2 / in)) (He), b = 0.
  void InitializeParameters(uint64_t seed, double* parameters) const;
  void InitializeGeometric(const GeometricInit& init,
                           uint64_t seed,
                           double* parameters) const;

  // inputs: input_dim x N; outputs: output_dim x N. `workspace` may be null
  // when no backward pass follows.
  void Forward(const double* parameters,
               const Eigen::MatrixXd& inputs,
               Eigen::MatrixXd* outputs,
               Workspace* workspace) const;

  // Vector-Jacobian product of the last Forward(): given dL/d(outputs)
  // (output_dim x N), adds dL/d(parameters) into `parameter_gradient`
  // (num_parameters, may be null) and writes dL/d(inputs) (input_dim x N) into
  // `input_gradient` (may be null).
  void Backward(const double* parameters,
                const Workspace& workspace,
                const Eigen::MatrixXd& output_gradient,
                double* parameter_gradient,
                Eigen::MatrixXd* input_gradient) const;

 private:
  MlpOptions options_;
  std::vector<Layer> layers_;
  int num_parameters_ = 0;
};

// NeRF positional encoding with the input kept: [x, sin(2^k x), cos(2^k x)], k
// = 0..L-1, per coordinate. 0 frequencies is the identity.
class PositionalEncoding {
 public:
  PositionalEncoding(int input_dim, int num_frequencies);

  int input_dim() const { return input_dim_; }
  int output_dim() const { return input_dim_ * (1 + 2 * num_frequencies_); }

  // x: input_dim x N -> features: output_dim x N.
  void Encode(const Eigen::MatrixXd& x, Eigen::MatrixXd* features) const;
  // dL/dx (input_dim x N) from dL/d(features) at x.
  void Backward(const Eigen::MatrixXd& x,
                const Eigen::MatrixXd& feature_gradient,
                Eigen::MatrixXd* input_gradient) const;

 private:
  int input_dim_;
  int num_frequencies_;
};

}  // namespace pina

#endif  // PINA_CERES_FIELD_MLP_H_
