#include "pina_ceres/init/personal_shape_residuals.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>

#include "pina_ceres/geometry/triangle_mesh.h"

namespace pina {
namespace {

// (left, right) joint pairs (SMPL order).
constexpr int kMirrorPairs[][2] = {{1, 2},
                                   {4, 5},
                                   {7, 8},
                                   {10, 11},
                                   {13, 14},
                                   {16, 17},
                                   {18, 19},
                                   {20, 21},
                                   {22, 23}};

}  // namespace

BoneScaleGroups MakeBoneScaleGroups(bool symmetric) {
  BoneScaleGroups groups;
  groups.group.fill(-1);
  if (!symmetric) {
    for (int j = 1; j < kNumJoints; ++j) groups.group[j] = j - 1;
    groups.num_groups = kNumJoints - 1;
    return groups;
  }
  std::array<int, kNumJoints> mirror;
  for (int j = 0; j < kNumJoints; ++j) mirror[j] = j;
  for (const auto& pair : kMirrorPairs) mirror[pair[1]] = pair[0];
  for (int j = 1; j < kNumJoints; ++j) {
    if (mirror[j] != j) {
      groups.group[j] = groups.group[mirror[j]];
    } else {
      groups.group[j] = groups.num_groups++;
    }
  }
  return groups;
}

PersonalShapeModel::PersonalShapeModel(const BodyModel& body,
                                       const Eigen::VectorXd& betas,
                                       const BoneScaleGroups& groups)
    : groups_(groups), parents_(body.parents) {
  CHECK_GE(groups.num_groups, 0);
  CHECK_LE(groups.num_groups, kMaxBoneScales);
  CHECK_EQ(groups.group[0], -1) << "the root has no bone";
  for (int j = 1; j < kNumJoints; ++j) {
    CHECK_LT(groups.group[j], groups.num_groups);
  }
  shaped_ = ShapedVertices(body, betas);
  rest_joints_ = body.j_regressor * shaped_;
  const int num_vertices = static_cast<int>(shaped_.rows());
  const int num_scales = groups.num_groups;

  // Per joint: the derivative of J'_k by the scales (sum of the bone vectors
  // of its chain), and the stretch of its body part (the only child's scale
  // and unit direction).
  std::array<BoneScaleJacobian, kNumJoints> joint_jacobian;
  std::array<int, kNumJoints> num_children{};
  std::array<int, kNumJoints> only_child;
  only_child.fill(-1);
  for (int j = 0; j < kNumJoints; ++j) {
    joint_jacobian[j] = BoneScaleJacobian::Zero(3, num_scales);
    const int parent = parents_[j];
    if (parent < 0) continue;
    joint_jacobian[j] = joint_jacobian[parent];
    if (groups.group[j] >= 0) {
      joint_jacobian[j].col(groups.group[j]) +=
          (rest_joints_.row(j) - rest_joints_.row(parent)).transpose();
    }
    ++num_children[parent];
    only_child[parent] = j;
  }
  std::array<Eigen::Vector3d, kNumJoints> stretch_direction;
  std::array<int, kNumJoints> stretch_group;
  for (int k = 0; k < kNumJoints; ++k) {
    stretch_group[k] = -1;
    stretch_direction[k].setZero();
    if (num_children[k] != 1) continue;
    const int child = only_child[k];
    const Eigen::Vector3d bone =
        (rest_joints_.row(child) - rest_joints_.row(k)).transpose();
    if (groups.group[child] < 0 || bone.norm() < 1e-9) continue;
    stretch_group[k] = groups.group[child];
    stretch_direction[k] = bone.normalized();
  }

  TriangleMesh shaped_mesh;
  for (int v = 0; v < num_vertices; ++v) {
    shaped_mesh.vertices.push_back(shaped_.row(v).transpose());
  }
  for (int f = 0; f < body.faces.rows(); ++f) {
    shaped_mesh.faces.push_back(body.faces.row(f).transpose());
  }
  shaped_mesh.ComputeVertexNormals();
  offset_direction_.resize(num_vertices);
  for (int v = 0; v < num_vertices; ++v) {
    const Eigen::Vector3d& normal = shaped_mesh.vertex_normals[v];
    offset_direction_[v] =
        normal.norm() > 0 ? normal.normalized() : Eigen::Vector3d::Zero();
  }

  weights_.resize(num_vertices);
  rest_scale_jacobian_.resize(num_vertices);
  for (int v = 0; v < num_vertices; ++v) {
    BoneScaleJacobian& jacobian = rest_scale_jacobian_[v];
    jacobian = BoneScaleJacobian::Zero(3, num_scales);
    const Eigen::Vector3d x = shaped_.row(v).transpose();
    for (int k = 0; k < kNumJoints; ++k) {
      const double w = body.skinning_weights(v, k);
      if (w == 0.0) continue;
      weights_[v].emplace_back(k, w);
      jacobian += w * joint_jacobian[k];
      if (stretch_group[k] >= 0) {
        const Eigen::Vector3d& u = stretch_direction[k];
        jacobian.col(stretch_group[k]) +=
            w * u * u.dot(x - rest_joints_.row(k).transpose());
      }
    }
  }
}

RestJoints PersonalShapeModel::ScaledJoints(const double* scales) const {
  RestJoints joints;
  joints.row(0) = rest_joints_.row(0);
  for (int j = 1; j < kNumJoints; ++j) {
    const int parent = parents_[j];
    const int group = groups_.group[j];
    const double scale = group >= 0 ? scales[group] : 1.0;
    joints.row(j) = joints.row(parent) +
                    scale * (rest_joints_.row(j) - rest_joints_.row(parent));
  }
  return joints;
}

Eigen::Vector3d PersonalShapeModel::RestVertex(int v,
                                               const double* scales,
                                               const double* offset) const {
  Eigen::Vector3d x = shaped_.row(v).transpose();
  const BoneScaleJacobian& jacobian = rest_scale_jacobian_[v];
  for (int g = 0; g < num_scales(); ++g) {
    x += jacobian.col(g) * (scales[g] - 1.0);
  }
  if (offset != nullptr) x += Eigen::Map<const Eigen::Vector3d>(offset);
  return x;
}

PosedFrame::PosedFrame(const PersonalShapeModel& model,
                       const PoseVector& pose,
                       const Eigen::Vector3d& translation)
    : model_(model) {
  // The bone transforms at s = 1 give R_k and t_k there.
  BoneTransforms<double> transforms;
  ComputeBoneTransforms(model.parents(),
                        model.rest_joints(),
                        pose.data(),
                        translation.data(),
                        &transforms);
  const RestJoints& joints = model.rest_joints();
  const int num_scales = model.num_scales();
  for (int k = 0; k < kNumJoints; ++k) {
    rotation_[k] = transforms[k].leftCols<3>();
    translation0_[k] = transforms[k].col(3);
    // t_k = T + J_0 - R_k J_0 + sum over the chain of k of
    // s_i (R_p(i) - R_k) b_i.
    translation_jacobian_[k] = BoneScaleJacobian::Zero(3, num_scales);
    for (int i = k; i > 0; i = model.parents()[i]) {
      const int group = model.groups().group[i];
      if (group < 0) continue;
      const int parent = model.parents()[i];
      const Eigen::Vector3d bone =
          (joints.row(i) - joints.row(parent)).transpose();
      translation_jacobian_[k].col(group) +=
          (rotation_[parent] - rotation_[k]) * bone;
    }
  }
}

void PosedFrame::PoseVertex(int v,
                            const double* scales,
                            const double* offset,
                            Eigen::Vector3d* position,
                            Eigen::Matrix3d* d_offset,
                            BoneScaleJacobian* d_scales) const {
  const int num_scales = model_.num_scales();
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Zero();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  BoneScaleJacobian translation_jacobian =
      BoneScaleJacobian::Zero(3, num_scales);
  for (const auto& [k, w] : model_.Weights(v)) {
    rotation += w * rotation_[k];
    translation += w * translation0_[k];
    translation_jacobian += w * translation_jacobian_[k];
  }
  for (int g = 0; g < num_scales; ++g) {
    translation += translation_jacobian.col(g) * (scales[g] - 1.0);
  }
  *position = rotation * model_.RestVertex(v, scales, offset) + translation;
  if (d_offset != nullptr) *d_offset = rotation;
  if (d_scales != nullptr) {
    *d_scales = rotation * model_.RestScaleJacobian(v) + translation_jacobian;
  }
}

std::vector<Eigen::Vector3d> PosedFrame::PoseVertices(
    const double* scales, const double* offsets) const {
  std::vector<Eigen::Vector3d> vertices(model_.num_vertices());
  for (int v = 0; v < model_.num_vertices(); ++v) {
    PoseVertex(v,
               scales,
               offsets != nullptr ? offsets + 3 * v : nullptr,
               &vertices[v],
               nullptr,
               nullptr);
  }
  return vertices;
}

SurfacePointCost::SurfacePointCost(const PosedFrame& frame,
                                   const std::vector<int>& vertices,
                                   const std::vector<double>& barycentric,
                                   const Eigen::Vector3d& target,
                                   const Eigen::Vector3d& normal,
                                   double weight,
                                   double outside_weight)
    : weight_(weight), outside_weight_(outside_weight) {
  CHECK(!vertices.empty());
  CHECK_LE(vertices.size(), 3u);
  CHECK_EQ(vertices.size(), barycentric.size());
  CHECK_GT(normal.norm(), 0.0);
  const PersonalShapeModel& model = frame.model();
  const int num_scales = model.num_scales();
  const Eigen::Vector3d unit_normal = normal.normalized();
  // The posed point is affine in the parameters: evaluate it and its
  // (constant) derivatives once, at unit scales and zero offsets.
  const std::vector<double> ones(num_scales, 1.0);
  Eigen::Vector3d q = Eigen::Vector3d::Zero();
  BoneScaleJacobian d_scales_sum = BoneScaleJacobian::Zero(3, num_scales);
  for (size_t c = 0; c < vertices.size(); ++c) {
    Eigen::Vector3d p;
    Eigen::Matrix3d d_offset;
    BoneScaleJacobian d_scales;
    frame.PoseVertex(
        vertices[c], ones.data(), nullptr, &p, &d_offset, &d_scales);
    q += barycentric[c] * p;
    d_scales_sum += barycentric[c] * d_scales;
    height_gradient_.push_back(
        barycentric[c] *
        unit_normal.dot(d_offset * model.OffsetDirection(vertices[c])));
  }
  distance_at_rest_ = unit_normal.dot(target - q);
  scale_gradient_ = (unit_normal.transpose() * d_scales_sum).transpose();
  set_num_residuals(1);
  std::vector<int32_t>* sizes = mutable_parameter_block_sizes();
  sizes->push_back(num_scales);
  for (size_t c = 0; c < vertices.size(); ++c) sizes->push_back(1);
}

bool SurfacePointCost::Evaluate(double const* const* parameters,
                                double* residuals,
                                double** jacobians) const {
  const int num_scales = static_cast<int>(scale_gradient_.size());
  const int num_corners = static_cast<int>(height_gradient_.size());
  double signed_distance = distance_at_rest_;
  for (int g = 0; g < num_scales; ++g) {
    signed_distance -= scale_gradient_[g] * (parameters[0][g] - 1.0);
  }
  for (int c = 0; c < num_corners; ++c) {
    signed_distance -= height_gradient_[c] * parameters[1 + c][0];
  }
  const double factor = weight_ * (signed_distance > 0 ? outside_weight_ : 1.0);
  residuals[0] = factor * signed_distance;
  if (jacobians == nullptr) return true;
  if (jacobians[0] != nullptr) {
    for (int g = 0; g < num_scales; ++g) {
      jacobians[0][g] = -factor * scale_gradient_[g];
    }
  }
  for (int c = 0; c < num_corners; ++c) {
    if (jacobians[1 + c] != nullptr) {
      jacobians[1 + c][0] = -factor * height_gradient_[c];
    }
  }
  return true;
}

OffsetLaplacianCost::OffsetLaplacianCost(int num_neighbors, double weight)
    : num_neighbors_(num_neighbors), weight_(weight) {
  CHECK_GE(num_neighbors, 1);
  set_num_residuals(1);
  mutable_parameter_block_sizes()->assign(1 + num_neighbors, 1);
}

bool OffsetLaplacianCost::Evaluate(double const* const* parameters,
                                   double* residuals,
                                   double** jacobians) const {
  double mean = 0;
  for (int n = 0; n < num_neighbors_; ++n) mean += parameters[1 + n][0];
  mean /= num_neighbors_;
  residuals[0] = weight_ * (parameters[0][0] - mean);
  if (jacobians == nullptr) return true;
  if (jacobians[0] != nullptr) jacobians[0][0] = weight_;
  for (int n = 0; n < num_neighbors_; ++n) {
    if (jacobians[1 + n] != nullptr) {
      jacobians[1 + n][0] = -weight_ / num_neighbors_;
    }
  }
  return true;
}

OffsetMagnitudeCost::OffsetMagnitudeCost(double weight) : weight_(weight) {
  set_num_residuals(1);
  mutable_parameter_block_sizes()->assign(1, 1);
}

bool OffsetMagnitudeCost::Evaluate(double const* const* parameters,
                                   double* residuals,
                                   double** jacobians) const {
  residuals[0] = weight_ * parameters[0][0];
  if (jacobians != nullptr && jacobians[0] != nullptr) {
    jacobians[0][0] = weight_;
  }
  return true;
}

BoneScalePriorCost::BoneScalePriorCost(int num_scales, double weight)
    : weight_(weight) {
  CHECK_GE(num_scales, 1);
  set_num_residuals(num_scales);
  mutable_parameter_block_sizes()->assign(1, num_scales);
}

bool BoneScalePriorCost::Evaluate(double const* const* parameters,
                                  double* residuals,
                                  double** jacobians) const {
  const int n = num_residuals();
  for (int g = 0; g < n; ++g) residuals[g] = weight_ * (parameters[0][g] - 1);
  if (jacobians != nullptr && jacobians[0] != nullptr) {
    Eigen::Map<Eigen::MatrixXd> jacobian(jacobians[0], n, n);
    jacobian = weight_ * Eigen::MatrixXd::Identity(n, n);
  }
  return true;
}

}  // namespace pina
