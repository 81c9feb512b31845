// The personalised body of init/personal_shape.h as its fit differentiates
// it, and the fit's Ceres cost functions with analytic Jacobians.
//
// Parametrisation (fixed betas, fixed poses): bone-length scales s_g, one per
// group of bones (BoneScaleGroups), and a rest-space offset per vertex along
// its rest normal, d_v = h_v n_v (n_v: the unit area-weighted normal of the
// shaped body). Why along the normal only: the data terms measure distances
// along the surface normal, so a tangential offset would only slide a vertex
// (and the skinning weights it carries) along the surface, held by nothing
// but the regularisers; and one unknown per vertex instead of three makes the
// sparse Cholesky factorisation of the solve much cheaper (measured on the
// default body: 1.4 s -> 0.15 s per iteration; its cost grows with the cube
// of the mesh separators' size).
// Bone j (parent p(j) -> j, rest vector b_j = J_j - J_p(j) of the shaped body)
// gets the length s_g(j) |b_j|, so the personalised rest joints are
//   J'_0 = J_0,  J'_j = J'_p(j) + s_g(j) b_j.
// Every joint k carries the body part skinned to it along: the affine map
//   A_k(x) = x + (J'_k - J_k) + (s_c - 1) u_k u_k^T (x - J_k)
// translates it with its joint and, when k has exactly one child c, stretches
// it along its own bone's unit direction u_k = b_c / |b_c| by that child's
// scale (so A_k and A_c agree at J_c and a limb stretches smoothly across its
// joints through the skinning weights). The personalised rest vertex is
//   r_v = sum_k w_vk A_k(S_v) + d_v,
// S_v the shaped vertex, and the posed one linear blend skinning of r_v with
// the bone transforms of the rest joints J' (body_model.h's convention):
//   p_v = sum_k w_vk (R_k r_v + t_k),  t_k = P_k - R_k J'_k,
// R_k the global rotation of joint k and P_k its posed position. For a fixed
// pose every one of these is affine in (s, d), so a frame's state (R_k, and
// t_k with its constant derivative by s) is computed once per fit.
//
// Pose blend shapes are not applied (as in pose initialisation,
// init/body_fit_model.h).
#ifndef PINA_CERES_INIT_PERSONAL_SHAPE_RESIDUALS_H_
#define PINA_CERES_INIT_PERSONAL_SHAPE_RESIDUALS_H_

#include <ceres/cost_function.h>

#include <Eigen/Core>
#include <array>
#include <utility>
#include <vector>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/skeleton.h"

namespace pina {

// At most one scale per bone (joints 1..23).
inline constexpr int kMaxBoneScales = kNumJoints - 1;
// Derivative of a 3-vector by the bone scales (no heap allocation).
using BoneScaleJacobian = Eigen::
    Matrix<double, 3, Eigen::Dynamic, Eigen::ColMajor, 3, kMaxBoneScales>;

// Per joint, the index of the scale its bone (parent -> joint) uses, -1 for
// the root. `symmetric`: a left bone and its right mirror share one scale
// (14 scales: hip offset, thigh, shin, foot, three spine bones, neck, head,
// collar, shoulder, upper arm, forearm, hand), otherwise every bone has its own
// (23).
struct BoneScaleGroups {
  std::array<int, kNumJoints> group{};
  int num_groups = 0;
};
BoneScaleGroups MakeBoneScaleGroups(bool symmetric);

// The rest parametrisation of one body at fixed betas.
class PersonalShapeModel {
 public:
  // Keeps no reference to `body`.
  PersonalShapeModel(const BodyModel& body,
                     const Eigen::VectorXd& betas,
                     const BoneScaleGroups& groups);

  int num_vertices() const { return static_cast<int>(shaped_.rows()); }
  int num_scales() const { return groups_.num_groups; }
  const BoneScaleGroups& groups() const { return groups_; }
  const std::array<int, kNumJoints>& parents() const { return parents_; }
  const Eigen::MatrixXd& shaped_vertices() const { return shaped_; }
  const RestJoints& rest_joints() const { return rest_joints_; }
  const std::vector<std::pair<int, double>>& Weights(int v) const {
    return weights_[v];
  }
  // d r_v / d s (constant: r_v is affine in s).
  const BoneScaleJacobian& RestScaleJacobian(int v) const {
    return rest_scale_jacobian_[v];
  }
  // n_v, the direction of vertex v's offset.
  const Eigen::Vector3d& OffsetDirection(int v) const {
    return offset_direction_[v];
  }

  // J' for group scales `scales` (num_scales() values).
  RestJoints ScaledJoints(const double* scales) const;
  // r_v for `scales` and the vertex's offset d_v (3 values, any direction;
  // may be null = 0).
  Eigen::Vector3d RestVertex(int v,
                             const double* scales,
                             const double* offset) const;

