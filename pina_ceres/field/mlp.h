// A dense multilayer perceptron whose parameters live in one flat double array,
// so that the whole network (or each layer) can be a Ceres parameter block,
// and the NeRF positional encoding. Batched forward and backward passes are
// matrix-matrix products (points are columns).
//
// Layer l maps h_l (plus, at skip layers, the network input: [h_l, x] /
// sqrt(2), as in IGR/SNARF) to h_{l+1} = softplus_beta(W_l h_l + b_l); the last
// layer is linear. Parameter layout, layer by layer: W_l column-major (out x
// in), then b_l.
//
// Spatial derivatives (SDF normals, the Eikonal term, d(skinning weights)/dx)
// are forward-mode tangents carried through the network next to the values,
// and their "double backward" (the gradient of a loss on the spatial
// derivatives) is the reverse pass of that tangent computation; see
// ForwardWithTangents.
//
// Threads: a batch is split into NumThreads() (pina_ceres/util/parallel.h)
// chunks of points, each run through the whole network on one thread (Eigen
// does not nest its GEMM threads inside them); the parameter gradients of the
// chunks are summed at the end. That is one synchronisation per pass instead
// of one inside every GEMM. With one chunk, Eigen's own GEMM threading
// (Eigen::setNbThreads) applies.
#ifndef PINA_CERES_FIELD_MLP_H_
#define PINA_CERES_FIELD_MLP_H_

#include <Eigen/Core>
#include <cstdint>
#include <utility>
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
//
// With `spherical_quadrature` (equal hidden widths, 3 spatial inputs) the
// initialisation is deterministic and close to an exact sphere SDF instead: the
// first layer's rows are w unit directions u_i spread evenly over the sphere
// (Fibonacci lattice), so that (4 / w) sum_i relu(u_i . x) is a quadrature of
// |x| (the mean of relu(u . x) over the sphere is |x| / 4); the other hidden
// layers pass their input on (identity, sqrt(2) on a skip layer's h part);
// the last layer sums with weights 4 / w and a bias of -radius, corrected by
// the network's mean on the sphere (softplus adds up to log(2) / beta per
// unit). For 4 x 96 with beta = 100 the result is within 1e-2 of |x| - r for
// 0.1 <= |x| <= 1 (mlp_test.cc).
struct GeometricInit {
  double radius = 0.5;
  int spatial_dims = 3;
  bool spherical_quadrature = false;
};

// Arithmetic of a forward pass. kSingle: parameters, inputs and activations in
// float, the outputs cast back to double; about twice as fast (BENCHMARKS.md,
// "Network passes"), relative errors ~1e-6 (mlp_test.cc states the bound), no
// backward pass. For choices and starting points that a double-precision
// pass or refinement follows, never for residuals or derivatives that are
// checked.
enum class Precision { kDouble, kSingle };

class Mlp {
 public:
  struct Layer {
    int in = 0, out = 0;      // in includes the skip input where there is one.
    int weight_offset = 0;    // W (out x in, column-major) starts here.
    int bias_offset = 0;      // b (out) starts here.
    bool skip_input = false;  // Input is [h, x] / sqrt(2).
  };
  // What a forward pass keeps for the backward pass. Reused between calls of
  // the same batch size (no reallocation). Memory: for each hidden layer of
  // width w, w x (d + 2) doubles per point (d tangent directions; d = 0 for
  // Forward), e.g. 8 x 256 with d = 3: 82 kB per point, 1.3 GB for 16384
  // points; split larger batches. One workspace serves one pass at a time
  // (Backward writes its scratch into it).
  struct Workspace {
    struct Chunk {
      int begin = 0, size = 0;   // Columns [begin, begin + size).
      Eigen::MatrixXd inputs;    // input_dim x size.
      Eigen::MatrixXd tangents;  // tangent_rows x (d size), may be empty.
      // Per hidden layer: [h | dh] (width x (d + 1) size: h, then the
      // tangents point-major) and sigmoid(beta z) = softplus'(z) (width x
      // size).
      std::vector<Eigen::MatrixXd> activations;
      std::vector<Eigen::MatrixXd> sigmoids;
      Eigen::MatrixXd outputs;  // Last layer, output_dim x (d + 1) size.
      // Scratch of Backward, kept so that repeated calls do not reallocate:
      // the seed dL/d[y | dy], the two hidden-gradient buffers it alternates
      // between, and the chunk's share of each gradient.
      mutable Eigen::MatrixXd output_gradient, gradient[2], input_gradient,
          tangent_gradient;
      mutable Eigen::VectorXd parameter_gradient;
    };
    int num_points = 0;
    int num_directions = 0;  // d; 0 after Forward.
    int tangent_rows = 0;    // k.
    std::vector<Chunk> chunks;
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
  // when no backward pass follows, and must be with Precision::kSingle. A
  // pass without one keeps two layers' activations per thread between calls
  // (up to 64 MB) instead of allocating every layer's anew.
  void Forward(const double* parameters,
               const Eigen::MatrixXd& inputs,
               Eigen::MatrixXd* outputs,
               Workspace* workspace,
               Precision precision = Precision::kDouble) const;

