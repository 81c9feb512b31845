#include "pina_ceres/init/body_fitter.h"

#include <ceres/ceres.h>
#include <glog/logging.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <random>
#include <unordered_map>

#include "cost_functions/pose_residuals.h"
#include "pina_ceres/geometry/depth_renderer.h"
#include "pina_ceres/geometry/mesh_distance.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

// Nearest-point queries on a fixed point set: a hash grid of `cell` metres.
class PointGrid {
 public:
  PointGrid(const std::vector<Eigen::Vector3d>& points, double cell)
      : points_(points), cell_(cell) {
    for (int i = 0; i < static_cast<int>(points.size()); ++i) {
      cells_[Key(Cell(points[i]))].push_back(i);
    }
  }

  // Index of the nearest point within `radius`, or -1.
  int Nearest(const Eigen::Vector3d& query, double radius) const {
    const Eigen::Vector3i center = Cell(query);
    const int reach = static_cast<int>(std::ceil(radius / cell_));
    int best = -1;
    double best_distance2 = radius * radius;
    for (int dx = -reach; dx <= reach; ++dx) {
      for (int dy = -reach; dy <= reach; ++dy) {
        for (int dz = -reach; dz <= reach; ++dz) {
          const auto it =
              cells_.find(Key(center + Eigen::Vector3i(dx, dy, dz)));
          if (it == cells_.end()) continue;
          for (int i : it->second) {
            const double distance2 = (points_[i] - query).squaredNorm();
            if (distance2 < best_distance2) {
              best_distance2 = distance2;
              best = i;
            }
          }
        }
      }
    }
    return best;
  }

 private:
  Eigen::Vector3i Cell(const Eigen::Vector3d& p) const {
    return Eigen::Vector3i(static_cast<int>(std::floor(p.x() / cell_)),
                           static_cast<int>(std::floor(p.y() / cell_)),
                           static_cast<int>(std::floor(p.z() / cell_)));
  }
  static int64_t Key(const Eigen::Vector3i& c) {
    return ((static_cast<int64_t>(c.x()) & 0x1fffff) << 42) |
           ((static_cast<int64_t>(c.y()) & 0x1fffff) << 21) |
           (static_cast<int64_t>(c.z()) & 0x1fffff);
  }

  const std::vector<Eigen::Vector3d>& points_;
  double cell_;
  std::unordered_map<int64_t, std::vector<int>> cells_;
};

// Barycentric coordinates of `p` (on or near the triangle) in (a, b, c).
Eigen::Vector3d Barycentric(const Eigen::Vector3d& p,
                            const Eigen::Vector3d& a,
                            const Eigen::Vector3d& b,
                            const Eigen::Vector3d& c) {
  const Eigen::Vector3d v0 = b - a, v1 = c - a, v2 = p - a;
  const double d00 = v0.dot(v0), d01 = v0.dot(v1), d11 = v1.dot(v1);
  const double d20 = v2.dot(v0), d21 = v2.dot(v1);
  const double denominator = d00 * d11 - d01 * d01;
  if (std::abs(denominator) < 1e-20) return Eigen::Vector3d(1, 0, 0);
  double v = (d11 * d20 - d01 * d21) / denominator;
  double w = (d00 * d21 - d01 * d20) / denominator;
  v = std::clamp(v, 0.0, 1.0);
  w = std::clamp(w, 0.0, 1.0 - v);
  return Eigen::Vector3d(1 - v - w, v, w);
}

TriangleMesh MeshOf(const BodyModel& body,
                    const std::vector<Eigen::Vector3d>& vertices) {
  TriangleMesh mesh;
  mesh.vertices = vertices;
  mesh.faces.resize(body.faces.rows());
  for (int f = 0; f < body.faces.rows(); ++f) {
    mesh.faces[f] = body.faces.row(f).transpose();
  }
  return mesh;
}

double Seconds(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
      .count();
}

}  // namespace

