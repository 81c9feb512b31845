#include "pina_ceres/field/mlp.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <utility>

#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

const double kInverseSqrt2 = 1.0 / std::sqrt(2.0);

template <typename Scalar>
using MatrixX = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;

// Runs body(c) for the chunks c = 0 .. num_chunks - 1, one thread each. One
// chunk runs on the calling thread, so that Eigen's own GEMM threading
// applies.
template <typename Body>
void RunChunks(int num_chunks, const Body& body) {
  if (num_chunks == 1) {
    body(0);
  } else if (num_chunks > 1) {
    ParallelFor(0, num_chunks, body);
  }
}

// [z | dz] -> [softplus(z) | softplus'(z) dz] in place, and
// sigmoids = softplus'(z) = sigmoid(beta z). z is out x n, dz out x d n
// (point-major). Vectorised Eigen exp/log; even so this is ~15% of the time of
// a values + parameter-gradient pass of the 8 x 256 shape network (perf), the
// 256 x N blocks being larger than the caches. Skipping exp/log where
// beta |z| > 36 (softplus = max(z, 0) to rounding) does not pay: measured in
// stage-1 pretraining (64 x 3 skinning network), only 45% of the elements
// and 2-4% of the 8-element blocks are that far from the kink, and the
// per-block test made the pass slower.
template <typename Matrix>
void ApplySoftplus(double beta, int n, int d, Matrix* z, Matrix* sigmoids) {
  using Scalar = typename Matrix::Scalar;
  const Scalar b = static_cast<Scalar>(beta);
  const Scalar one = 1;
  auto values = z->leftCols(n).array();
  // exp(-beta z) overflows to +inf (or Eigen's clamp) for very negative z,
  // which correctly gives a sigmoid of 0.
  sigmoids->resize(z->rows(), n);
  sigmoids->array() = (one + (-b * values).exp()).inverse();
  // softplus(z) = max(z, 0) + log(1 + exp(-beta |z|)) / beta (no overflow),
  // and 1 + exp(-beta |z|) = 1 / max(s, 1 - s): one exp per element instead
  // of two (30% faster), absolute error ~1e-17 / beta.
  const auto all_sigmoids = sigmoids->array();
  values =
      values.max(Scalar(0)) - all_sigmoids.max(one - all_sigmoids).log() / b;
  if (d == 0) return;
  for (int i = 0; i < n; ++i) {
    const auto s = sigmoids->col(i).array();
    for (int j = 0; j < d; ++j) z->col(n + i * d + j).array() *= s;
  }
}

