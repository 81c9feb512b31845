// Implicit derivatives of correspondence roots and posed normals.
#include "pina_ceres/deform/implicit_gradient.h"

#include <glog/logging.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "pina_ceres/util/parallel.h"

namespace pina {

namespace {

constexpr double kSingularDeterminant = 1e-12;
constexpr int64_t kChunk = 512;

RootLinearization Linearize(const BoneTransforms<double>& bones,
                            const Eigen::Vector3d& x,
                            const double* weights,
                            const double* gradients) {
  RootLinearization root;
  root.canonical = x;
  root.weights = Eigen::Map<const Vector24d>(weights);
  Eigen::Matrix3d blended_rotation = Eigen::Matrix3d::Zero();
  for (int i = 0; i < kNumJoints; ++i) {
    root.bone_points.col(i) = bones[i].leftCols<3>() * x + bones[i].col(3);
    blended_rotation += root.weights[i] * bones[i].leftCols<3>();
  }
  root.jacobian = blended_rotation +
                  root.bone_points * WeightGradientMap(gradients).transpose();
  root.singular =
      !(std::abs(root.jacobian.determinant()) > kSingularDeterminant);
  root.inverse_jacobian = root.singular
                              ? Eigen::Matrix3d::Zero()
                              : Eigen::Matrix3d(root.jacobian.inverse());
  return root;
}

// d/dtheta of R n for a bone: the rotation rows (r + 3 c, c < 3) of its
// Jacobian contracted with n.
Eigen::Matrix<double, 3, kNumPoseVariables> RotationTimesVectorJacobian(
    const Eigen::Matrix<double, 12, kNumPoseVariables>& bone_jacobian,
    const Eigen::Vector3d& n) {
  return bone_jacobian.middleRows<3>(0) * n[0] +
         bone_jacobian.middleRows<3>(3) * n[1] +
         bone_jacobian.middleRows<3>(6) * n[2];
}

}  // namespace

RootLinearization LinearizeRoot(const SkinningField& field,
                                const BoneTransforms<double>& bones,
                                const Eigen::Vector3d& canonical) {
  Eigen::MatrixXd weights, gradients;
  field.Evaluate(canonical, &weights, &gradients);
  return Linearize(bones, canonical, weights.data(), gradients.data());
}

std::vector<RootLinearization> LinearizeRoots(
    const SkinningField& field,
    const BoneTransforms<double>& bones,
    const Eigen::Matrix3Xd& canonical) {
  const int64_t n = canonical.cols();
  std::vector<RootLinearization> roots(n);
  const int64_t num_chunks = (n + kChunk - 1) / kChunk;
  ParallelFor(0, num_chunks, [&](int64_t chunk) {
    const int64_t begin = chunk * kChunk;
    const int64_t count = std::min(kChunk, n - begin);
    Eigen::MatrixXd weights, gradients;
    field.Evaluate(canonical.middleCols(begin, count), &weights, &gradients);
    for (int64_t p = 0; p < count; ++p) {
      roots[begin + p] = Linearize(bones,
                                   canonical.col(begin + p),
                                   weights.col(p).data(),
                                   gradients.col(p).data());
    }
  });
  return roots;
}

PoseJacobian RootPoseJacobian(const RootLinearization& root,
                              const BoneJacobians& bone_jacobians) {
  // dF/dtheta = sum_i w_i dB_i [x; 1]: with dB_i stored as rows r + 3 c,
  // (dB_i [x; 1])_r = sum_c x_c rows(r + 3 c) + rows(r + 9).
  PoseJacobian d_f = PoseJacobian::Zero();
  const Eigen::Vector3d& x = root.canonical;
  for (int i = 0; i < kNumJoints; ++i) {
    const double w = root.weights[i];
    if (w == 0.0) continue;
    const auto& jacobian = bone_jacobians[i];
    d_f += w * (jacobian.middleRows<3>(0) * x[0] +
                jacobian.middleRows<3>(3) * x[1] +
                jacobian.middleRows<3>(6) * x[2] + jacobian.middleRows<3>(9));
  }
  return -root.inverse_jacobian * d_f;
}

BoneGradients ZeroBoneGradients() {
  BoneGradients gradients;
  for (auto& g : gradients) g.setZero();
  return gradients;
}

void AccumulateRootBoneGradients(const RootLinearization& root,
                                 const Eigen::Vector3d& upstream,
                                 BoneGradients* bone_gradients) {
  CHECK(bone_gradients != nullptr);
  const Eigen::Vector3d v = -root.inverse_jacobian.transpose() * upstream;
  const Eigen::RowVector4d x_h(
      root.canonical[0], root.canonical[1], root.canonical[2], 1.0);
  const Eigen::Matrix<double, 3, 4> outer = v * x_h;
  for (int i = 0; i < kNumJoints; ++i) {
    if (root.weights[i] != 0.0) (*bone_gradients)[i] += root.weights[i] * outer;
  }
}

PoseGradientVector PoseGradientFromBones(const BoneGradients& bone_gradients,
                                         const BoneJacobians& bone_jacobians) {
  PoseGradientVector gradient = PoseGradientVector::Zero();
  for (int i = 0; i < kNumJoints; ++i) {
    gradient += bone_jacobians[i].transpose() *
                Eigen::Map<const Eigen::Matrix<double, 12, 1>>(
                    bone_gradients[i].data());
  }
  return gradient;
}

PoseGradientVector RootPoseGradient(const std::vector<RootLinearization>& roots,
                                    const Eigen::Matrix3Xd& upstream,
                                    const BoneJacobians& bone_jacobians) {
  CHECK_EQ(static_cast<Eigen::Index>(roots.size()), upstream.cols());
  const int64_t n = upstream.cols();
  const int64_t num_chunks = (n + kChunk - 1) / kChunk;
  std::vector<BoneGradients> partial(num_chunks, ZeroBoneGradients());
  ParallelFor(0, num_chunks, [&](int64_t chunk) {
    const int64_t end = std::min(n, (chunk + 1) * kChunk);
    for (int64_t p = chunk * kChunk; p < end; ++p) {
      AccumulateRootBoneGradients(roots[p], upstream.col(p), &partial[chunk]);
    }
  });
  BoneGradients total = ZeroBoneGradients();
  for (const BoneGradients& g : partial) {
    for (int i = 0; i < kNumJoints; ++i) total[i] += g[i];
  }
  return PoseGradientFromBones(total, bone_jacobians);
}

Eigen::Vector3d DeformedPointGradient(const RootLinearization& root,
                                      const Eigen::Vector3d& upstream) {
  return root.inverse_jacobian.transpose() * upstream;
}

Vector24d SkinningOutputGradient(const RootLinearization& root,
                                 const Eigen::Vector3d& upstream) {
  const Eigen::Vector3d v = -root.inverse_jacobian.transpose() * upstream;
  return root.bone_points.transpose() * v;
}

Eigen::MatrixXd SkinningOutputGradients(
    const std::vector<RootLinearization>& roots,
    const Eigen::Matrix3Xd& upstream) {
  CHECK_EQ(static_cast<Eigen::Index>(roots.size()), upstream.cols());
  Eigen::MatrixXd gradients(kNumJoints, upstream.cols());
  for (Eigen::Index p = 0; p < upstream.cols(); ++p) {
    gradients.col(p) = SkinningOutputGradient(roots[p], upstream.col(p));
  }
  return gradients;
}

PosedNormal PoseNormal(const Eigen::Vector3d& canonical_normal,
                       const Vector24d& weights,
                       const BoneTransforms<double>& bones,
                       const BoneJacobians* bone_jacobians) {
  PosedNormal result;
  Eigen::Matrix3d blended = Eigen::Matrix3d::Zero();
  for (int i = 0; i < kNumJoints; ++i) {
    blended += weights[i] * bones[i].leftCols<3>();
  }
  const Eigen::Vector3d m = blended * canonical_normal;
  const double length = m.norm();
  CHECK_GT(length, 0.0) << "posed normal of a zero vector";
  result.normal = m / length;
  // d normalize(m) / dm = (I - n n^T) / |m|.
  const Eigen::Matrix3d projector =
      (Eigen::Matrix3d::Identity() -
       result.normal * result.normal.transpose()) /
      length;
  result.d_canonical_normal = projector * blended;
  for (int i = 0; i < kNumJoints; ++i) {
    result.d_weights.col(i) =
        projector * (bones[i].leftCols<3>() * canonical_normal);
  }
  result.d_pose.setZero();
  if (bone_jacobians != nullptr) {
    PoseJacobian d_m = PoseJacobian::Zero();
    for (int i = 0; i < kNumJoints; ++i) {
      if (weights[i] == 0.0) continue;
      d_m += weights[i] * RotationTimesVectorJacobian((*bone_jacobians)[i],
                                                      canonical_normal);
    }
    result.d_pose = projector * d_m;
  }
  return result;
}

Eigen::Vector3d AccumulateNormalGradients(
    const Eigen::Vector3d& canonical_normal,
    const Vector24d& weights,
    const BoneTransforms<double>& bones,
    const Eigen::Vector3d& upstream,
    BoneGradients* bone_gradients,
    Vector24d* weight_gradient) {
  Eigen::Matrix3d blended = Eigen::Matrix3d::Zero();
  for (int i = 0; i < kNumJoints; ++i) {
    blended += weights[i] * bones[i].leftCols<3>();
  }
  const Eigen::Vector3d m = blended * canonical_normal;
  const double length = m.norm();
  CHECK_GT(length, 0.0) << "posed normal of a zero vector";
  const Eigen::Vector3d n = m / length;
  // dL/dm = (I - n n^T) upstream / |m| (the projector is symmetric).
  const Eigen::Vector3d d_m = (upstream - n * n.dot(upstream)) / length;
  if (bone_gradients != nullptr) {
    const Eigen::Matrix3d outer = d_m * canonical_normal.transpose();
    for (int i = 0; i < kNumJoints; ++i) {
      if (weights[i] != 0.0) {
        (*bone_gradients)[i].leftCols<3>() += weights[i] * outer;
      }
    }
  }
  if (weight_gradient != nullptr) {
    for (int i = 0; i < kNumJoints; ++i) {
      (*weight_gradient)[i] =
          d_m.dot(bones[i].leftCols<3>() * canonical_normal);
    }
  }
  return blended.transpose() * d_m;
}

}  // namespace pina