FrameObservation MakeFrameObservation(
    const std::string& name,
    const std::vector<Eigen::Vector3d>& points_in_camera,
    const std::vector<Eigen::Vector2i>& pixels,
    const Image<uint8_t>* mask,
    const CameraIntrinsics& camera,
    const Eigen::Isometry3d& cam_from_world,
    int max_points,
    uint64_t seed) {
  PINA_INPUT_CHECK(!points_in_camera.empty(),
                   name,
                   ": the frame has no valid depth points to fit the body to");
  CHECK_GT(max_points, 0);
  FrameObservation frame;
  frame.name = name;
  std::vector<int> order(points_in_camera.size());
  std::iota(order.begin(), order.end(), 0);
  const int count =
      std::min<int>(max_points, static_cast<int>(points_in_camera.size()));
  std::mt19937_64 random(seed);
  for (int i = 0; i < count; ++i) {
    std::uniform_int_distribution<int> pick(i,
                                            static_cast<int>(order.size()) - 1);
    std::swap(order[i], order[pick(random)]);
  }
  const Eigen::Isometry3d world_from_cam = cam_from_world.inverse();
  frame.points.reserve(count);
  for (int i = 0; i < count; ++i) {
    frame.points.push_back(world_from_cam * points_in_camera[order[i]]);
  }
  if (mask != nullptr) {
    frame.mask_distance = std::make_shared<MaskDistanceMap>(*mask);
  } else {
    Image<uint8_t> valid(camera.width, camera.height);
    for (const Eigen::Vector2i& pixel : pixels) {
      valid.at(pixel.x(), pixel.y()) = 255;
    }
    frame.mask_distance = std::make_shared<MaskDistanceMap>(valid);
  }
  return frame;
}

// A Ceres problem under construction: the cache, the losses and the blocks
// the costs point to.
struct BodyFitter::ProblemParts {
  explicit ProblemParts(const BodyFitModel& model) : cache(model) {
    ceres::Problem::Options options;
    options.evaluation_callback = &cache;
    options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    problem = std::make_unique<ceres::Problem>(options);
  }
  ceres::LossFunction* ScaledCauchy(double scale, double weight) {
    losses.push_back(std::make_unique<ceres::ScaledLoss>(
        new ceres::CauchyLoss(scale), weight, ceres::TAKE_OWNERSHIP));
    return losses.back().get();
  }

  BodyStateCache cache;  // Must outlive the problem (declared first).
  std::vector<std::unique_ptr<ceres::LossFunction>> losses;
  std::vector<std::unique_ptr<FramePose>> fixed_neighbors;
  std::unique_ptr<ceres::Problem> problem;
};

BodyFitter::BodyFitter(const BodyModel& body,
                       const CameraIntrinsics& camera,
                       const Eigen::Isometry3d& cam_from_world,
                       const BodyFitOptions& options)
    : body_(body),
      fit_model_(body),
      camera_(camera),
      cam_from_world_(cam_from_world),
      options_(options),
      keypoint_sources_(Body25Mapping(body)) {
  for (int k = 0; k < kNumBody25Keypoints; ++k) {
    const Body25Source& source = keypoint_sources_[k];
    if (source.vertex >= 0) {
      keypoint_points_[k] = std::make_unique<BodyPoint>(
          BodyPoint::Vertex(fit_model_, source.vertex));
    } else if (!source.joints.empty()) {
      keypoint_points_[k] =
          std::make_unique<BodyPoint>(BodyPoint::JointMix(source.joints));
    }
  }
  dominant_joint_.resize(body.skinning_weights.rows());
  for (int v = 0; v < body.skinning_weights.rows(); ++v) {
    body.skinning_weights.row(v).maxCoeff(&dominant_joint_[v]);
    for (int j = dominant_joint_[v]; j >= 0; j = j > 0 ? body.parents[j] : -1) {
      ++subtree_vertices_[j];
    }
  }
}

std::array<double, kNumJoints> BodyFitter::HoldWeights(
    const std::vector<int>& visible_vertices) const {
  std::array<double, kNumJoints> weights{};
  if (options_.occluded_hold_weight <= 0 ||
      options_.occluded_visible_fraction <= 0) {
    return weights;
  }
  std::array<int, kNumJoints> visible{};
  for (int v : visible_vertices) {
    for (int j = dominant_joint_[v]; j >= 0;
         j = j > 0 ? body_.parents[j] : -1) {
      ++visible[j];
    }
  }
  for (int j = 1; j < kNumJoints; ++j) {
    if (subtree_vertices_[j] == 0) continue;
    const double fraction =
        static_cast<double>(visible[j]) / subtree_vertices_[j];
    weights[j] =
        options_.occluded_hold_weight *
        std::max(0.0, 1.0 - fraction / options_.occluded_visible_fraction);
  }
  return weights;
}