// The layers of a forward pass over one chunk of points in precision Scalar:
// inputs (input_dim x n) and, for d > 0, tangents (k x d n) give the
// pre-activations [z | dz] of every layer, turned into [h | dh] in place in
// the hidden layers' activations (with their sigmoids) and output_block (the
// last layer). With keep_all, activations[l] and sigmoids[l] are layer l's
// (what Backward needs); without, two activations and one sigmoid buffer
// alternate (a pass without a backward: less memory to fill).
template <typename Scalar>
void ForwardLayers(const std::vector<Mlp::Layer>& layers,
                   const MlpOptions& options,
                   const Scalar* parameters,
                   int d,
                   const MatrixX<Scalar>& inputs,
                   const MatrixX<Scalar>& tangents,
                   bool keep_all,
                   std::vector<MatrixX<Scalar>>* activations,
                   std::vector<MatrixX<Scalar>>* sigmoids,
                   MatrixX<Scalar>* output_block) {
  const int num_layers = static_cast<int>(layers.size());
  const int input_dim = options.input_dim;
  const int n = static_cast<int>(inputs.cols());
  const int dn = d * n;
  const int k = d > 0 ? static_cast<int>(tangents.rows()) : 0;
  const Scalar inverse_sqrt2 = static_cast<Scalar>(kInverseSqrt2);
  activations->resize(keep_all ? num_layers - 1 : 2);
  sigmoids->resize(keep_all ? num_layers - 1 : 1);
  const auto activation = [&](int l) -> MatrixX<Scalar>& {
    return (*activations)[keep_all ? l : l % 2];
  };
  for (int l = 0; l < num_layers; ++l) {
    const Mlp::Layer& layer = layers[l];
    const Eigen::Map<const MatrixX<Scalar>> weights(
        parameters + layer.weight_offset, layer.out, layer.in);
    const Eigen::Map<const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>> bias(
        parameters + layer.bias_offset, layer.out);
    // Pre-activations [z | dz], turned into [h | dh] in place below.
    MatrixX<Scalar>& z = l + 1 < num_layers ? activation(l) : *output_block;
    z.resize(layer.out, n + dn);
    if (l == 0) {
      z.leftCols(n).noalias() = weights * inputs;
      if (d > 0) {
        z.rightCols(dn).noalias() = weights.leftCols(k) * tangents;
      }
    } else {
      const MatrixX<Scalar>& previous = activation(l - 1);
      if (!layer.skip_input) {
        z.noalias() = weights * previous;
      } else {
        // [h, x] / sqrt(2) without building the concatenation.
        const int hidden_rows = layer.in - input_dim;
        z.noalias() =
            inverse_sqrt2 * (weights.leftCols(hidden_rows) * previous);
        z.leftCols(n).noalias() +=
            inverse_sqrt2 * (weights.rightCols(input_dim) * inputs);
        if (d > 0) {
          z.rightCols(dn).noalias() +=
              inverse_sqrt2 * (weights.middleCols(hidden_rows, k) * tangents);
        }
      }
    }
    z.leftCols(n).colwise() += bias;
    if (l + 1 < num_layers) {
      ApplySoftplus(
          options.softplus_beta, n, d, &z, &(*sigmoids)[keep_all ? l : 0]);
    }
  }
}

// Scratch larger than this is released after the pass rather than kept.
constexpr size_t kMaxKeptScratchBytes = size_t{64} << 20;

// A forward pass without a backward (Forward* with a null workspace) in
// precision Scalar over the chunk `ranges` of the batch: each thread keeps its
// buffers (two alternating activations, one sigmoid buffer) between passes.
// Fresh buffers of a batch's size come from mmap, and filling their pages
// cost several times the arithmetic (BENCHMARKS.md, "Network passes").
template <typename Scalar>
void ForwardWithScratch(const std::vector<Mlp::Layer>& layers,
                        const MlpOptions& options,
                        const Scalar* parameters,
                        const std::vector<std::pair<int, int>>& ranges,
                        const Eigen::MatrixXd& inputs,
                        const Eigen::MatrixXd& input_tangents,
                        int d,
                        Eigen::MatrixXd* outputs,
                        Eigen::MatrixXd* output_tangents) {
  RunChunks(static_cast<int>(ranges.size()), [&](int64_t c) {
    const int begin = ranges[c].first, n = ranges[c].second;
    struct Scratch {
      MatrixX<Scalar> inputs, tangents, output_block;
      std::vector<MatrixX<Scalar>> activations, sigmoids;

      size_t bytes() const {
        Eigen::Index size =
            inputs.size() + tangents.size() + output_block.size();
        for (const auto& m : activations) size += m.size();
        for (const auto& m : sigmoids) size += m.size();
        return static_cast<size_t>(size) * sizeof(Scalar);
      }
    };
    thread_local Scratch scratch;
    scratch.inputs = inputs.middleCols(begin, n).template cast<Scalar>();
    if (d > 0) {
      scratch.tangents =
          input_tangents.middleCols(static_cast<Eigen::Index>(d) * begin, d * n)
              .template cast<Scalar>();
    }
    ForwardLayers(layers,
                  options,
                  parameters,
                  d,
                  scratch.inputs,
                  scratch.tangents,
                  /*keep_all=*/false,
                  &scratch.activations,
                  &scratch.sigmoids,
                  &scratch.output_block);
    outputs->middleCols(begin, n) =
        scratch.output_block.leftCols(n).template cast<double>();
    if (output_tangents != nullptr && d > 0) {
      output_tangents->middleCols(static_cast<Eigen::Index>(d) * begin, d * n) =
          scratch.output_block.rightCols(d * n).template cast<double>();
    }
    if (scratch.bytes() > kMaxKeptScratchBytes) scratch = Scratch();
  });
}

