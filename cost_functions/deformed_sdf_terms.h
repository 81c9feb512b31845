// PINA's losses in deformed (posed) space for one frame (paper Sec. 3.2, eqs.
// 7-10):
//   SDF(x_d) = f_sdf(x_c*, p_body) with x_c* the canonical correspondence of
//   minimum SDF among the roots of sum_i w_i(x_c) B_i(p, t) [x_c; 1] = x_d
//   (Broyden, k starts).
// Each term is a ResidualTerm (residual_term.h) over four parameter blocks, in
// this order:
//   0 shape network weights, 1 skinning network weights, 2 pose (72), 3
//   translation (3),
// with derivatives through the root by implicit differentiation
//   d x_c* / d theta = -(dF/dx_c)^-1 dF/dtheta.
// Any block may be held constant by the caller (e.g. networks when tracking a
// pose).
//
// The correspondences are searched when Evaluate() is called, for the samples
// in the range, at the parameters given: batched, multithreaded. A sample whose
// point has no valid root gets residual 0 and zero derivatives (it does not
// pull on anything), counted by num_without_root() of the last evaluation.
//
// Per Evaluate() range: one SearchCorrespondences over the range's points
// (every Broyden iteration is one batched skinning-network pass, or a lookup
// in the search grid blended once per frame), one shape-network pass over all
// valid candidates to pick the minimum-SDF root (in single precision),
// Newton steps on the chosen roots (so that they are roots to machine precision
// and the implicit derivative is the derivative of the residual as evaluated),
// then one shape pass with spatial gradients and, for derivatives, one skinning
// pass at the roots whose backward takes the implicit gradients of all samples
// at once.
#ifndef PINA_CERES_COST_FUNCTIONS_DEFORMED_SDF_TERMS_H_
#define PINA_CERES_COST_FUNCTIONS_DEFORMED_SDF_TERMS_H_

#include <Eigen/Core>
#include <atomic>
#include <memory>
#include <utility>
#include <vector>

#include "cost_functions/residual_term.h"
#include "pina_ceres/deform/canonical_skeleton.h"
#include "pina_ceres/deform/correspondence_search.h"
#include "pina_ceres/deform/network_skinning_field.h"
#include "pina_ceres/field/shape_network.h"
#include "pina_ceres/field/skinning_network.h"

namespace pina {

// What every deformed-space term needs: the two networks, the skeleton that
// maps canonical to posed space, and the correspondence-search settings. Not
// owned; must outlive the terms.
struct DeformedAvatarModel {
  const ShapeNetwork* shape = nullptr;
  const SkinningNetwork* skinning = nullptr;  // 24 bones.
  const CanonicalSkeleton* skeleton = nullptr;
  CorrespondenceOptions search;
  // Newton steps (exact Jacobian) on each chosen root after the search. Broyden
  // stops at |F| < search.converged_tolerance (1e-5 m), so its root is only
  // that accurate, while the implicit derivatives assume F = 0: two
  // quadratically converging steps bring |F| to ~1e-15 m. A root whose |F|
  // after the steps is not below the tolerance, or whose dF/dx_c is singular,
  // counts as no root.
  int newton_steps = 2;
  // When set, Broyden runs on this cache's voxel grid of the skinning network
  // (resampled when the skinning weights change) and the Newton steps above on
  // the network: the roots and derivatives are still the network's, the
  // search is ~an order of magnitude faster (BENCHMARKS.md). Use 4 Newton
  // steps with it: a grid root is only within millimetres of the network's.
  // Copies of the model share it. Roots outside its box are not found (it
  // is the search's canonical_box unless that is set).
  std::shared_ptr<const NetworkSkinningGridCache> search_grid;
  // The shape network's values that choose among the candidates in single
  // precision (mlp.h; ~1.7x faster): a choice differs only between roots
  // whose SDFs are within ~1e-6 of each other, and the residuals and
  // derivatives are computed in double at the chosen root. (Float Newton
  // steps and a float-sampled search grid did change stage 2's losses, so
  // both stay double; BENCHMARKS.md.)
  bool single_precision_search = true;
};

// CHECKs that the networks and the skeleton are set and the skinning network
// has one weight per joint (programmer errors).
void CheckDeformedAvatarModel(const DeformedAvatarModel& model);

// The canonical correspondences the terms use for `points` (3 x N deformed)
// at `parameters` (the four blocks above): the minimum-SDF root of each point
// that has a valid one, refined, in the points' order (3 x M, M <= N). For
// samples in canonical space that follow the observations (stage 2's
// skinning prior at the observed clothing).
Eigen::Matrix3Xd CanonicalCorrespondences(const DeformedAvatarModel& model,
                                          double const* const* parameters,
                                          const Eigen::Matrix3Xd& points);

// What the three terms share: the model, the deformed points, the weight, the
// four parameter blocks and the root counter.
template <typename Derived>
class DeformedTerm : public FusedResidualTerm<Derived> {
 public:
  int num_samples() const override { return static_cast<int>(points_.cols()); }
  const std::vector<int>& parameter_block_sizes() const override {
    return sizes_;
  }