 private:
  BoneScaleGroups groups_;
  std::array<int, kNumJoints> parents_{};
  Eigen::MatrixXd shaped_;  // (V, 3)
  RestJoints rest_joints_;
  std::vector<std::vector<std::pair<int, double>>> weights_;
  std::vector<BoneScaleJacobian> rest_scale_jacobian_;
  std::vector<Eigen::Vector3d> offset_direction_;
};

// One frame's fixed pose on a PersonalShapeModel: per joint the global
// rotation R_k and t_k = translation0_k + translation_jacobian_k (s - 1).
class PosedFrame {
 public:
  // Keeps a reference to `model`, which must outlive the frame.
  PosedFrame(const PersonalShapeModel& model,
             const PoseVector& pose,
             const Eigen::Vector3d& translation);

  const PersonalShapeModel& model() const { return model_; }
  // Posed vertex v for `scales` and its offset d_v (3 values, may be null =
  // 0); the derivatives by d_v (3 x 3) and by the scales (3 x num_scales)
  // when not null.
  void PoseVertex(int v,
                  const double* scales,
                  const double* offset,
                  Eigen::Vector3d* position,
                  Eigen::Matrix3d* d_offset,
                  BoneScaleJacobian* d_scales) const;
  // All posed vertices; `offsets` holds 3 V values (may be null = 0).
  std::vector<Eigen::Vector3d> PoseVertices(const double* scales,
                                            const double* offsets) const;

 private:
  const PersonalShapeModel& model_;
  std::array<Eigen::Matrix3d, kNumJoints> rotation_;
  std::array<Eigen::Vector3d, kNumJoints> translation0_;
  std::array<BoneScaleJacobian, kNumJoints> translation_jacobian_;
};

// A point of the posed personalised body, sum_c a_c p_{v_c} (a vertex, or a
// point inside a triangle with barycentric weights), against an observed
// point o along the unit normal n fixed when the pair was made (the body's
// outward normal):
//   r = weight * w * n . (o - q),  w = outside_weight when n . (o - q) > 0
// (the observation lies outside the body: loose clothing or a body too thin)
// and 1 otherwise (the body pokes out in front of the observation).
// Parameter blocks: the scales (num_scales), then each vertex's offset height
// h (1; the offset is h times PersonalShapeModel::OffsetDirection).
class SurfacePointCost : public ceres::CostFunction {
 public:
  // `vertices` and `barycentric` have 1 to 3 entries (distinct vertices).
  // Keeps no reference to `frame`: for its fixed pose the posed point is
  // affine in the parameters, so the constructor takes its value and
  // derivatives once.
  SurfacePointCost(const PosedFrame& frame,
                   const std::vector<int>& vertices,
                   const std::vector<double>& barycentric,
                   const Eigen::Vector3d& target,
                   const Eigen::Vector3d& normal,
                   double weight,
                   double outside_weight);

  bool Evaluate(double const* const* parameters,
                double* residuals,
                double** jacobians) const override;

 private:
  // n . (o - q) = distance_at_rest_ - scale_gradient_ . (s - 1)
  //               - sum_c height_gradient_[c] h_c (exact: q is affine).
  double distance_at_rest_ = 0;
  Eigen::VectorXd scale_gradient_;
  std::vector<double> height_gradient_;
  double weight_;
  double outside_weight_;
};

// Smoothness of the offsets: weight * (h_v - mean of h over v's mesh
// neighbours), the uniform mesh Laplacian of the offset heights (1 residual).
// Parameter blocks: the height of v, then of each neighbour (1 each).
class OffsetLaplacianCost : public ceres::CostFunction {
 public:
  OffsetLaplacianCost(int num_neighbors, double weight);

  bool Evaluate(double const* const* parameters,
                double* residuals,
                double** jacobians) const override;

 private:
  int num_neighbors_;
  double weight_;
};

// Magnitude of an offset: weight * h_v (1 residual, one block of 1).
class OffsetMagnitudeCost : public ceres::CostFunction {
 public:
  explicit OffsetMagnitudeCost(double weight);

  bool Evaluate(double const* const* parameters,
                double* residuals,
                double** jacobians) const override;

 private:
  double weight_;
};

// Bone scales towards 1: weight * (s - 1) (num_scales residuals, one block).
class BoneScalePriorCost : public ceres::CostFunction {
 public:
  BoneScalePriorCost(int num_scales, double weight);

  bool Evaluate(double const* const* parameters,
                double* residuals,
                double** jacobians) const override;

 private:
  double weight_;
};

}  // namespace pina

#endif  // PINA_CERES_INIT_PERSONAL_SHAPE_RESIDUALS_H_