// Reverse of ApplySoftplus: gradient = dL/d[h | dh] -> dL/d[z | dz], with
// activations = [h | dh] and sigmoids s of the forward pass. For
// dh_j = s(z) dz_j and s'(z) = beta s (1 - s):
//   dL/dz = s dL/dh + beta (1 - s) sum_j dh_j dL/d(dh_j),
//   dL/d(dz_j) = s dL/d(dh_j).
// d is the number of tangent columns per point that `gradient` carries (0: the
// values-only pass, even when the forward pass had tangents).
void SoftplusBackward(double beta,
                      int n,
                      int d,
                      const Eigen::MatrixXd& activations,
                      const Eigen::MatrixXd& sigmoids,
                      Eigen::MatrixXd* gradient) {
  if (d == 0) {
    gradient->leftCols(n).array() *= sigmoids.array();
    return;
  }
  const int forward_n = static_cast<int>(sigmoids.cols());
  CHECK_EQ(forward_n, n);
  Eigen::ArrayXd second_order(gradient->rows());
  for (int i = 0; i < n; ++i) {
    const auto s = sigmoids.col(i).array();
    second_order.setZero();
    for (int j = 0; j < d; ++j) {
      const int column = n + i * d + j;
      second_order +=
          activations.col(column).array() * gradient->col(column).array();
      gradient->col(column).array() *= s;
    }
    gradient->col(i).array() =
        s * gradient->col(i).array() + beta * (1.0 - s) * second_order;
  }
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

namespace {

// n unit vectors spread evenly over the sphere (Fibonacci lattice), 3 x n.
Eigen::Matrix3Xd FibonacciSphere(int n) {
  Eigen::Matrix3Xd directions(3, n);
  const double golden_angle = M_PI * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / n;
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    const double phi = golden_angle * i;
    directions.col(i) << r * std::cos(phi), r * std::sin(phi), z;
  }
  return directions;
}

}  // namespace

void Mlp::InitializeSphericalQuadrature(const GeometricInit& init,
                                        double* parameters) const {
  CHECK_EQ(init.spatial_dims, 3) << "the quadrature is over directions in 3D";
  CHECK_EQ(options_.output_dim, 1);
  const int width = options_.hidden_widths.front();
  for (int w : options_.hidden_widths) {
    CHECK_EQ(w, width) << "spherical_quadrature needs equal hidden widths";
  }
  const int num_layers = static_cast<int>(layers_.size());
  for (int l = 0; l < num_layers; ++l) {
    const Layer& layer = layers_[l];
    Eigen::Map<Eigen::MatrixXd> weights(
        parameters + layer.weight_offset, layer.out, layer.in);
    Eigen::Map<Eigen::VectorXd> bias(parameters + layer.bias_offset, layer.out);
    weights.setZero();
    bias.setZero();
    if (l == 0) {
      weights.leftCols(3) = FibonacciSphere(width).transpose();
    } else if (l + 1 < num_layers) {
      // The skip input is [h, x] / sqrt(2).
      const double scale = layer.skip_input ? std::sqrt(2.0) : 1.0;
      weights.leftCols(width).diagonal().setConstant(scale);
    } else {
      weights.setConstant(4.0 / width);
      bias.setConstant(-init.radius);
    }
  }
  // Softplus lifts every unit by up to log(2) / beta: move the zero level set
  // back onto the sphere by the network's mean there (inputs other than x have
  // zero weights, so zero is as good as any value for them).
  const Eigen::Matrix3Xd sphere = init.radius * FibonacciSphere(2000);
  Eigen::MatrixXd inputs = Eigen::MatrixXd::Zero(options_.input_dim, 2000);
  inputs.topRows(3) = sphere;
  Eigen::MatrixXd values;
  Forward(parameters, inputs, &values, nullptr);
  parameters[layers_.back().bias_offset] -= values.mean();
}