std::array<double, kNumJoints> BodyFitter::OccludedHoldWeights(
    const FrameObservation& frame,
    const FramePose& pose,
    const BetasVector& betas) const {
  // Through AddDataTerms, so the weights are exactly those of a fit.
  FramePose scratch_pose = pose;
  BetasVector scratch_betas = betas;
  ProblemParts parts(fit_model_);
  std::array<double, kNumJoints> weights;
  AddDataTerms(frame,
               options_.max_points,
               options_.max_visible_vertices,
               false,
               &scratch_pose,
               &scratch_betas,
               &parts,
               &weights);
  return weights;
}

int BodyFitter::Threads(int requested) const {
  if (requested > 0) return requested;
  return options_.num_threads > 0 ? options_.num_threads : NumThreads();
}

void BodyFitter::AddDataTerms(
    const FrameObservation& frame,
    int max_points,
    int max_visible,
    bool near_solution,
    FramePose* pose,
    BetasVector* betas,
    ProblemParts* parts,
    std::array<double, kNumJoints>* hold_weights) const {
  const bool clothing_aware = near_solution && options_.clothing_aware;
  const int index = parts->cache.AddFrame(
      pose->pose.data(), pose->translation.data(), betas->data());
  // The state AddFrame computed (no further AddFrame before its last use).
  const BodyState& state = parts->cache.state(index);
  TriangleMesh mesh = MeshOf(body_, PosedVertices(fit_model_, state));
  const std::vector<double*> blocks = {
      pose->pose.data(), pose->translation.data(), betas->data()};
  ceres::Problem& problem = *parts->problem;

  // Point-to-surface: observed points to their closest body points.
  const MeshDistanceField field(mesh);
  const int num_points =
      std::min(max_points, static_cast<int>(frame.points.size()));
  ceres::LossFunction* surface_loss = parts->ScaledCauchy(
      options_.robust_scale, options_.point_to_surface_weight / num_points);
  ceres::LossFunction* surface_outside_loss =
      clothing_aware
          ? parts->ScaledCauchy(options_.outside_robust_scale,
                                options_.point_to_surface_weight / num_points)
          : surface_loss;
  const double outside_margin = clothing_aware && options_.clothing_margin > 0
                                    ? options_.clothing_margin
                                    : std::numeric_limits<double>::infinity();
  const double outside_weight = clothing_aware ? options_.outside_weight : 1.0;
  for (int i = 0; i < num_points; ++i) {
    const Eigen::Vector3d& point = frame.points[i];
    const MeshDistanceField::Closest closest = field.ClosestPoint(point);
    const Eigen::Vector3d normal =
        field.PseudoNormal(closest.face, closest.feature);
    const double outside = normal.dot(point - closest.point);
    if (outside > outside_margin) continue;
    const Eigen::Vector3i corners = mesh.faces[closest.face];
    const Eigen::Vector3d barycentric = Barycentric(closest.point,
                                                    mesh.vertices[corners[0]],
                                                    mesh.vertices[corners[1]],
                                                    mesh.vertices[corners[2]]);
    problem.AddResidualBlock(
        new PointDistanceCost(
            fit_model_,
            &parts->cache,
            index,
            BodyPoint::OnTriangle(fit_model_, corners, barycentric),
            point,
            normal,
            options_.tangent_weight,
            1.0,
            outside_weight),
        outside > 0 ? surface_outside_loss : surface_loss,
        blocks);
  }

  // Visible vertices: facing the camera and not behind the rendered body.
  const double scale = std::min(
      1.0,
      static_cast<double>(options_.visibility_render_width) / camera_.width);
  CameraIntrinsics small = camera_;
  small.width =
      std::max(2, static_cast<int>(std::round(camera_.width * scale)));
  small.height =
      std::max(2, static_cast<int>(std::round(camera_.height * scale)));
  small.fx *= scale;
  small.fy *= scale;
  small.cx = (camera_.cx + 0.5) * scale - 0.5;
  small.cy = (camera_.cy + 0.5) * scale - 0.5;
  const DepthRender render = RenderDepth(mesh, small, cam_from_world_);
  mesh.ComputeVertexNormals();
  const Eigen::Vector3d camera_center = cam_from_world_.inverse().translation();
  std::vector<int> visible;
  double depth_sum = 0;
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    const Eigen::Vector3d& x = mesh.vertices[v];
    if (mesh.vertex_normals[v].dot(camera_center - x) <= 0) continue;
    const Eigen::Vector3d in_camera = cam_from_world_ * x;
    if (in_camera.z() <= 0) continue;
    const Eigen::Vector2d pixel = small.Project(in_camera);
    const int px = static_cast<int>(std::round(pixel.x()));
    const int py = static_cast<int>(std::round(pixel.y()));
    if (px < 0 || py < 0 || px >= small.width || py >= small.height) continue;
    const float rendered = render.depth_at(px, py);
    if (rendered <= 0 ||
        in_camera.z() > rendered + options_.occlusion_tolerance) {
      continue;
    }
    visible.push_back(v);
    depth_sum += in_camera.z();
  }
  if (hold_weights != nullptr) *hold_weights = HoldWeights(visible);
  if (!visible.empty()) {
    // Metres per pixel at the body's depth: pixel residuals in metres.
    const double metres_per_pixel =
        depth_sum / visible.size() / (0.5 * (camera_.fx + camera_.fy));
    const int stride = std::max<int>(
        1, (static_cast<int>(visible.size()) + max_visible - 1) / max_visible);
    std::vector<int> samples;
    for (size_t i = 0; i < visible.size(); i += stride) {
      samples.push_back(visible[i]);
    }
    const PointGrid grid(frame.points, 0.05);
    struct Pair {
      int vertex;
      int point;
      bool outside;
    };
    std::vector<Pair> pairs;
    for (int v : samples) {
      const int nearest =
          grid.Nearest(mesh.vertices[v], options_.max_neighbor_distance);
      if (nearest < 0) continue;
      const double outside = mesh.vertex_normals[v].normalized().dot(
          frame.points[nearest] - mesh.vertices[v]);
      if (outside > outside_margin) continue;
      pairs.push_back({v, nearest, outside > 0});
    }
    if (!pairs.empty() && options_.body_to_observation_weight > 0) {
      ceres::LossFunction* loss = parts->ScaledCauchy(
          options_.robust_scale,
          options_.body_to_observation_weight / pairs.size());
      ceres::LossFunction* outside_loss =
          clothing_aware
              ? parts->ScaledCauchy(
                    options_.outside_robust_scale,
                    options_.body_to_observation_weight / pairs.size())
              : loss;
      for (const Pair& pair : pairs) {
        const int v = pair.vertex;
        const int nearest = pair.point;
        problem.AddResidualBlock(
            new PointDistanceCost(fit_model_,
                                  &parts->cache,
                                  index,
                                  BodyPoint::Vertex(fit_model_, v),
                                  frame.points[nearest],
                                  mesh.vertex_normals[v],
                                  options_.tangent_weight,
                                  1.0,
                                  outside_weight),
            pair.outside ? outside_loss : loss,
            blocks);
      }
    }
    if (frame.mask_distance != nullptr && options_.silhouette_weight > 0) {
      ceres::LossFunction* loss = parts->ScaledCauchy(
          options_.robust_scale, options_.silhouette_weight / samples.size());
      for (int v : samples) {
        problem.AddResidualBlock(
            new SilhouetteCost(fit_model_,
                               &parts->cache,
                               index,
                               BodyPoint::Vertex(fit_model_, v),
                               frame.mask_distance.get(),
                               camera_,
                               cam_from_world_,
                               metres_per_pixel),
            loss,
            blocks);
      }
    }
    if (frame.has_keypoints && options_.keypoint_weight > 0) {
      ceres::LossFunction* loss =
          parts->ScaledCauchy(options_.robust_scale,
                              options_.keypoint_weight / kNumBody25Keypoints);
      for (int k = 0; k < kNumBody25Keypoints; ++k) {
        const double confidence = frame.keypoints.confidence[k];
        if (keypoint_points_[k] == nullptr ||
            confidence < options_.min_keypoint_confidence) {
          continue;
        }
        problem.AddResidualBlock(
            new KeypointCost(fit_model_,
                             &parts->cache,
                             index,
                             *keypoint_points_[k],
                             frame.keypoints.pixel[k],
                             camera_,
                             cam_from_world_,
                             std::sqrt(confidence) * metres_per_pixel),
            loss,
            blocks);
      }
    }
  }
}

