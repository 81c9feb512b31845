// The canonical shape network of PINA/SNARF: a signed distance function
// f_sdf(x_c, p) = MLP([PE(x_c), p_body / pi]) of a canonical point x_c and the
// 69 body-pose values p_body (the SMPL pose vector without its first 3 values,
// the global orientation), with its spatial gradient (canonical normals, the
// Eikonal term) and every vector-Jacobian product the losses need.
//
// Parameter layout: that of Mlp (mlp.h) with input [PE(x_c) (3 (1 + 2 L)
// rows), p_body / pi (69 rows, only with pose conditioning)]: layer by layer,
// W_l column-major (out x in), then b_l; a skip layer's W_l has the columns
// [hidden (width), PE (3 (1 + 2 L)), pose (69)].
#ifndef PINA_CERES_FIELD_SHAPE_NETWORK_H_
#define PINA_CERES_FIELD_SHAPE_NETWORK_H_

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "pina_ceres/field/mlp.h"

namespace pina {

// SMPL pose values that condition the shape network (72 minus the global
// orientation).
constexpr int kBodyPoseDim = 69;

struct ShapeNetworkOptions {
  // SNARF's 8 x 256 with the input skipped into layer 4 (the paper's
  // network; capacity was not measured here). Speed on this machine (Xeon
  // with AVX-512, 1 thread, 4096 points, bench/network_bench.cc), values +
  // parameter gradient / values + spatial gradient + double backward:
  //   8 x 256, skip 4:  73 us / 255 us per point,
  //   5 x 256, skip 3:  49 us / 157 us per point,
  //   4 x 128, skip 2:  15 us /  43 us per point;
  // two threads are up to 2x faster when both cores are free.
  // Not brace lists: GCC 12 with AVX-512 mis-handles constexpr initializer
  // lists of default member initialisers (-Wmaybe-uninitialized).
  std::vector<int> hidden_widths = std::vector<int>(8, 256);
  std::vector<int> skip_layers = std::vector<int>(1, 4);
  int num_frequencies = 6;  // Positional-encoding frequencies.
  bool pose_conditioning = true;
  double softplus_beta = 100.0;
};

class ShapeNetwork {
 public:
  // What a forward pass keeps for Backward().
  struct Workspace {
    Mlp::Workspace mlp;
    Eigen::MatrixXd points;  // 3 x N.
    int pose_columns = 0;    // 1 (one shared pose) or N; 0 without poses.
    bool has_gradients = false;
    // Scratch kept so that repeated calls do not reallocate.
    Eigen::MatrixXd features, tangents, inputs, output_tangents;
    mutable Eigen::MatrixXd input_gradient, tangent_gradient;  // Backward.
  };

  explicit ShapeNetwork(const ShapeNetworkOptions& options);

  const ShapeNetworkOptions& options() const { return options_; }
  const Mlp& mlp() const { return mlp_; }
  const PositionalEncoding& encoding() const { return encoding_; }
  int num_parameters() const { return mlp_.num_parameters(); }
  // Rows of the MLP input: positional features, then the pose.
  int input_dim() const { return mlp_.options().input_dim; }

  // IGR geometric initialisation (GeometricInit in mlp.h) on the raw x_c
  // inputs; positional-encoding and pose weights start at zero, so the initial
  // SDF does not depend on the pose. Random (IGR): a lumpy sphere, for 4 x 256,
  // radius 0.5, the slope along rays is 0.4 .. 1.25 and the zero crossing at
  // 0.35 .. 0.6. With `spherical_quadrature` (equal hidden widths; `seed`
  // unused): within 1e-2 of |x| - radius (mlp_test.cc).
  void InitializeGeometric(double radius,
                           uint64_t seed,
                           double* parameters,
                           bool spherical_quadrature = false) const;

  // points: canonical points, 3 x N. body_poses: 69 x N, or 69 x 1 for one
  // pose shared by all points (axis-angle, radians); ignored (may be empty)
  // without pose conditioning. values: 1 x N. `workspace` may be null, and
  // must be with Precision::kSingle (the MLP in float; mlp.h).
  void Values(const double* parameters,
              const Eigen::MatrixXd& points,
              const Eigen::MatrixXd& body_poses,
              Eigen::MatrixXd* values,
              Workspace* workspace,
              Precision precision = Precision::kDouble) const;

  // Values and spatial gradients df/dx_c (3 x N, the unnormalised canonical
  // normals), by forward-mode tangents through the positional encoding and the
  // MLP.
  void ValuesAndGradients(const double* parameters,
                          const Eigen::MatrixXd& points,
                          const Eigen::MatrixXd& body_poses,
                          Eigen::MatrixXd* values,
                          Eigen::MatrixXd* gradients,
                          Workspace* workspace) const;

  // Reverse pass of the last Values() or ValuesAndGradients(): given dL/df
  // (1 x N) and dL/d(df/dx_c) (3 x N; empty means zero, and must be empty
  // after Values()), adds dL/d(parameters) into `parameter_gradient` and
  // writes dL/dx_c (3 x N) and dL/d(body_poses) (the shape of the forward
  // pass's body_poses: 69 x 1 sums over the points). Outputs may be null.
  void Backward(const double* parameters,
                const Workspace& workspace,
                const Eigen::MatrixXd& value_gradient,
                const Eigen::MatrixXd& gradient_gradient,
                double* parameter_gradient,
                Eigen::MatrixXd* point_gradient,
                Eigen::MatrixXd* pose_gradient) const;

 private:
  // [PE(x_c); p / pi] (input_dim x N).
  // Fills workspace->inputs from workspace->features and the poses.
  void MakeInputs(const Eigen::MatrixXd& points,
                  const Eigen::MatrixXd& body_poses,
                  Workspace* workspace) const;

  ShapeNetworkOptions options_;
  PositionalEncoding encoding_;
  Mlp mlp_;
};

// Eikonal residuals |g| - 1 of spatial gradients g (3 x N): zero for a true
// SDF.
Eigen::VectorXd EikonalResidual(const Eigen::MatrixXd& gradients);
// dL/dg = dL/dr g / |g| (0 where g = 0) from dL/dr (N).
Eigen::MatrixXd EikonalResidualBackward(
    const Eigen::MatrixXd& gradients, const Eigen::VectorXd& residual_gradient);

}  // namespace pina

#endif  // PINA_CERES_FIELD_SHAPE_NETWORK_H_
