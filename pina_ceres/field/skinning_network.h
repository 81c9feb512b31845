// The canonical skinning-weight network of SNARF/PINA:
// w(x_c) = softmax(logit_scale MLP(x_c)) over the bones (24 SMPL joints), no
// positional encoding. Batched weights, their spatial Jacobians dw/dx_c (the
// implicit derivative of the deformed-point root uses dF/dx_c, which contains
// dw/dx_c), and the vector-Jacobian products for losses on both.
//
// Parameter layout: that of Mlp (mlp.h) with input x_c (3 rows) and output the
// num_bones logits before scaling.
#ifndef PINA_CERES_FIELD_SKINNING_NETWORK_H_
#define PINA_CERES_FIELD_SKINNING_NETWORK_H_

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "pina_ceres/field/mlp.h"

namespace pina {

struct SkinningNetworkOptions {
  std::vector<int> hidden_widths = {128, 128, 128, 128};
  std::vector<int> skip_layers;
  double softplus_beta = 100.0;
  double logit_scale = 20.0;  // SNARF: softmax(20 logits).
  int num_bones = 24;
};

class SkinningNetwork {
 public:
  // What a forward pass keeps for Backward().
  struct Workspace {
    Mlp::Workspace mlp;
    Eigen::MatrixXd weights;         // num_bones x N.
    Eigen::MatrixXd logit_tangents;  // d(scaled logits)/dx_c, bones x 3N.
    bool has_jacobians = false;
  };

  explicit SkinningNetwork(const SkinningNetworkOptions& options);

  const SkinningNetworkOptions& options() const { return options_; }
  const Mlp& mlp() const { return mlp_; }
  int num_parameters() const { return mlp_.num_parameters(); }
  int num_bones() const { return options_.num_bones; }

  // He initialisation of the hidden layers (Mlp::InitializeParameters), with
  // the last layer's weights divided by logit_scale so that the initial scaled
  // logits have unit scale: smooth initial weights rather than saturated
  // one-hot ones, which would leave the softmax without gradient. The
  // bootstrap loss (IMPLEMENTATION_NOTES "Networks") shapes them from there.
  void Initialize(uint64_t seed, double* parameters) const;

  // points: 3 x N canonical points; weights: num_bones x N (positive, columns
  // sum to 1). `workspace` may be null, and must be with Precision::kSingle
  // (the network pass in float, the softmax in double; mlp.h).
  void Weights(const double* parameters,
               const Eigen::MatrixXd& points,
               Eigen::MatrixXd* weights,
               Workspace* workspace,
               Precision precision = Precision::kDouble) const;

  // Weights and jacobians (num_bones x 3N): jacobians.block(0, 3 n, bones, 3)
  // is dw/dx_c at point n.
  void WeightsAndJacobians(const double* parameters,
                           const Eigen::MatrixXd& points,
                           Eigen::MatrixXd* weights,
                           Eigen::MatrixXd* jacobians,
                           Workspace* workspace,
                           Precision precision = Precision::kDouble) const;

  // Reverse pass of the last Weights() or WeightsAndJacobians(): given
  // dL/dw (bones x N) and dL/d(dw/dx_c) (bones x 3N, same layout as
  // jacobians; empty means zero, and must be empty after Weights()), adds
  // dL/d(parameters) into `parameter_gradient` and writes dL/dx_c (3 x N).
  // Outputs may be null.
  void Backward(const double* parameters,
                const Workspace& workspace,
                const Eigen::MatrixXd& weight_gradient,
                const Eigen::MatrixXd& jacobian_gradient,
                double* parameter_gradient,
                Eigen::MatrixXd* point_gradient) const;

 private:
  // Softmax of logit_scale * logits, per column, into workspace->weights.
  void Softmax(const Eigen::MatrixXd& logits, Workspace* workspace) const;

  SkinningNetworkOptions options_;
  Mlp mlp_;
};

}  // namespace pina

#endif  // PINA_CERES_FIELD_SKINNING_NETWORK_H_