void BodyFitter::AddPrior(FramePose* pose, ProblemParts* parts) const {
  parts->problem->AddResidualBlock(
      new PosePriorCost(options_.pose_prior), nullptr, pose->pose.data());
}

double BodyFitter::FitFrame(const FrameObservation& frame,
                            const std::vector<const FramePose*>& neighbors,
                            int outer_iterations,
                            int inner_iterations,
                            int first_margin_iteration,
                            bool fit_shape,
                            int num_threads,
                            FramePose* pose,
                            BetasVector* betas) const {
  double cost = 0;
  // Occluded joints stay near the frame's start or the neighbours' mean.
  FramePose hold_reference = *pose;
  if (!neighbors.empty()) {
    hold_reference.pose.setZero();
    for (const FramePose* neighbor : neighbors) {
      hold_reference.pose += neighbor->pose / neighbors.size();
    }
  }
  for (int outer = 0; outer < outer_iterations; ++outer) {
    ProblemParts parts(fit_model_);
    std::array<double, kNumJoints> hold_weights;
    AddDataTerms(frame,
                 options_.max_points,
                 options_.max_visible_vertices,
                 outer >= first_margin_iteration,
                 pose,
                 betas,
                 &parts,
                 &hold_weights);
    AddPrior(pose, &parts);
    ceres::Problem& problem = *parts.problem;
    if (options_.occluded_hold_weight > 0) {
      problem.AddResidualBlock(new JointHoldCost(hold_weights),
                               nullptr,
                               hold_reference.pose.data(),
                               pose->pose.data());
      problem.SetParameterBlockConstant(hold_reference.pose.data());
    }
    const PoseResidualWeights temporal{options_.temporal_rotation_weight,
                                       options_.temporal_translation_weight};
    for (const FramePose* neighbor : neighbors) {
      parts.fixed_neighbors.push_back(std::make_unique<FramePose>(*neighbor));
      FramePose* fixed = parts.fixed_neighbors.back().get();
      problem.AddResidualBlock(new TemporalSmoothnessCost(temporal),
                               nullptr,
                               fixed->pose.data(),
                               fixed->translation.data(),
                               pose->pose.data(),
                               pose->translation.data());
      problem.SetParameterBlockConstant(fixed->pose.data());
      problem.SetParameterBlockConstant(fixed->translation.data());
    }
    if (fit_shape) {
      problem.AddResidualBlock(new ShapePriorCost(options_.shape_prior_weight),
                               nullptr,
                               betas->data());
    } else {
      problem.SetParameterBlockConstant(betas->data());
    }
    ceres::Solver::Options solver;
    solver.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
    solver.max_num_iterations = inner_iterations;
    solver.num_threads = Threads(num_threads);
    solver.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    ceres::Solve(solver, &problem, &summary);
    cost = summary.final_cost;
  }
  return cost;
}