void Mlp::InitializeGeometric(const GeometricInit& init,
                              uint64_t seed,
                              double* parameters) const {
  CHECK_GT(init.spatial_dims, 0);
  CHECK_LE(init.spatial_dims, options_.input_dim);
  if (init.spherical_quadrature) {
    InitializeSphericalQuadrature(init, parameters);
    return;
  }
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
                  Workspace* workspace,
                  Precision precision) const {
  ForwardWithTangents(parameters,
                      inputs,
                      Eigen::MatrixXd(),
                      0,
                      outputs,
                      nullptr,
                      workspace,
                      precision);
}

void Mlp::Backward(const double* parameters,
                   const Workspace& workspace,
                   const Eigen::MatrixXd& output_gradient,
                   double* parameter_gradient,
                   Eigen::MatrixXd* input_gradient) const {
  BackwardWithTangents(parameters,
                       workspace,
                       output_gradient,
                       Eigen::MatrixXd(),
                       parameter_gradient,
                       input_gradient,
                       nullptr);
}

Eigen::MatrixXd Mlp::IdentityTangents(int num_directions, int num_points) {
  CHECK_GT(num_directions, 0);
  Eigen::MatrixXd tangents =
      Eigen::MatrixXd::Zero(num_directions, num_directions * num_points);
  for (int n = 0; n < num_points; ++n) {
    for (int j = 0; j < num_directions; ++j) {
      tangents(j, n * num_directions + j) = 1.0;
    }
  }
  return tangents;
}

void Mlp::ForwardWithTangents(const double* parameters,
                              const Eigen::MatrixXd& inputs,
                              const Eigen::MatrixXd& input_tangents,
                              int num_directions,
                              Eigen::MatrixXd* outputs,
                              Eigen::MatrixXd* output_tangents,
                              Workspace* workspace,
                              Precision precision) const {
  CHECK_EQ(inputs.rows(), options_.input_dim);
  CHECK_GE(num_directions, 0);
  const int num_points = static_cast<int>(inputs.cols());
  const int d = num_directions;
  if (d > 0) {
    CHECK_GE(input_tangents.rows(), 1);
    CHECK_LE(input_tangents.rows(), options_.input_dim);
    CHECK_EQ(input_tangents.cols(), static_cast<Eigen::Index>(d) * num_points);
  } else {
    CHECK_EQ(input_tangents.size(), 0);
  }
  if (workspace == nullptr) {
    outputs->resize(options_.output_dim, num_points);
    if (output_tangents != nullptr) {
      output_tangents->resize(options_.output_dim,
                              static_cast<Eigen::Index>(d) * num_points);
    }
    ForwardWithoutWorkspace(parameters,
                            inputs,
                            input_tangents,
                            d,
                            precision,
                            outputs,
                            output_tangents);
    return;
  }
  CHECK(precision == Precision::kDouble)
      << "a single-precision pass keeps nothing for a backward pass";
  Workspace* ws = workspace;
  ws->num_points = num_points;
  ws->num_directions = d;
  ws->tangent_rows = d > 0 ? static_cast<int>(input_tangents.rows()) : 0;
  const std::vector<std::pair<int, int>> ranges = ChunkRanges(num_points);
  ws->chunks.resize(ranges.size());
  outputs->resize(options_.output_dim, num_points);
  if (output_tangents != nullptr) {
    output_tangents->resize(options_.output_dim,
                            static_cast<Eigen::Index>(d) * num_points);
  }
  const auto run_chunk = [&](int64_t c) {
    Workspace::Chunk& chunk = ws->chunks[c];
    chunk.begin = ranges[c].first;
    chunk.size = ranges[c].second;
    const int n = chunk.size;
    chunk.inputs = inputs.middleCols(chunk.begin, n);
    if (d > 0) {
      chunk.tangents = input_tangents.middleCols(
          static_cast<Eigen::Index>(d) * chunk.begin, d * n);
    } else {
      chunk.tangents.resize(0, 0);
    }
    Eigen::MatrixXd& output_block = chunk.outputs;
    ForwardChunk(parameters, d, &chunk, &output_block);
    outputs->middleCols(chunk.begin, n) = output_block.leftCols(n);
    if (output_tangents != nullptr && d > 0) {
      output_tangents->middleCols(static_cast<Eigen::Index>(d) * chunk.begin,
                                  d * n) = output_block.rightCols(d * n);
    }
  };
  RunChunks(static_cast<int>(ranges.size()), run_chunk);
}

