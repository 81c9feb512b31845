// The skinning-weight grid and the analytic Gaussian field.
#include "pina_ceres/deform/skinning_field.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>

#include "pina_ceres/util/error.h"
#include "pina_ceres/util/parallel.h"

namespace pina {

namespace {

// Node batches of this size keep a network's batched pass efficient while
// leaving enough batches to spread over the threads.
constexpr int64_t kSampleBatch = 4096;

}  // namespace

Eigen::MatrixXd SkinningField::Weights(
    const Eigen::Ref<const Eigen::Matrix3Xd>& points) const {
  Eigen::MatrixXd weights;
  Evaluate(points, &weights, nullptr);
  return weights;
}

Eigen::AlignedBox3d ScaledBoundingBox(const Eigen::MatrixXd& vertices,
                                      double scale) {
  PINA_INPUT_CHECK(vertices.rows() > 0 && vertices.cols() == 3,
                   "ScaledBoundingBox expects V x 3 vertices, got ",
                   vertices.rows(),
                   " x ",
                   vertices.cols());
  PINA_INPUT_CHECK(scale > 0.0, "box scale must be positive, got ", scale);
  const Eigen::Vector3d lo = vertices.colwise().minCoeff().transpose();
  const Eigen::Vector3d hi = vertices.colwise().maxCoeff().transpose();
  const Eigen::Vector3d center = 0.5 * (lo + hi);
  const Eigen::Vector3d half = 0.5 * scale * (hi - lo);
  return Eigen::AlignedBox3d(center - half, center + half);
}

SkinningWeightGrid::SkinningWeightGrid(const Eigen::AlignedBox3d& box,
                                       const Eigen::Vector3i& dims) {
  PINA_INPUT_CHECK((dims.array() >= 2).all(),
                   "skinning grid needs at least 2 nodes per axis, got ",
                   dims.transpose());
  PINA_INPUT_CHECK(!box.isEmpty() && (box.sizes().array() > 0.0).all(),
                   "skinning grid box must have a positive size, got min ",
                   box.min().transpose(),
                   " max ",
                   box.max().transpose());
  lattice_ = GridLattice::FromBox(box, dims);
  node_weights_ = Eigen::MatrixXd::Zero(kNumJoints, lattice_.num_nodes());
}

Eigen::Matrix3Xd SkinningWeightGrid::NodePositions() const {
  Eigen::Matrix3Xd positions(3, num_nodes());
  for (int64_t n = 0; n < num_nodes(); ++n) {
    positions.col(n) = lattice_.NodePosition(n);
  }
  return positions;
}

SkinningWeightGrid SkinningWeightGrid::Sample(const WeightFunction& function,
                                              const Eigen::AlignedBox3d& box,
                                              const Eigen::Vector3i& dims) {
  SkinningWeightGrid grid(box, dims);
  const Eigen::Matrix3Xd positions = grid.NodePositions();
  const int64_t num_nodes = grid.num_nodes();
  const int64_t num_batches = (num_nodes + kSampleBatch - 1) / kSampleBatch;
  ParallelFor(0, num_batches, [&](int64_t batch) {
    const int64_t begin = batch * kSampleBatch;
    const int64_t count = std::min(kSampleBatch, num_nodes - begin);
    Eigen::MatrixXd weights;
    function(positions.middleCols(begin, count), &weights);
    CHECK_EQ(weights.rows(), kNumJoints);
    CHECK_EQ(weights.cols(), count);
    grid.node_weights_.middleCols(begin, count) = weights;
  });
  return grid;
}

SkinningWeightGrid SkinningWeightGrid::Sample(const SkinningField& field,
                                              const Eigen::AlignedBox3d& box,
                                              const Eigen::Vector3i& dims) {
  return Sample(
      [&field](const Eigen::Matrix3Xd& points, Eigen::MatrixXd* weights) {
        field.Evaluate(points, weights, nullptr);
      },
      box,
      dims);
}

void SkinningWeightGrid::Evaluate(
    const Eigen::Ref<const Eigen::Matrix3Xd>& points,
    Eigen::MatrixXd* weights,
    Eigen::MatrixXd* gradients) const {
  CHECK(weights != nullptr);
  const Eigen::Index n = points.cols();
  weights->resize(kNumJoints, n);
  if (gradients != nullptr) gradients->resize(kNumWeightGradientRows, n);
  using Vector24 = Eigen::Matrix<double, kNumJoints, 1>;
  int64_t corners[8];
  double stencil[8];
  double derivatives[3][8];
  for (Eigen::Index p = 0; p < n; ++p) {
    lattice_.Stencil(points.col(p).data(),
                     corners,
                     stencil,
                     gradients != nullptr ? derivatives : nullptr);
    Vector24 w = Vector24::Zero();
    for (int c = 0; c < 8; ++c) {
      w += stencil[c] * node_weights_.col(corners[c]);
    }
    weights->col(p) = w;
    if (gradients != nullptr) {
      Eigen::Matrix<double, 3, kNumJoints> g =
          Eigen::Matrix<double, 3, kNumJoints>::Zero();
      for (int c = 0; c < 8; ++c) {
        const Eigen::Vector3d d(
            derivatives[0][c], derivatives[1][c], derivatives[2][c]);
        g += d * node_weights_.col(corners[c]).transpose();
      }
      Eigen::Map<Eigen::Matrix<double, 3, kNumJoints>>(
          gradients->col(p).data()) = g;
    }
  }
}

GaussianJointSkinningField::GaussianJointSkinningField(
    const Eigen::Matrix<double, 3, kNumJoints>& centers, double sigma)
    : centers_(centers), sigma_(sigma) {
  PINA_INPUT_CHECK(sigma > 0.0, "Gaussian skinning sigma must be positive");
}

void GaussianJointSkinningField::Evaluate(
    const Eigen::Ref<const Eigen::Matrix3Xd>& points,
    Eigen::MatrixXd* weights,
    Eigen::MatrixXd* gradients) const {
  CHECK(weights != nullptr);
  const Eigen::Index n = points.cols();
  weights->resize(kNumJoints, n);
  if (gradients != nullptr) gradients->resize(kNumWeightGradientRows, n);
  const double inverse_variance = 1.0 / (sigma_ * sigma_);
  for (Eigen::Index p = 0; p < n; ++p) {
    const Eigen::Vector3d x = points.col(p);
    Eigen::Matrix<double, kNumJoints, 1> logit;
    for (int i = 0; i < kNumJoints; ++i) {
      logit[i] = logits_[i] -
                 0.5 * inverse_variance * (x - centers_.col(i)).squaredNorm();
    }
    const Eigen::Matrix<double, kNumJoints, 1> e =
        (logit.array() - logit.maxCoeff()).exp();
    const Eigen::Matrix<double, kNumJoints, 1> w = e / e.sum();
    weights->col(p) = w;
    if (gradients != nullptr) {
      // d logit_i / dx = -(x - c_i) / sigma^2; grad w_i = w_i (g_i - sum_j w_j
      // g_j).
      Eigen::Matrix<double, 3, kNumJoints> g;
      for (int i = 0; i < kNumJoints; ++i) {
        g.col(i) = -inverse_variance * (x - centers_.col(i));
      }
      const Eigen::Vector3d mean = g * w;
      g.colwise() -= mean;
      g = g * w.asDiagonal();
      Eigen::Map<Eigen::Matrix<double, 3, kNumJoints>>(
          gradients->col(p).data()) = g;
    }
  }
}

Eigen::Matrix<double, kNumJoints, 1> GaussianJointSkinningField::LogitGradient(
    const Eigen::Ref<const Eigen::Matrix3Xd>& points,
    const Eigen::MatrixXd& output_gradient) const {
  CHECK_EQ(output_gradient.rows(), kNumJoints);
  CHECK_EQ(output_gradient.cols(), points.cols());
  Eigen::MatrixXd weights;
  Evaluate(points, &weights, nullptr);
  // d w_i / d logit_j = w_i (delta_ij - w_j), so the VJP of g is
  // w_j (g_j - g . w).
  Eigen::Matrix<double, kNumJoints, 1> gradient =
      Eigen::Matrix<double, kNumJoints, 1>::Zero();
  for (Eigen::Index p = 0; p < points.cols(); ++p) {
    const double dot = output_gradient.col(p).dot(weights.col(p));
    gradient +=
        (weights.col(p).array() * (output_gradient.col(p).array() - dot))
            .matrix();
  }
  return gradient;
}

}  // namespace pina