FramePose BodyFitter::AutomaticStart(const FrameObservation& frame,
                                     const PoseVector& body_pose,
                                     const BetasVector& betas) const {
  CHECK(!frame.points.empty());
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : frame.points) centroid += p;
  centroid /= frame.points.size();
  const Eigen::Isometry3d world_from_cam = cam_from_world_.inverse();
  const Eigen::Vector3d up =
      (world_from_cam.linear() * Eigen::Vector3d(0, -1, 0)).normalized();
  const Eigen::Vector3d view =
      (centroid - world_from_cam.translation()).normalized();
  Eigen::Vector3d forward = -(view - view.dot(up) * up);
  if (forward.norm() < 1e-6) forward = up.unitOrthogonal();
  forward.normalize();
  Eigen::Matrix3d facing;  // Body axes (left, up, forward) in the world.
  facing.col(0) = up.cross(forward);
  facing.col(1) = up;
  facing.col(2) = forward;

  BodyState rest_state;
  PoseVector zero = PoseVector::Zero();
  const Eigen::Vector3d no_translation = Eigen::Vector3d::Zero();
  ComputeBodyState(fit_model_,
                   zero.data(),
                   no_translation.data(),
                   betas.data(),
                   false,
                   &rest_state);
  const Eigen::Vector3d pelvis = rest_state.joint[0];
  // The visible surface lies in front of the body's axis.
  const Eigen::Vector3d body_center = centroid + 0.08 * view;

  FramePose best;
  double best_cost = std::numeric_limits<double>::infinity();
  const int candidates = std::max(1, options_.num_yaw_candidates);
  for (int k = 0; k < candidates; ++k) {
    const double yaw = 2.0 * M_PI * k / candidates;
    const Eigen::AngleAxisd orientation(
        Eigen::AngleAxisd(yaw, up).toRotationMatrix() * facing);
    FramePose candidate;
    candidate.pose = body_pose;
    candidate.pose.head<3>() = orientation.angle() * orientation.axis();
    candidate.translation = body_center - pelvis;
    BetasVector candidate_betas = betas;
    const double cost = FitFrame(frame,
                                 {},
                                 options_.search_outer_iterations,
                                 options_.search_inner_iterations,
                                 options_.search_outer_iterations,
                                 false,
                                 0,
                                 &candidate,
                                 &candidate_betas);
    if (options_.verbose) {
      VLOG(1) << frame.name << ": start yaw " << yaw * 180 / M_PI
              << " deg, cost " << cost;
    }
    const double biased =
        cost * (1 + options_.facing_bias * 0.5 * (1 - std::cos(yaw)));
    if (biased < best_cost) {
      best_cost = biased;
      best = candidate;
    }
  }
  return best;
}