void Mlp::ForwardChunk(const double* parameters,
                       int d,
                       Workspace::Chunk* chunk,
                       Eigen::MatrixXd* output_block) const {
  ForwardLayers(layers_,
                options_,
                parameters,
                d,
                chunk->inputs,
                chunk->tangents,
                /*keep_all=*/true,
                &chunk->activations,
                &chunk->sigmoids,
                output_block);
}

void Mlp::ForwardWithoutWorkspace(const double* parameters,
                                  const Eigen::MatrixXd& inputs,
                                  const Eigen::MatrixXd& input_tangents,
                                  int d,
                                  Precision precision,
                                  Eigen::MatrixXd* outputs,
                                  Eigen::MatrixXd* output_tangents) const {
  const std::vector<std::pair<int, int>> ranges =
      ChunkRanges(static_cast<int>(inputs.cols()));
  if (precision == Precision::kDouble) {
    ForwardWithScratch(layers_,
                       options_,
                       parameters,
                       ranges,
                       inputs,
                       input_tangents,
                       d,
                       outputs,
                       output_tangents);
    return;
  }
  // O(parameters) next to the pass's O(parameters x points).
  const std::vector<float> float_parameters(parameters,
                                            parameters + num_parameters_);
  ForwardWithScratch(layers_,
                     options_,
                     float_parameters.data(),
                     ranges,
                     inputs,
                     input_tangents,
                     d,
                     outputs,
                     output_tangents);
}

void Mlp::BackwardWithTangents(const double* parameters,
                               const Workspace& workspace,
                               const Eigen::MatrixXd& output_gradient,
                               const Eigen::MatrixXd& output_tangent_gradient,
                               double* parameter_gradient,
                               Eigen::MatrixXd* input_gradient,
                               Eigen::MatrixXd* input_tangent_gradient) const {
  const int num_points = workspace.num_points;
  const int d = workspace.num_directions;
  CHECK(num_points == 0 || !workspace.chunks.empty())
      << "Backward needs the workspace of a forward pass";
  CHECK_EQ(output_gradient.rows(), options_.output_dim);
  CHECK_EQ(output_gradient.cols(), num_points)
      << "output gradient of another batch than the forward pass";
  const bool has_tangent_gradient = output_tangent_gradient.size() > 0;
  if (has_tangent_gradient) {
    CHECK_GT(d, 0) << "tangent gradients need ForwardWithTangents";
    CHECK_EQ(output_tangent_gradient.rows(), options_.output_dim);
    CHECK_EQ(output_tangent_gradient.cols(),
             static_cast<Eigen::Index>(d) * num_points);
  }
  // Without a gradient on the output tangents, every tangent gradient stays
  // zero: run the values-only reverse pass.
  const int d_back = has_tangent_gradient ? d : 0;
  const bool want_tangents = input_tangent_gradient != nullptr && d > 0;
  if (input_gradient != nullptr) {
    input_gradient->resize(options_.input_dim, num_points);
  }
  if (input_tangent_gradient != nullptr) {
    input_tangent_gradient->setZero(workspace.tangent_rows,
                                    static_cast<Eigen::Index>(d) * num_points);
  }
  const int num_chunks = static_cast<int>(workspace.chunks.size());
  const auto run_chunk = [&](int64_t c) {
    const Workspace::Chunk& chunk = workspace.chunks[c];
    const int n = chunk.size;
    chunk.output_gradient.resize(options_.output_dim, (d_back + 1) * n);
    chunk.output_gradient.leftCols(n) =
        output_gradient.middleCols(chunk.begin, n);
    if (d_back > 0) {
      chunk.output_gradient.rightCols(d * n) =
          output_tangent_gradient.middleCols(
              static_cast<Eigen::Index>(d) * chunk.begin, d * n);
    }
    BackwardChunk(parameters,
                  d_back,
                  chunk,
                  parameter_gradient != nullptr,
                  input_gradient != nullptr,
                  want_tangents && d_back > 0);
    if (input_gradient != nullptr) {
      input_gradient->middleCols(chunk.begin, n) = chunk.input_gradient;
    }
    if (want_tangents && d_back > 0) {
      input_tangent_gradient->middleCols(
          static_cast<Eigen::Index>(d) * chunk.begin, d * n) =
          chunk.tangent_gradient;
    }
  };
  RunChunks(num_chunks, run_chunk);
  if (parameter_gradient != nullptr) {
    Eigen::Map<Eigen::VectorXd> total(parameter_gradient, num_parameters_);
    for (const Workspace::Chunk& chunk : workspace.chunks) {
      total += chunk.parameter_gradient;
    }
  }
}

