// Forward linear blend skinning of canonical points for one pose,
//   x_d = LBS(x_c) = sum_i w_i(x_c) B_i [x_c; 1],
// with its Jacobian d x_d / d x_c = sum_i w_i R_i + sum_i (B_i [x_c; 1])
// grad w_i^T. This is the function whose roots the correspondence search finds.
//
//   FieldSkinning        any SkinningField (e.g. the skinning network) blended
//                        with the bones at every call;
//   BlendedGridSkinning  a SkinningWeightGrid whose nodes are pre-blended with
//                        the bones once per pose (sum_i w_i B_i, 12 values per
//                        node). LBS is linear in the weights, so interpolating
//                        the blended transforms is exactly LBS with the
//                        interpolated weights, at 12 instead of 24 + 24 x 12
//                        values per evaluation. Stored as float, one 64-byte
//                        cache line per node (the search waits on memory; it
//                        ran 1.25x faster than with 16 doubles per node), with
//                        the root translation taken out so that the ~1e-7
//                        relative float error stays ~1e-7 m.
#ifndef PINA_CERES_DEFORM_FORWARD_SKINNING_H_
#define PINA_CERES_DEFORM_FORWARD_SKINNING_H_

#include <glog/logging.h>

#include <Eigen/Core>
#include <Eigen/StdVector>
#include <vector>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/deform/skinning_field.h"

namespace pina {

// 3 x 3 matrices as columns of 9 values, column-major.
using Matrix9Xd = Eigen::Matrix<double, 9, Eigen::Dynamic>;

class ForwardSkinning {
 public:
  explicit ForwardSkinning(const BoneTransforms<double>& bones)
      : bones_(bones) {}
  virtual ~ForwardSkinning() = default;

  // The canonical-to-posed bone transforms B_i.
  const BoneTransforms<double>& bones() const { return bones_; }

  // canonical: 3 x N. Resizes `deformed` to 3 x N and, when not null,
  // `jacobians` to 9 x N (d x_d / d x_c) and `blended_rotations` to 9 x N
  // (sum_i w_i R_i, the Jacobian without the weight-gradient term). Safe to
  // call from several threads at once.
  virtual void Deform(const Eigen::Ref<const Eigen::Matrix3Xd>& canonical,
                      Eigen::Matrix3Xd* deformed,
                      Matrix9Xd* jacobians,
                      Matrix9Xd* blended_rotations) const = 0;

  Eigen::Matrix3Xd Deform(
      const Eigen::Ref<const Eigen::Matrix3Xd>& canonical) const;

 private:
  BoneTransforms<double> bones_;
};

class FieldSkinning : public ForwardSkinning {
 public:
  // Keeps a reference to `field`, which must outlive this object.
  FieldSkinning(const SkinningField& field, const BoneTransforms<double>& bones)
      : ForwardSkinning(bones), field_(field) {}

  void Deform(const Eigen::Ref<const Eigen::Matrix3Xd>& canonical,
              Eigen::Matrix3Xd* deformed,
              Matrix9Xd* jacobians,
              Matrix9Xd* blended_rotations) const override;
  using ForwardSkinning::Deform;

 private:
  const SkinningField& field_;
};

class BlendedGridSkinning : public ForwardSkinning {
 public:
  // Blends the grid's node weights with `bones` (in parallel); copies what it
  // needs, so `grid` may go away afterwards.
  BlendedGridSkinning(const SkinningWeightGrid& grid,
                      const BoneTransforms<double>& bones);

  void Deform(const Eigen::Ref<const Eigen::Matrix3Xd>& canonical,
              Eigen::Matrix3Xd* deformed,
              Matrix9Xd* jacobians,
              Matrix9Xd* blended_rotations) const override;
  using ForwardSkinning::Deform;