double BodyFitter::FitRms(const FrameObservation& frame,
                          const FramePose& pose,
                          const BetasVector& betas,
                          double* inlier_fraction) const {
  BodyState state;
  ComputeBodyState(fit_model_,
                   pose.pose.data(),
                   pose.translation.data(),
                   betas.data(),
                   false,
                   &state);
  const MeshDistanceField field(
      MeshOf(body_, PosedVertices(fit_model_, state)));
  std::vector<double> squared;
  squared.reserve(frame.points.size());
  // Outside the body, clothing explains up to clothing_margin.
  const double outside_limit =
      options_.clothing_aware && options_.clothing_margin > 0
          ? options_.clothing_margin
          : std::numeric_limits<double>::infinity();
  const double inlier_distance =
      options_.clothing_margin > 0 ? options_.clothing_margin : 0.03;
  int inliers = 0;
  for (const Eigen::Vector3d& p : frame.points) {
    const double signed_distance = field.SignedDistance(p);
    inliers += std::abs(signed_distance) <= inlier_distance;
    const double d = signed_distance < 0
                         ? -signed_distance
                         : std::min(signed_distance, outside_limit);
    squared.push_back(d * d);
  }
  const size_t count = std::max<size_t>(
      1,
      static_cast<size_t>(
          std::ceil(options_.fit_error_fraction * squared.size())));
  if (inlier_fraction != nullptr) {
    *inlier_fraction =
        static_cast<double>(inliers) / std::max<size_t>(1, squared.size());
  }
  std::nth_element(
      squared.begin(), squared.begin() + (count - 1), squared.end());
  double sum = 0;
  for (size_t i = 0; i < count; ++i) sum += squared[i];
  return std::sqrt(sum / count);
}