  const DeformedAvatarModel& model() const { return model_; }
  // 3 x N deformed points.
  const Eigen::Matrix3Xd& points() const { return points_; }
  double weight() const { return weight_; }
  // Samples of the last Evaluate() range without a valid root (with concurrent
  // calls, of one of them; evaluate the whole range once for a count over all
  // samples).
  int num_without_root() const {
    return num_without_root_.load(std::memory_order_relaxed);
  }

 protected:
  DeformedTerm(const DeformedAvatarModel& model,
               Eigen::Matrix3Xd points,
               double weight)
      : model_(model), points_(std::move(points)), weight_(weight) {
    CheckDeformedAvatarModel(model_);
    sizes_ = {model_.shape->num_parameters(),
              model_.skinning->num_parameters(),
              kNumPoseParameters,
              3};
  }
  void set_num_without_root(int count) const {
    num_without_root_.store(count, std::memory_order_relaxed);
  }

  DeformedAvatarModel model_;
  Eigen::Matrix3Xd points_;
  double weight_;
  std::vector<int> sizes_;

 private:
  mutable std::atomic<int> num_without_root_{0};
};

// The two SDF terms, r_s = weight * (SDF(x_s) - target_s): OnSurfaceSdfTerm
// (target 0) and OffSurfaceSdfTerm (the proxy body's SDF). One residual per
// sample.
class DeformedSdfTerm : public DeformedTerm<DeformedSdfTerm> {
 public:
  int residuals_per_sample() const override { return 1; }
  // Rows for the pose and translation blocks alone come from one batched pass
  // (u^T dx_c*/d(pose, t) and the pose-conditioning gradient per sample); rows
  // for network weights fall back to per-sample VJPs.
  bool EvaluateJacobians(double const* const* parameters,
                         int begin,
                         int end,
                         double* residuals,
                         double* const* jacobians) const override;

 protected:
  // points: 3 x N deformed points; targets: N values, or empty for 0.
  DeformedSdfTerm(const DeformedAvatarModel& model,
                  Eigen::Matrix3Xd points,
                  Eigen::VectorXd targets,
                  double weight);
  const Eigen::VectorXd& targets() const { return targets_; }

 private:
  friend class FusedResidualTerm<DeformedSdfTerm>;
  bool Run(double const* const* parameters, const SampleRange& range) const;

  Eigen::VectorXd targets_;  // Empty: all 0.
};

// r_s = weight * SDF(x_s): observed surface points (back-projected depth, in
// the world / body frame) lie on the avatar's surface (eq. 9, first part). Use
// a Ceres loss (e.g. ceres::SoftLOneLoss, or HuberLoss with a small scale) for
// PINA's L1.
class OnSurfaceSdfTerm : public DeformedSdfTerm {
 public:
  // points: 3 x N deformed points.
  OnSurfaceSdfTerm(const DeformedAvatarModel& model,
                   Eigen::Matrix3Xd points,
                   double weight);
};

// r_s = weight * (SDF(x_s) - SDF_body(x_s)): off-surface points take the proxy
// body's signed distance (eq. 10).
class OffSurfaceSdfTerm : public DeformedSdfTerm {
 public:
  // points: 3 x N deformed points; body_sdf: N. InputError when the sizes
  // differ.
  OffSurfaceSdfTerm(const DeformedAvatarModel& model,
                    Eigen::Matrix3Xd points,
                    Eigen::VectorXd body_sdf,
                    double weight);

  const Eigen::VectorXd& body_sdf() const { return targets(); }
};

// r_s = weight * (n_obs,s - n_d(x_s)) with n_d = normalize(sum_i w_i(x_c*) R_i
// grad f_sdf(x_c*)) (eqs. 6, 9): 3 residuals per sample. Its derivatives go
// through R_i(pose), the pose conditioning of f, and x_c* (the Hessian of f and
// the spatial gradient of w, then the implicit derivative of the root).
class SurfaceNormalTerm : public DeformedTerm<SurfaceNormalTerm> {
 public:
  // points, observed_normals: 3 x N (normals of unit length). InputError when
  // the sizes differ.
  SurfaceNormalTerm(const DeformedAvatarModel& model,
                    Eigen::Matrix3Xd points,
                    Eigen::Matrix3Xd observed_normals,
                    double weight);

  int residuals_per_sample() const override { return 3; }
  const Eigen::Matrix3Xd& observed_normals() const { return observed_normals_; }

 private:
  friend class FusedResidualTerm<SurfaceNormalTerm>;
  bool Run(double const* const* parameters, const SampleRange& range) const;

  Eigen::Matrix3Xd observed_normals_;
};

}  // namespace pina

#endif  // PINA_CERES_COST_FUNCTIONS_DEFORMED_SDF_TERMS_H_
