#include "pina_ceres/init/body_fit_residuals.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <utility>

#include "pina_ceres/util/error.h"

namespace pina {

BodyPointCost::BodyPointCost(const BodyFitModel& model,
                             const BodyStateCache* cache,
                             int frame,
                             BodyPoint point,
                             int num_residuals)
    : model_(model), cache_(cache), frame_(frame), point_(std::move(point)) {
  CHECK_GE(num_residuals, 1);
  CHECK_LE(num_residuals, 3);
  set_num_residuals(num_residuals);
  mutable_parameter_block_sizes()->assign(
      {kNumPoseParameters, kFitTranslation, kFitBetas});
}

bool BodyPointCost::Evaluate(double const* const* parameters,
                             double* residuals,
                             double** jacobians) const {
  const bool want_jacobians =
      jacobians != nullptr &&
      (jacobians[0] != nullptr || jacobians[1] != nullptr ||
       jacobians[2] != nullptr);
  const BodyState* state = nullptr;
  std::unique_ptr<BodyState> own_state;
  if (cache_ != nullptr) {
    const BodyState& cached = cache_->state(frame_);
    if (cached.Matches(parameters[0], parameters[1], parameters[2]) &&
        (!want_jacobians || cached.has_derivatives)) {
      state = &cached;
    }
  }
  if (state == nullptr) {
    own_state = std::make_unique<BodyState>();
    ComputeBodyState(model_,
                     parameters[0],
                     parameters[1],
                     parameters[2],
                     want_jacobians,
                     own_state.get());
    state = own_state.get();
  }
  Eigen::Vector3d q;
  FitJacobian dq;
  point_.Evaluate(*state, &q, want_jacobians ? &dq : nullptr);
  Eigen::Matrix3d dr_dq = Eigen::Matrix3d::Zero();
  if (!ResidualOf(q, residuals, want_jacobians ? &dr_dq : nullptr)) {
    return false;
  }
  if (!want_jacobians) return true;
  const int m = num_residuals();
  // Fixed-size product (rows past m are zero and not copied).
  const FitJacobian full = dr_dq * dq;
  const int offsets[3] = {0, kFitTranslationOffset, kFitBetasOffset};
  const int sizes[3] = {kNumPoseParameters, kFitTranslation, kFitBetas};
  for (int block = 0; block < 3; ++block) {
    if (jacobians[block] == nullptr) continue;
    Eigen::Map<
        Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        jacobians[block], m, sizes[block]) =
        full.block(0, offsets[block], m, sizes[block]);
  }
  return true;
}

PointDistanceCost::PointDistanceCost(const BodyFitModel& model,
                                     const BodyStateCache* cache,
                                     int frame,
                                     BodyPoint point,
                                     const Eigen::Vector3d& target,
                                     const Eigen::Vector3d& normal,
                                     double tangent_weight,
                                     double weight,
                                     double outside_weight)
    : BodyPointCost(
          model, cache, frame, std::move(point), tangent_weight > 0 ? 3 : 1),
      target_(target),
      outside_weight_(outside_weight) {
  const Eigen::Vector3d n = normal.normalized();
  const Eigen::Matrix3d along = n * n.transpose();
  if (tangent_weight > 0) {
    metric_ = weight *
              (along + tangent_weight * (Eigen::Matrix3d::Identity() - along));
  } else {
    metric_.setZero();
    metric_.row(0) = weight * n.transpose();
  }
}

bool PointDistanceCost::ResidualOf(const Eigen::Vector3d& q,
                                   double* residuals,
                                   Eigen::Matrix3d* dr_dq) const {
  const Eigen::Vector3d r = metric_ * (q - target_);
  // metric_ row 0 is weight * n^T, so r[0] = -weight * d.
  const double scale = num_residuals() == 1 && r[0] < 0 ? outside_weight_ : 1.0;
  // At most 3 rows (a bound GCC cannot see from num_residuals()).
  for (int i = 0; i < std::min(num_residuals(), 3); ++i) {
    residuals[i] = scale * r[i];
  }
  if (dr_dq != nullptr) *dr_dq = scale * metric_;
  return true;
}