  // Vector-Jacobian product of the last Forward() (or ForwardWithTangents(),
  // with zero gradient on the tangents): given dL/d(outputs) (output_dim x N),
  // adds dL/d(parameters) into `parameter_gradient` (num_parameters, may be
  // null) and writes dL/d(inputs) (input_dim x N) into `input_gradient` (may
  // be null).
  void Backward(const double* parameters,
                const Workspace& workspace,
                const Eigen::MatrixXd& output_gradient,
                double* parameter_gradient,
                Eigen::MatrixXd* input_gradient) const;

  // Forward pass that also carries the derivatives of every activation with
  // respect to d variables u (for example the 3 coordinates of a point).
  // input_tangents (k x d N, k <= input_dim): column n d + j is
  // d(inputs.col(n).head(k)) / d(u_j); the other input rows do not depend on
  // u. IdentityTangents(d, N) makes u the first d inputs. Writes outputs
  // (output_dim x N) and output_tangents (output_dim x d N, same point-major
  // layout: for output_dim = 1 its memory is the d x N gradient matrix).
  void ForwardWithTangents(const double* parameters,
                           const Eigen::MatrixXd& inputs,
                           const Eigen::MatrixXd& input_tangents,
                           int num_directions,
                           Eigen::MatrixXd* outputs,
                           Eigen::MatrixXd* output_tangents,
                           Workspace* workspace,
                           Precision precision = Precision::kDouble) const;

  // Reverse pass of the last ForwardWithTangents(): given dL/d(outputs)
  // (output_dim x N) and dL/d(output_tangents) (output_dim x d N; an empty
  // matrix means zero), adds dL/d(parameters) into `parameter_gradient` and
  // writes dL/d(inputs) (input_dim x N) and dL/d(input_tangents) (k x d N).
  // Every output may be null. The caller chains dL/d(input_tangents) through
  // its own input map (see PositionalEncoding::BackwardWithTangents); for
  // IdentityTangents it is not needed.
  void BackwardWithTangents(const double* parameters,
                            const Workspace& workspace,
                            const Eigen::MatrixXd& output_gradient,
                            const Eigen::MatrixXd& output_tangent_gradient,
                            double* parameter_gradient,
                            Eigen::MatrixXd* input_gradient,
                            Eigen::MatrixXd* input_tangent_gradient) const;

  // d x d N: the tangents of u = the first d inputs (identity per point).
  static Eigen::MatrixXd IdentityTangents(int num_directions, int num_points);

 private:
  void InitializeSphericalQuadrature(const GeometricInit& init,
                                     double* parameters) const;
  void ForwardChunk(const double* parameters,
                    int num_directions,
                    Workspace::Chunk* chunk,
                    Eigen::MatrixXd* output_block) const;
  // ForwardWithTangents without a workspace (outputs already sized).
  void ForwardWithoutWorkspace(const double* parameters,
                               const Eigen::MatrixXd& inputs,
                               const Eigen::MatrixXd& input_tangents,
                               int num_directions,
                               Precision precision,
                               Eigen::MatrixXd* outputs,
                               Eigen::MatrixXd* output_tangents) const;
  void BackwardChunk(const double* parameters,
                     int num_directions,
                     const Workspace::Chunk& chunk,
                     bool want_parameters,
                     bool want_inputs,
                     bool want_tangents) const;
  // [begin, size) of the chunks of a batch: NumThreads() chunks, but none
  // smaller than kMinPointsPerChunk (thinner blocks are not worth a thread).
  static std::vector<std::pair<int, int>> ChunkRanges(int num_points);
  static constexpr int kMinPointsPerChunk = 32;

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

  // Features and their derivatives with respect to x: tangents is
  // output_dim x (input_dim N), column n input_dim + j = d features / d x_j at
  // point n (the layout Mlp::ForwardWithTangents takes).
  void EncodeWithTangents(const Eigen::MatrixXd& x,
                          Eigen::MatrixXd* features,
                          Eigen::MatrixXd* tangents) const;
  // dL/dx from dL/d(features) and dL/d(tangents): the second term is the
  // gradient through the x-dependence of the tangents (second derivatives of
  // sin and cos).
  void BackwardWithTangents(const Eigen::MatrixXd& x,
                            const Eigen::MatrixXd& feature_gradient,
                            const Eigen::MatrixXd& tangent_gradient,
                            Eigen::MatrixXd* input_gradient) const;

 private:
  int input_dim_;
  int num_frequencies_;
};

}  // namespace pina

#endif  // PINA_CERES_FIELD_MLP_H_