void BodyFitter::FitJointly(const std::vector<FrameObservation>& frames,
                            const std::vector<bool>& use,
                            std::vector<FramePose>* poses,
                            BetasVector* betas) const {
  CHECK_EQ(frames.size(), poses->size());
  CHECK_EQ(frames.size(), use.size());
  const PoseResidualWeights temporal{options_.temporal_rotation_weight,
                                     options_.temporal_translation_weight};
  for (int outer = 0; outer < options_.joint_outer_iterations; ++outer) {
    ProblemParts parts(fit_model_);
    ceres::Problem& problem = *parts.problem;
    int previous = -1;
    std::array<double, kNumJoints> previous_hold{};
    for (size_t f = 0; f < frames.size(); ++f) {
      if (!use[f]) continue;
      FramePose* pose = &(*poses)[f];
      std::array<double, kNumJoints> hold;
      AddDataTerms(
          frames[f],
          options_.joint_max_points,
          std::max(1,
                   options_.max_visible_vertices * options_.joint_max_points /
                       std::max(1, options_.max_points)),
          true,
          pose,
          betas,
          &parts,
          &hold);
      AddPrior(pose, &parts);
      if (previous >= 0 && static_cast<int>(f) == previous + 1) {
        FramePose* before = &(*poses)[previous];
        problem.AddResidualBlock(new TemporalSmoothnessCost(temporal),
                                 nullptr,
                                 before->pose.data(),
                                 before->translation.data(),
                                 pose->pose.data(),
                                 pose->translation.data());
        if (options_.occluded_hold_weight > 0) {
          // A joint hidden in either frame moves little between them.
          std::array<double, kNumJoints> pair_hold;
          for (int j = 0; j < kNumJoints; ++j) {
            pair_hold[j] = std::max(hold[j], previous_hold[j]);
          }
          problem.AddResidualBlock(new JointHoldCost(pair_hold),
                                   nullptr,
                                   before->pose.data(),
                                   pose->pose.data());
        }
      }
      previous = static_cast<int>(f);
      previous_hold = hold;
    }
    if (previous < 0) return;
    if (options_.fit_shape) {
      problem.AddResidualBlock(new ShapePriorCost(options_.shape_prior_weight),
                               nullptr,
                               betas->data());
    } else {
      problem.SetParameterBlockConstant(betas->data());
    }
    ceres::Solver::Options solver;
    solver.linear_solver_type =
        ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE)
            ? ceres::SPARSE_NORMAL_CHOLESKY
            : ceres::DENSE_NORMAL_CHOLESKY;
    solver.max_num_iterations = options_.joint_inner_iterations;
    solver.num_threads = Threads(0);
    solver.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    ceres::Solve(solver, &problem, &summary);
    if (options_.verbose) {
      LOG(INFO) << "joint pass " << outer + 1 << "/"
                << options_.joint_outer_iterations << ": cost "
                << summary.initial_cost << " -> " << summary.final_cost << ", "
                << summary.iterations.size() << " iterations, "
                << summary.total_time_in_seconds << " s";
    }
  }
}

