// Skinning fields: canonical-space functions x_c -> w(x_c) giving the 24 linear
// blend skinning weights of a point, batched, with optional spatial gradients.
//
// SkinningField is the interface the correspondence search and the implicit
// derivatives consume; the skinning MLP (pina_ceres/field) implements it
// through an adapter. Implementations here:
//   SkinningWeightGrid          voxel grid, trilinear (Fast-SNARF), sampled
//                               from any field or function;
//   GaussianJointSkinningField  analytic, C-infinity smooth (tests,
//   benchmarks); BodySkinningField           derived from the body model's
//   vertex weights
//                               (body_skinning_field.h).
#ifndef PINA_CERES_DEFORM_SKINNING_FIELD_H_
#define PINA_CERES_DEFORM_SKINNING_FIELD_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <functional>
#include <vector>

#include "pina_ceres/body/skeleton.h"
#include "pina_ceres/deform/trilinear.h"

namespace pina {

// Spatial gradients of the weights, 72 x N: rows 3 i .. 3 i + 2 of column n are
// the gradient of w_i at point n. A column maps onto a 3 x 24 matrix whose
// column i is grad w_i: Eigen::Map<const Eigen::Matrix<double, 3, 24>>.
inline constexpr int kNumWeightGradientRows = 3 * kNumJoints;
using WeightGradientMap =
    Eigen::Map<const Eigen::Matrix<double, 3, kNumJoints>>;

class SkinningField {
 public:
  virtual ~SkinningField() = default;

  // points: 3 x N canonical points. Resizes `weights` to 24 x N and, when not
  // null, `gradients` to 72 x N (layout above). Must be safe to call from
  // several threads at once (the correspondence search evaluates disjoint
  // batches in parallel).
  virtual void Evaluate(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                        Eigen::MatrixXd* weights,
                        Eigen::MatrixXd* gradients) const = 0;

  Eigen::MatrixXd Weights(
      const Eigen::Ref<const Eigen::Matrix3Xd>& points) const;
};

// The axis-aligned bounding box of `vertices` (V x 3) scaled by `scale` about
// its centre (Fast-SNARF: the canonical body box x 1.2).
Eigen::AlignedBox3d ScaledBoundingBox(const Eigen::MatrixXd& vertices,
                                      double scale = 1.2);

// Skinning weights on the nodes of a regular grid, interpolated trilinearly
// (constant outside the box). Continuous but only piecewise smooth: the
// gradient jumps across cell faces.
class SkinningWeightGrid : public SkinningField {
 public:
  // Fast-SNARF's resolution. Over the Da-pose default body box x 1.2
  // (2.2 x 2.1 x 0.45 m) the nodes are 3.5 x 3.3 x 3.0 cm apart.
  static Eigen::Vector3i DefaultDims() { return Eigen::Vector3i(64, 64, 16); }

  // function(points 3 x N, weights*) fills 24 x N weights.
  using WeightFunction =
      std::function<void(const Eigen::Matrix3Xd&, Eigen::MatrixXd*)>;

  // All weights zero. `dims` >= 2 per axis; `box` non-empty. InputError
  // otherwise.
  SkinningWeightGrid(const Eigen::AlignedBox3d& box,
                     const Eigen::Vector3i& dims = DefaultDims());
  // Samples `field` (or `function`) at the nodes, in parallel batches.
  static SkinningWeightGrid Sample(const SkinningField& field,
                                   const Eigen::AlignedBox3d& box,
                                   const Eigen::Vector3i& dims = DefaultDims());
  static SkinningWeightGrid Sample(const WeightFunction& function,
                                   const Eigen::AlignedBox3d& box,
                                   const Eigen::Vector3i& dims = DefaultDims());

  void Evaluate(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                Eigen::MatrixXd* weights,
                Eigen::MatrixXd* gradients) const override;

  const GridLattice& lattice() const { return lattice_; }
  int64_t num_nodes() const { return lattice_.num_nodes(); }
  // 3 x num_nodes positions of all nodes, in node order.
  Eigen::Matrix3Xd NodePositions() const;
  // 24 x num_nodes weights, node n in column n.
  const Eigen::MatrixXd& node_weights() const { return node_weights_; }
  Eigen::MatrixXd& mutable_node_weights() { return node_weights_; }

 private:
  GridLattice lattice_;
  Eigen::MatrixXd node_weights_;
};

// w_i(x) = softmax_i(logit_i - |x - c_i|^2 / (2 sigma^2)): smooth analytic
// weights around one centre per bone (e.g. the canonical joint positions or
// bone midpoints). Used where exact derivatives must be checked, and as a
// stand-in for a network in benchmarks.
class GaussianJointSkinningField : public SkinningField {
 public:
  // centers: 3 x 24. sigma > 0.
  GaussianJointSkinningField(
      const Eigen::Matrix<double, 3, kNumJoints>& centers, double sigma);

  void Evaluate(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                Eigen::MatrixXd* weights,
                Eigen::MatrixXd* gradients) const override;

  // The field's parameters (stand-in for network weights): per-bone logits.
  const Eigen::Matrix<double, kNumJoints, 1>& logits() const { return logits_; }
  void set_logits(const Eigen::Matrix<double, kNumJoints, 1>& logits) {
    logits_ = logits;
  }
  // Vector-Jacobian product with respect to the logits: sum over points of
  // output_gradient(:, n)^T d w(points(:, n)) / d logits. output_gradient is
  // 24 x N.
  Eigen::Matrix<double, kNumJoints, 1> LogitGradient(
      const Eigen::Ref<const Eigen::Matrix3Xd>& points,
      const Eigen::MatrixXd& output_gradient) const;

 private:
  Eigen::Matrix<double, 3, kNumJoints> centers_;
  double sigma_;
  Eigen::Matrix<double, kNumJoints, 1> logits_ =
      Eigen::Matrix<double, kNumJoints, 1>::Zero();
};

}  // namespace pina

#endif  // PINA_CERES_DEFORM_SKINNING_FIELD_H_