MaskDistanceMap::MaskDistanceMap(const Image<uint8_t>& mask)
    : width_(mask.width), height_(mask.height) {
  CHECK_EQ(mask.channels, 1);
  // distanceTransform measures the distance to the nearest zero pixel, so the
  // person pixels are the zeros.
  cv::Mat outside(height_, width_, CV_8UC1);
  bool any_person = false;
  for (int y = 0; y < height_; ++y) {
    for (int x = 0; x < width_; ++x) {
      const bool person = mask.at(x, y) != 0;
      any_person = any_person || person;
      outside.at<uint8_t>(y, x) = person ? 0 : 255;
    }
  }
  PINA_INPUT_CHECK(any_person, "the person mask is empty");
  cv::Mat distance;
  cv::distanceTransform(outside, distance, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  distance_.resize(static_cast<size_t>(width_) * height_);
  for (int y = 0; y < height_; ++y) {
    for (int x = 0; x < width_; ++x) {
      distance_[static_cast<size_t>(y) * width_ + x] = distance.at<float>(y, x);
    }
  }
}

double MaskDistanceMap::Sample(double u,
                               double v,
                               Eigen::Vector2d* gradient) const {
  CHECK_GT(width_, 1);
  CHECK_GT(height_, 1);
  // Outside the image: clamp, and add the distance to the border (slope 1).
  const double cu = std::clamp(u, 0.0, width_ - 1.0);
  const double cv = std::clamp(v, 0.0, height_ - 1.0);
  const int x0 = std::min(static_cast<int>(std::floor(cu)), width_ - 2);
  const int y0 = std::min(static_cast<int>(std::floor(cv)), height_ - 2);
  const double fx = cu - x0;
  const double fy = cv - y0;
  const double d00 = At(x0, y0), d10 = At(x0 + 1, y0);
  const double d01 = At(x0, y0 + 1), d11 = At(x0 + 1, y0 + 1);
  double value =
      (1 - fy) * ((1 - fx) * d00 + fx * d10) + fy * ((1 - fx) * d01 + fx * d11);
  double du = (1 - fy) * (d10 - d00) + fy * (d11 - d01);
  double dv = (1 - fx) * (d01 - d00) + fx * (d11 - d10);
  if (u != cu) {
    value += std::abs(u - cu);
    du = u < cu ? -1.0 : 1.0;
  }
  if (v != cv) {
    value += std::abs(v - cv);
    dv = v < cv ? -1.0 : 1.0;
  }
  if (gradient != nullptr) *gradient = Eigen::Vector2d(du, dv);
  return value;
}

namespace {

// Pixel of `point_in_world` and d pixel / d point (2 x 3); false behind the
// camera.
bool ProjectWithJacobian(const CameraIntrinsics& camera,
                         const Eigen::Isometry3d& cam_from_world,
                         const Eigen::Vector3d& point_in_world,
                         Eigen::Vector2d* pixel,
                         Eigen::Matrix<double, 2, 3>* jacobian) {
  const Eigen::Vector3d p = cam_from_world * point_in_world;
  if (p.z() < 1e-3) return false;
  const double inv_z = 1.0 / p.z();
  *pixel = Eigen::Vector2d(camera.fx * p.x() * inv_z + camera.cx,
                           camera.fy * p.y() * inv_z + camera.cy);
  if (jacobian != nullptr) {
    Eigen::Matrix<double, 2, 3> d_cam;
    d_cam << camera.fx * inv_z, 0, -camera.fx * p.x() * inv_z * inv_z, 0,
        camera.fy * inv_z, -camera.fy * p.y() * inv_z * inv_z;
    *jacobian = d_cam * cam_from_world.linear();
  }
  return true;
}

}  // namespace

SilhouetteCost::SilhouetteCost(const BodyFitModel& model,
                               const BodyStateCache* cache,
                               int frame,
                               BodyPoint point,
                               const MaskDistanceMap* mask_distance,
                               const CameraIntrinsics& camera,
                               const Eigen::Isometry3d& cam_from_world,
                               double weight)
    : BodyPointCost(model, cache, frame, std::move(point), 1),
      mask_distance_(mask_distance),
      camera_(camera),
      cam_from_world_(cam_from_world),
      weight_(weight) {
  CHECK(mask_distance != nullptr);
}

bool SilhouetteCost::ResidualOf(const Eigen::Vector3d& q,
                                double* residuals,
                                Eigen::Matrix3d* dr_dq) const {
  Eigen::Vector2d pixel;
  Eigen::Matrix<double, 2, 3> d_pixel;
  if (!ProjectWithJacobian(camera_,
                           cam_from_world_,
                           q,
                           &pixel,
                           dr_dq != nullptr ? &d_pixel : nullptr)) {
    residuals[0] = 0;
    if (dr_dq != nullptr) dr_dq->setZero();
    return true;
  }
  Eigen::Vector2d gradient;
  residuals[0] =
      weight_ * mask_distance_->Sample(pixel.x(), pixel.y(), &gradient);
  if (dr_dq != nullptr) {
    dr_dq->setZero();
    dr_dq->row(0) = weight_ * gradient.transpose() * d_pixel;
  }
  return true;
}

KeypointCost::KeypointCost(const BodyFitModel& model,
                           const BodyStateCache* cache,
                           int frame,
                           BodyPoint point,
                           const Eigen::Vector2d& keypoint,
                           const CameraIntrinsics& camera,
                           const Eigen::Isometry3d& cam_from_world,
                           double weight)
    : BodyPointCost(model, cache, frame, std::move(point), 2),
      keypoint_(keypoint),
      camera_(camera),
      cam_from_world_(cam_from_world),
      weight_(weight) {}

bool KeypointCost::ResidualOf(const Eigen::Vector3d& q,
                              double* residuals,
                              Eigen::Matrix3d* dr_dq) const {
  Eigen::Vector2d pixel;
  Eigen::Matrix<double, 2, 3> d_pixel;
  if (!ProjectWithJacobian(camera_,
                           cam_from_world_,
                           q,
                           &pixel,
                           dr_dq != nullptr ? &d_pixel : nullptr)) {
    return false;  // Behind the camera: let the solver step back.
  }
  residuals[0] = weight_ * (pixel.x() - keypoint_.x());
  residuals[1] = weight_ * (pixel.y() - keypoint_.y());
  if (dr_dq != nullptr) {
    dr_dq->setZero();
    dr_dq->topRows<2>() = weight_ * d_pixel;
  }
  return true;
}

}  // namespace pina