  // One point, optionally with the Jacobian and the blended rotation.
  inline void DeformPoint(const double* canonical,
                          double* deformed,
                          Eigen::Matrix3d* jacobian,
                          Eigen::Matrix3d* blended_rotation) const;
  // DeformPoint in two halves, for the search loop: Locate finds the cell and
  // starts loading its nodes; DeformLocated, called once the loads of other
  // points are in flight too, blends them. The Jacobian needs the weight
  // derivatives from Locate (kept apart from Located: the search iterates
  // without them, and a smaller Located leaves L1 to the prefetched nodes).
  struct Located {
    int64_t corners[8];
    double weights[8];
  };
  using StencilDerivatives = double[3][8];
  inline void Locate(const double* canonical,
                     Located* located,
                     StencilDerivatives* derivatives = nullptr) const;
  inline void DeformLocated(
      const Located& located,
      const double* canonical,
      double* deformed,
      Eigen::Matrix3d* jacobian,
      Eigen::Matrix3d* blended_rotation,
      const StencilDerivatives* derivatives = nullptr) const;

 private:
  using Node = Eigen::Matrix<float, 16, 1>;  // 64 bytes, aligned.
  GridLattice lattice_;
  // Per node: the blended 3 x 4 transform sum_i w_i B_i (column-major) minus
  // offset_ sum_i w_i in its translation column, then sum_i w_i (so weights
  // need not sum to 1), then 3 unused floats.
  std::vector<Node, Eigen::aligned_allocator<Node>> nodes_;
  Eigen::Vector3d offset_;
};

inline void BlendedGridSkinning::Locate(const double* canonical,
                                        Located* located,
                                        StencilDerivatives* derivatives) const {
  lattice_.Stencil(canonical,
                   located->corners,
                   located->weights,
                   derivatives != nullptr ? *derivatives : nullptr);
  for (int c = 0; c < 8; ++c) {
    __builtin_prefetch(nodes_[located->corners[c]].data());
  }
}

inline void BlendedGridSkinning::DeformLocated(
    const Located& located,
    const double* canonical,
    double* deformed,
    Eigen::Matrix3d* jacobian,
    Eigen::Matrix3d* blended_rotation,
    const StencilDerivatives* derivatives) const {
  using Scalar = Node::Scalar;
  Node t = static_cast<Scalar>(located.weights[0]) * nodes_[located.corners[0]];
  for (int c = 1; c < 8; ++c) {
    t += static_cast<Scalar>(located.weights[c]) * nodes_[located.corners[c]];
  }
  const Eigen::Matrix<double, 12, 1> t_double = t.head<12>().cast<double>();
  const Eigen::Map<const Eigen::Matrix<double, 3, 4>> blended(t_double.data());
  const Eigen::Map<const Eigen::Vector3d> x(canonical);
  Eigen::Map<Eigen::Vector3d> deformed_point(deformed);
  deformed_point = blended.leftCols<3>() * x + blended.col(3) +
                   static_cast<double>(t[12]) * offset_;
  if (blended_rotation != nullptr) *blended_rotation = blended.leftCols<3>();
  if (jacobian != nullptr) {
    CHECK(derivatives != nullptr);
    const StencilDerivatives& d = *derivatives;
    // d/dx_a of T(x) [x; 1] = T_lin e_a + (dT/dx_a) [x; 1].
    *jacobian = blended.leftCols<3>();
    for (int a = 0; a < 3; ++a) {
      Node dt = static_cast<Scalar>(d[a][0]) * nodes_[located.corners[0]];
      for (int c = 1; c < 8; ++c) {
        dt += static_cast<Scalar>(d[a][c]) * nodes_[located.corners[c]];
      }
      const Eigen::Matrix<double, 12, 1> dt_double =
          dt.head<12>().cast<double>();
      const Eigen::Map<const Eigen::Matrix<double, 3, 4>> d_blended(
          dt_double.data());
      jacobian->col(a) += d_blended.leftCols<3>() * x + d_blended.col(3) +
                          static_cast<double>(dt[12]) * offset_;
    }
  }
}

inline void BlendedGridSkinning::DeformPoint(
    const double* canonical,
    double* deformed,
    Eigen::Matrix3d* jacobian,
    Eigen::Matrix3d* blended_rotation) const {
  Located located;
  StencilDerivatives derivatives;
  Locate(canonical, &located, jacobian != nullptr ? &derivatives : nullptr);
  DeformLocated(located,
                canonical,
                deformed,
                jacobian,
                blended_rotation,
                jacobian != nullptr ? &derivatives : nullptr);
}

}  // namespace pina

#endif  // PINA_CERES_DEFORM_FORWARD_SKINNING_H_
