// Forward LBS through a skinning field or a pre-blended grid.
#include "pina_ceres/deform/forward_skinning.h"

#include <glog/logging.h>

#include "pina_ceres/util/parallel.h"

namespace pina {

Eigen::Matrix3Xd ForwardSkinning::Deform(
    const Eigen::Ref<const Eigen::Matrix3Xd>& canonical) const {
  Eigen::Matrix3Xd deformed;
  Deform(canonical, &deformed, nullptr, nullptr);
  return deformed;
}

void FieldSkinning::Deform(const Eigen::Ref<const Eigen::Matrix3Xd>& canonical,
                           Eigen::Matrix3Xd* deformed,
                           Matrix9Xd* jacobians,
                           Matrix9Xd* blended_rotations) const {
  CHECK(deformed != nullptr);
  const Eigen::Index n = canonical.cols();
  Eigen::MatrixXd weights, gradients;
  field_.Evaluate(
      canonical, &weights, jacobians != nullptr ? &gradients : nullptr);
  deformed->resize(3, n);
  if (jacobians != nullptr) jacobians->resize(9, n);
  if (blended_rotations != nullptr) blended_rotations->resize(9, n);
  // Bones as a 12 x 24 matrix: one matrix-vector product blends a transform.
  Eigen::Matrix<double, 12, kNumJoints> bone_matrix;
  for (int i = 0; i < kNumJoints; ++i) {
    bone_matrix.col(i) =
        Eigen::Map<const Eigen::Matrix<double, 12, 1>>(bones()[i].data());
  }
  for (Eigen::Index p = 0; p < n; ++p) {
    const Eigen::Matrix<double, 12, 1> blended_vector =
        bone_matrix * weights.col(p);
    const Eigen::Map<const Eigen::Matrix<double, 3, 4>> blended(
        blended_vector.data());
    const Eigen::Vector3d x = canonical.col(p);
    deformed->col(p) = blended.leftCols<3>() * x + blended.col(3);
    if (blended_rotations != nullptr) {
      blended_rotations->col(p) = blended_vector.head<9>();
    }
    if (jacobians != nullptr) {
      // sum_i (B_i [x; 1]) grad w_i^T.
      Eigen::Matrix<double, 3, kNumJoints> bone_points;
      for (int i = 0; i < kNumJoints; ++i) {
        bone_points.col(i) = bones()[i].leftCols<3>() * x + bones()[i].col(3);
      }
      Eigen::Matrix3d jacobian =
          blended.leftCols<3>() +
          bone_points * WeightGradientMap(gradients.col(p).data()).transpose();
      jacobians->col(p) =
          Eigen::Map<const Eigen::Matrix<double, 9, 1>>(jacobian.data());
    }
  }
}

BlendedGridSkinning::BlendedGridSkinning(const SkinningWeightGrid& grid,
                                         const BoneTransforms<double>& bones)
    : ForwardSkinning(bones),
      lattice_(grid.lattice()),
      offset_(bones[0].col(3)) {
  const int64_t num_nodes = grid.num_nodes();
  nodes_.resize(num_nodes);
  Eigen::Matrix<double, 12, kNumJoints> bone_matrix;
  for (int i = 0; i < kNumJoints; ++i) {
    Eigen::Matrix<double, 3, 4> bone = bones[i];
    bone.col(3) -= offset_;
    bone_matrix.col(i) =
        Eigen::Map<const Eigen::Matrix<double, 12, 1>>(bone.data());
  }
  // One 12 x 24 by 24 x chunk product per chunk of nodes.
  constexpr int64_t kChunk = 1024;
  const int64_t num_chunks = (num_nodes + kChunk - 1) / kChunk;
  const Eigen::MatrixXd& weights = grid.node_weights();
  ParallelFor(0, num_chunks, [&](int64_t chunk) {
    const int64_t begin = chunk * kChunk;
    const int64_t count = std::min(kChunk, num_nodes - begin);
    const Eigen::MatrixXd blended =
        bone_matrix * weights.middleCols(begin, count);
    for (int64_t n = 0; n < count; ++n) {
      nodes_[begin + n].head<12>() = blended.col(n).cast<Node::Scalar>();
      nodes_[begin + n][12] =
          static_cast<Node::Scalar>(weights.col(begin + n).sum());
      nodes_[begin + n].tail<3>().setZero();
    }
  });
}

void BlendedGridSkinning::Deform(
    const Eigen::Ref<const Eigen::Matrix3Xd>& canonical,
    Eigen::Matrix3Xd* deformed,
    Matrix9Xd* jacobians,
    Matrix9Xd* blended_rotations) const {
  CHECK(deformed != nullptr);
  const Eigen::Index n = canonical.cols();
  deformed->resize(3, n);
  if (jacobians != nullptr) jacobians->resize(9, n);
  if (blended_rotations != nullptr) blended_rotations->resize(9, n);
  Eigen::Matrix3d jacobian, rotation;
  for (Eigen::Index p = 0; p < n; ++p) {
    DeformPoint(canonical.col(p).data(),
                deformed->col(p).data(),
                jacobians != nullptr ? &jacobian : nullptr,
                blended_rotations != nullptr ? &rotation : nullptr);
    if (jacobians != nullptr) {
      jacobians->col(p) =
          Eigen::Map<const Eigen::Matrix<double, 9, 1>>(jacobian.data());
    }
    if (blended_rotations != nullptr) {
      blended_rotations->col(p) =
          Eigen::Map<const Eigen::Matrix<double, 9, 1>>(rotation.data());
    }
  }
}

}  // namespace pina
