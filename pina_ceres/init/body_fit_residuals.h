// Ceres cost functions of pose initialisation that measure a body point
// (init/body_fit_model.h) against the observation: distance to an observed
// point (point-to-surface and body-to-observation), the mask's distance
// transform at its projection (silhouette) and the reprojection error of a 2D
// keypoint. Parameter blocks of all of them: pose (72), translation (3), betas
// (kFitBetas). Jacobians: the body point's (from the Jet forward kinematics of
// the BodyState) times the analytic derivative of the residual by the point.
//
// Each residual reads the frame's state from a BodyStateCache when the cache
// holds exactly the blocks being evaluated (always the case inside a solve
// whose evaluation callback is the cache) and otherwise computes it itself
// (slower, e.g. for central-difference tests).
#ifndef PINA_CERES_INIT_BODY_FIT_RESIDUALS_H_
#define PINA_CERES_INIT_BODY_FIT_RESIDUALS_H_

#include <ceres/cost_function.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "pina_ceres/geometry/camera.h"
#include "pina_ceres/init/body_fit_model.h"
#include "pina_ceres/io/image_io.h"

namespace pina {

// Base: residual r(q) of the posed body point q (up to 3 values).
class BodyPointCost : public ceres::CostFunction {
 public:
  // `cache` may be null; otherwise `frame` is the frame's index in it.
  BodyPointCost(const BodyFitModel& model,
                const BodyStateCache* cache,
                int frame,
                BodyPoint point,
                int num_residuals);

  bool Evaluate(double const* const* parameters,
                double* residuals,
                double** jacobians) const override;

 protected:
  // Fills `residuals` and, when `dr_dq` is not null, its first
  // num_residuals() rows with the derivative by q. Returns false when the
  // residual cannot be evaluated.
  virtual bool ResidualOf(const Eigen::Vector3d& q,
                          double* residuals,
                          Eigen::Matrix3d* dr_dq) const = 0;

 private:
  const BodyFitModel& model_;
  const BodyStateCache* cache_;
  int frame_;
  BodyPoint point_;
};

// tangent_weight = 0: r = weight * s * n . (target - q), the signed
// point-to-plane distance along the body's outward unit normal n (one
// residual; the point slides along the surface between correspondence
// refreshes), with s = outside_weight when the target lies outside the body
// (d > 0: loose clothing, hair) and s = 1 inside (the body cannot poke through
// the observed surface). tangent_weight > 0: r = weight *
// (n n^T + tangent_weight (I - n n^T)) (q - target) (three residuals), which
// also pulls along the surface.
class PointDistanceCost : public BodyPointCost {
 public:
  PointDistanceCost(const BodyFitModel& model,
                    const BodyStateCache* cache,
                    int frame,
                    BodyPoint point,
                    const Eigen::Vector3d& target,
                    const Eigen::Vector3d& normal,
                    double tangent_weight,
                    double weight,
                    double outside_weight = 1.0);

 protected:
  bool ResidualOf(const Eigen::Vector3d& q,
                  double* residuals,
                  Eigen::Matrix3d* dr_dq) const override;

 private:
  Eigen::Vector3d target_;
  Eigen::Matrix3d metric_;  // Rows: weight * n^T, or weight * (n n^T + ...).
  double outside_weight_ = 1.0;  // Point-to-plane only.
};

// Unsigned distance (pixels) from every pixel to the nearest mask pixel (0
// inside the mask), sampled bilinearly; beyond the image border the distance
// to the border is added, so the field stays continuous and keeps pulling.
class MaskDistanceMap {
 public:
  MaskDistanceMap() = default;
  // `mask`: nonzero = person. Must contain at least one person pixel.
  explicit MaskDistanceMap(const Image<uint8_t>& mask);

  int width() const { return width_; }
  int height() const { return height_; }
  // Value at (u, v) and optionally its gradient (pixel units).
  double Sample(double u, double v, Eigen::Vector2d* gradient = nullptr) const;
  double At(int x, int y) const {
    return distance_[static_cast<size_t>(y) * width_ + x];
  }

 private:
  int width_ = 0;
  int height_ = 0;
  std::vector<float> distance_;
};

// r = weight * D(project(cam_from_world * q)): zero while the point projects
// into the mask. Points behind the camera get no residual (r = 0).
class SilhouetteCost : public BodyPointCost {
 public:
  SilhouetteCost(const BodyFitModel& model,
                 const BodyStateCache* cache,
                 int frame,
                 BodyPoint point,
                 const MaskDistanceMap* mask_distance,
                 const CameraIntrinsics& camera,
                 const Eigen::Isometry3d& cam_from_world,
                 double weight);

 protected:
  bool ResidualOf(const Eigen::Vector3d& q,
                  double* residuals,
                  Eigen::Matrix3d* dr_dq) const override;

 private:
  const MaskDistanceMap* mask_distance_;
  CameraIntrinsics camera_;
  Eigen::Isometry3d cam_from_world_;
  double weight_;
};

// r = weight * (project(cam_from_world * q) - keypoint), pixels times weight
// (callers fold the detector's confidence into the weight).
class KeypointCost : public BodyPointCost {
 public:
  KeypointCost(const BodyFitModel& model,
               const BodyStateCache* cache,
               int frame,
               BodyPoint point,
               const Eigen::Vector2d& keypoint,
               const CameraIntrinsics& camera,
               const Eigen::Isometry3d& cam_from_world,
               double weight);

 protected:
  bool ResidualOf(const Eigen::Vector3d& q,
                  double* residuals,
                  Eigen::Matrix3d* dr_dq) const override;

 private:
  Eigen::Vector2d keypoint_;
  CameraIntrinsics camera_;
  Eigen::Isometry3d cam_from_world_;
  double weight_;
};

}  // namespace pina

#endif  // PINA_CERES_INIT_BODY_FIT_RESIDUALS_H_