void Mlp::BackwardChunk(const double* parameters,
                        int d,
                        const Workspace::Chunk& chunk,
                        bool want_parameters,
                        bool want_inputs,
                        bool want_tangents) const {
  const int num_layers = static_cast<int>(layers_.size());
  const int input_dim = options_.input_dim;
  const int n = chunk.size;
  const int dn = d * n;
  const int m = n + dn;
  const int k = d > 0 ? static_cast<int>(chunk.tangents.rows()) : 0;
  const double beta = options_.softplus_beta;
  if (want_parameters) chunk.parameter_gradient.setZero(num_parameters_);
  if (want_inputs) chunk.input_gradient.setZero(input_dim, n);
  if (want_tangents) chunk.tangent_gradient.setZero(k, dn);
  // `current` holds dL/d[h | dh] of the current layer's output (then, after
  // SoftplusBackward, dL/d[z | dz]).
  Eigen::MatrixXd* current = &chunk.output_gradient;
  int next_buffer = 0;
  for (int l = num_layers - 1; l >= 0; --l) {
    const Layer& layer = layers_[l];
    Eigen::MatrixXd& gradient = *current;
    if (l + 1 < num_layers) {
      // dL/d[h | dh] -> dL/d[z | dz].
      SoftplusBackward(
          beta, n, d, chunk.activations[l], chunk.sigmoids[l], &gradient);
    }
    const Eigen::Map<const Eigen::MatrixXd> weights(
        parameters + layer.weight_offset, layer.out, layer.in);
    const int hidden_rows = layer.skip_input ? layer.in - input_dim : layer.in;
    if (want_parameters) {
      Eigen::Map<Eigen::MatrixXd> weight_gradient(
          chunk.parameter_gradient.data() + layer.weight_offset,
          layer.out,
          layer.in);
      Eigen::Map<Eigen::VectorXd> bias_gradient(
          chunk.parameter_gradient.data() + layer.bias_offset, layer.out);
      bias_gradient = gradient.leftCols(n).rowwise().sum();
      if (l == 0) {
        weight_gradient.noalias() =
            gradient.leftCols(n) * chunk.inputs.transpose();
        if (d > 0) {
          weight_gradient.leftCols(k).noalias() +=
              gradient.rightCols(dn) * chunk.tangents.transpose();
        }
      } else {
        const auto previous = chunk.activations[l - 1].leftCols(m);
        if (!layer.skip_input) {
          weight_gradient.noalias() = gradient * previous.transpose();
        } else {
          weight_gradient.leftCols(hidden_rows).noalias() =
              kInverseSqrt2 * (gradient * previous.transpose());
          weight_gradient.rightCols(input_dim).noalias() =
              kInverseSqrt2 * (gradient.leftCols(n) * chunk.inputs.transpose());
          if (d > 0) {
            weight_gradient.middleCols(hidden_rows, k).noalias() +=
                kInverseSqrt2 *
                (gradient.rightCols(dn) * chunk.tangents.transpose());
          }
        }
      }
    }
    // Gradients reaching the network input (layer 0 and skip layers).
    if (l == 0 || layer.skip_input) {
      const double scale = l == 0 ? 1.0 : kInverseSqrt2;
      const int input_column = l == 0 ? 0 : hidden_rows;
      if (want_inputs) {
        chunk.input_gradient.noalias() +=
            scale * (weights.middleCols(input_column, input_dim).transpose() *
                     gradient.leftCols(n));
      }
      if (want_tangents) {
        chunk.tangent_gradient.noalias() +=
            scale * (weights.middleCols(input_column, k).transpose() *
                     gradient.rightCols(dn));
      }
    }
    if (l == 0) break;
    const double scale = layer.skip_input ? kInverseSqrt2 : 1.0;
    Eigen::MatrixXd& next = chunk.gradient[next_buffer];
    next_buffer = 1 - next_buffer;
    next.resize(hidden_rows, m);
    next.noalias() =
        scale * (weights.leftCols(hidden_rows).transpose() * gradient);
    current = &next;
  }
}