BodyFitResult BodyFitter::Fit(const std::vector<FrameObservation>& frames,
                              const FramePose* first_pose,
                              const Eigen::VectorXd& initial_betas) const {
  CHECK(!frames.empty());
  const auto start = std::chrono::steady_clock::now();
  const int num_frames = static_cast<int>(frames.size());
  BetasVector betas = BetasVector::Zero();
  for (int b = 0; b < std::min<int>(kFitBetas, initial_betas.size()); ++b) {
    betas[b] = initial_betas[b];
  }
  std::vector<FramePose> poses(num_frames);
  std::vector<double> rms(num_frames, 0.0);
  std::vector<bool> valid(num_frames, true);

  const auto track = [&](int f, const FramePose& from, bool fit_shape) {
    FramePose pose = from;
    FitFrame(frames[f],
             {},
             options_.outer_iterations,
             options_.inner_iterations,
             1,
             fit_shape,
             0,
             &pose,
             &betas);
    return pose;
  };

  // Frame 0.
  FramePose first = first_pose != nullptr
                        ? *first_pose
                        : AutomaticStart(frames[0], NaturalPose(), betas);
  poses[0] = track(0, first, false);
  if (options_.fit_shape) poses[0] = track(0, poses[0], true);
  rms[0] = FitRms(frames[0], poses[0], betas);
  BodyFitResult result;
  result.first_frame_seconds = Seconds(start);
  if (options_.verbose) {
    LOG(INFO) << "frame 1/" << num_frames << " (" << frames[0].name
              << "): fit rms " << 1e3 * rms[0] << " mm, "
              << result.first_frame_seconds << " s";
  }

  // Tracking: each frame from the last good one (extrapolated with the
  // motion between the two frames before, when both are good); failures
  // re-initialised.
  int last_good = rms[0] <= options_.max_fit_rms ? 0 : -1;
  double rms_sum = rms[0];
  for (int f = 1; f < num_frames; ++f) {
    const auto frame_start = std::chrono::steady_clock::now();
    const FramePose& from = poses[last_good >= 0 ? last_good : f - 1];
    FramePose predicted = from;
    if (last_good == f - 1 && f >= 2 && rms[f - 2] <= options_.max_fit_rms) {
      predicted.pose += poses[f - 1].pose - poses[f - 2].pose;
      predicted.translation +=
          poses[f - 1].translation - poses[f - 2].translation;
    }
    poses[f] = track(f, predicted, false);
    rms[f] = FitRms(frames[f], poses[f], betas);
    const double reinit_rms =
        std::max(options_.reinit_min_rms, options_.reinit_factor * rms_sum / f);
    if (rms[f] > reinit_rms) {
      // First the natural body pose at the tracked placement, then the full
      // automatic start.
      FramePose natural = poses[f];
      natural.pose.tail<kNumBodyPoseParameters>() =
          NaturalPose().tail<kNumBodyPoseParameters>();
      // (pose, fit error) of each retry.
      std::vector<std::pair<FramePose, double>> retries;
      const FramePose from_natural = track(f, natural, false);
      retries.emplace_back(from_natural,
                           FitRms(frames[f], from_natural, betas));
      if (retries[0].second > reinit_rms) {
        const FramePose automatic =
            track(f, AutomaticStart(frames[f], NaturalPose(), betas), false);
        retries.emplace_back(automatic, FitRms(frames[f], automatic, betas));
      }
      for (const auto& [retry, retry_rms] : retries) {
        if (options_.verbose) {
          LOG(INFO) << frames[f].name << ": fit rms " << 1e3 * rms[f]
                    << " mm above " << 1e3 * reinit_rms
                    << " mm, re-initialised: " << 1e3 * retry_rms << " mm";
        }
        if (retry_rms < rms[f]) {
          poses[f] = retry;
          rms[f] = retry_rms;
        }
      }
    }
    rms_sum += rms[f];
    if (rms[f] <= options_.max_fit_rms) last_good = f;
    if (options_.verbose) {
      LOG(INFO) << "frame " << f + 1 << "/" << num_frames << " ("
                << frames[f].name << "): fit rms " << 1e3 * rms[f] << " mm, "
                << Seconds(frame_start) << " s";
    }
  }

  // Refinement: every frame against its tracked neighbours, in parallel.
  if (options_.refine_in_parallel && num_frames > 1 &&
      options_.refine_outer_iterations > 0) {
    const std::vector<FramePose> tracked = poses;
    const std::vector<double> tracked_rms = rms;
    ParallelFor(0, num_frames, [&](int64_t f) {
      std::vector<const FramePose*> neighbors;
      if (f > 0 && tracked_rms[f - 1] <= options_.max_fit_rms) {
        neighbors.push_back(&tracked[f - 1]);
      }
      if (f + 1 < num_frames && tracked_rms[f + 1] <= options_.max_fit_rms) {
        neighbors.push_back(&tracked[f + 1]);
      }
      FramePose pose = tracked[f];
      BetasVector frame_betas = betas;
      FitFrame(frames[f],
               neighbors,
               options_.refine_outer_iterations,
               options_.inner_iterations,
               0,
               false,
               1,
               &pose,
               &frame_betas);
      const double refined_rms = FitRms(frames[f], pose, betas);
      if (refined_rms < tracked_rms[f] + 1e-3) {
        poses[f] = pose;
        rms[f] = refined_rms;
      }
    });
  }

  // Joint pass: all frames that fit and the shared shape.
  if (options_.joint_pass) {
    std::vector<bool> use(num_frames);
    for (int f = 0; f < num_frames; ++f) {
      use[f] = rms[f] <= options_.max_fit_rms;
    }
    FitJointly(frames, use, &poses, &betas);
  }
  std::vector<double> inliers(num_frames, 0.0);
  ParallelFor(0, num_frames, [&](int64_t f) {
    rms[f] = FitRms(frames[f], poses[f], betas, &inliers[f]);
  });

  result.poses.poses.resize(num_frames);
  result.poses.translations.resize(num_frames);
  for (int f = 0; f < num_frames; ++f) {
    result.poses.poses[f] = poses[f].pose;
    result.poses.translations[f] = poses[f].translation;
    valid[f] = rms[f] <= options_.max_fit_rms &&
               inliers[f] >= options_.min_inlier_fraction;
    if (!valid[f]) {
      LOG(WARNING) << frames[f].name << ": could not be fitted (fit rms "
                   << 1e3 * rms[f] << " mm, limit "
                   << 1e3 * options_.max_fit_rms << " mm; " << 100 * inliers[f]
                   << "% of the points near the body, "
                   << "minimum " << 100 * options_.min_inlier_fraction
                   << "%); marked invalid";
    }
  }
  const int num_betas = std::max(1, fit_model_.num_active_betas());
  result.poses.betas = betas.head(num_betas);
  result.valid = valid;
  result.fit_rms = rms;
  result.inlier_fraction = inliers;
  result.total_seconds = Seconds(start);
  return result;
}

}  // namespace pina