std::vector<std::pair<int, int>> Mlp::ChunkRanges(int num_points) {
  if (num_points == 0) return {};
  const int num_chunks =
      std::max(1, std::min(NumThreads(), num_points / kMinPointsPerChunk));
  std::vector<std::pair<int, int>> ranges;
  for (int c = 0; c < num_chunks; ++c) {
    const int begin =
        static_cast<int>(static_cast<int64_t>(num_points) * c / num_chunks);
    const int end = static_cast<int>(static_cast<int64_t>(num_points) *
                                     (c + 1) / num_chunks);
    ranges.emplace_back(begin, end - begin);
  }
  return ranges;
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

void PositionalEncoding::EncodeWithTangents(const Eigen::MatrixXd& x,
                                            Eigen::MatrixXd* features,
                                            Eigen::MatrixXd* tangents) const {
  Encode(x, features);
  const int dim = input_dim_;
  const int num_points = static_cast<int>(x.cols());
  // Feature row r depends on coordinate r % dim only, so each tangent column
  // has one non-zero per frequency block.
  tangents->setZero(output_dim(), static_cast<Eigen::Index>(dim) * num_points);
  for (int n = 0; n < num_points; ++n) {
    for (int j = 0; j < dim; ++j) {
      const int column = n * dim + j;
      (*tangents)(j, column) = 1.0;
      for (int k = 0; k < num_frequencies_; ++k) {
        const double frequency = std::ldexp(1.0, k);
        const int row = dim * (1 + 2 * k) + j;
        (*tangents)(row, column) = frequency * (*features)(row + dim, n);
        (*tangents)(row + dim, column) = -frequency * (*features)(row, n);
      }
    }
  }
}

void PositionalEncoding::BackwardWithTangents(
    const Eigen::MatrixXd& x,
    const Eigen::MatrixXd& feature_gradient,
    const Eigen::MatrixXd& tangent_gradient,
    Eigen::MatrixXd* input_gradient) const {
  const int dim = input_dim_;
  const int num_points = static_cast<int>(x.cols());
  CHECK_EQ(tangent_gradient.rows(), output_dim());
  CHECK_EQ(tangent_gradient.cols(),
           static_cast<Eigen::Index>(dim) * num_points);
  Backward(x, feature_gradient, input_gradient);
  // d/dx_j of the tangents 2^k cos(2^k x_j) and -2^k sin(2^k x_j).
  for (int n = 0; n < num_points; ++n) {
    for (int j = 0; j < dim; ++j) {
      const int column = n * dim + j;
      double sum = 0.0;
      for (int k = 0; k < num_frequencies_; ++k) {
        const double frequency = std::ldexp(1.0, k);
        const double phase = frequency * x(j, n);
        const int row = dim * (1 + 2 * k) + j;
        sum -= frequency * frequency *
               (tangent_gradient(row, column) * std::sin(phase) +
                tangent_gradient(row + dim, column) * std::cos(phase));
      }
      (*input_gradient)(j, n) += sum;
    }
  }
}

}  // namespace pina
