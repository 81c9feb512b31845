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
#include "pina_ceres/geometry/triangle.h"
#include "pina_ceres/init/body_visibility.h"
#include "pina_ceres/init/pose_library.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

constexpr double kDegree = M_PI / 180.0;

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

// The next frame's start from the last two: the root, its translation and
// the joints `observed` in the last frame continue at their velocity; hidden
// joints stay where they were (extrapolating them would let them drift a
// little further every frame while nothing corrects them).
FramePose Extrapolate(const FramePose& last,
                      const FramePose& before,
                      const std::array<bool, kNumJoints>& observed) {
  FramePose predicted = last;
  predicted.translation += last.translation - before.translation;
  for (int j = 0; j < kNumJoints; ++j) {
    if (j == 0 || observed[j]) {
      predicted.pose.segment<3>(3 * j) +=
          last.pose.segment<3>(3 * j) - before.pose.segment<3>(3 * j);
    }
  }
  return predicted;
}

double Seconds(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
      .count();
}

}  // namespace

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

std::array<double, kNumJoints> BodyFitter::SeenFractions(
    const std::vector<int>& seen_vertices) const {
  std::array<int, kNumJoints> seen{};
  for (int v : seen_vertices) {
    for (int j = dominant_joint_[v]; j >= 0;
         j = j > 0 ? body_.parents[j] : -1) {
      ++seen[j];
    }
  }
  std::array<double, kNumJoints> fractions{};
  for (int j = 0; j < kNumJoints; ++j) {
    fractions[j] = subtree_vertices_[j] > 0
                       ? static_cast<double>(seen[j]) / subtree_vertices_[j]
                       : 0.0;
  }
  return fractions;
}

std::array<double, kNumJoints> BodyFitter::HoldWeights(
    const std::vector<int>& seen_vertices) const {
  std::array<double, kNumJoints> weights{};
  if (options_.occluded_hold_weight <= 0 ||
      options_.occluded_visible_fraction <= 0) {
    return weights;
  }
  const std::array<double, kNumJoints> fractions = SeenFractions(seen_vertices);
  for (int j = 1; j < kNumJoints; ++j) {
    if (subtree_vertices_[j] == 0) continue;
    weights[j] =
        options_.occluded_hold_weight *
        std::max(0.0, 1.0 - fractions[j] / options_.occluded_visible_fraction);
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
  TriangleMesh mesh = BodyMesh(body_, PosedVertices(fit_model_, state));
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
    const Eigen::Vector3d barycentric =
        BarycentricCoordinates(closest.point,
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

  // Visible vertices (all of them for a whole-surface observation) and,
  // against a depth observation, their evidence: vertices hidden behind the
  // observed surface (clothing, another part) do not count as seen for the
  // hidden-joint hold, and vertices in front of it are pushed back along
  // their camera ray (free space).
  mesh.ComputeVertexNormals();
  std::vector<int> visible;
  std::vector<int> seen;
  std::vector<std::pair<int, double>> in_front;  // Vertex, observed depth.
  double mean_depth = 0;
  if (frame.whole_surface) {
    visible.resize(mesh.num_vertices());
    std::iota(visible.begin(), visible.end(), 0);
    seen = visible;
  } else {
    const VisibleVertices found =
        FindVisibleVertices(mesh,
                            camera_,
                            cam_from_world_,
                            options_.visibility_render_width,
                            options_.occlusion_tolerance);
    visible = found.vertices;
    mean_depth = found.mean_depth;
    const ObservedDepthMap observed(frame, camera_, cam_from_world_);
    std::vector<double> observed_depth;
    const std::vector<VertexEvidence> evidence =
        ClassifyVisibleVertices(mesh,
                                visible,
                                frame,
                                observed,
                                camera_,
                                cam_from_world_,
                                options_.evidence,
                                &observed_depth);
    for (size_t i = 0; i < visible.size(); ++i) {
      if (evidence[i] != VertexEvidence::kHidden) seen.push_back(visible[i]);
      if (evidence[i] == VertexEvidence::kInFront && observed_depth[i] > 0) {
        in_front.emplace_back(visible[i], observed_depth[i]);
      }
    }
  }
  if (hold_weights != nullptr) *hold_weights = HoldWeights(seen);
  if (!in_front.empty() && options_.free_space_weight > 0) {
    const Eigen::Isometry3d world_from_cam = cam_from_world_.inverse();
    const int stride = std::max<int>(
        1, (static_cast<int>(in_front.size()) + max_visible - 1) / max_visible);
    const int count = (static_cast<int>(in_front.size()) + stride - 1) / stride;
    ceres::LossFunction* loss = parts->ScaledCauchy(
        options_.robust_scale, options_.free_space_weight / count);
    for (size_t i = 0; i < in_front.size(); i += stride) {
      const auto& [v, depth] = in_front[i];
      const Eigen::Vector3d in_camera = cam_from_world_ * mesh.vertices[v];
      const Eigen::Vector3d target =
          world_from_cam * (in_camera * (depth / in_camera.z()));
      const Eigen::Vector3d ray =
          (mesh.vertices[v] - world_from_cam.translation()).normalized();
      problem.AddResidualBlock(
          new PointDistanceCost(fit_model_,
                                &parts->cache,
                                index,
                                BodyPoint::Vertex(fit_model_, v),
                                target,
                                ray,
                                0.0,
                                1.0),
          loss,
          blocks);
    }
  }
  if (!visible.empty()) {
    // Metres per pixel at the body's depth: pixel residuals in metres.
    const double metres_per_pixel =
        mean_depth / (0.5 * (camera_.fx + camera_.fy));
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
    if (!frame.whole_surface && frame.mask_distance != nullptr &&
        options_.silhouette_weight > 0) {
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
    if (!frame.whole_surface && frame.has_keypoints &&
        options_.keypoint_weight > 0) {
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

double BodyFitter::FacingBias(const FramePose& pose) const {
  const Eigen::Isometry3d world_from_cam = cam_from_world_.inverse();
  const Eigen::Vector3d up =
      (world_from_cam.linear() * Eigen::Vector3d(0, -1, 0)).normalized();
  Eigen::Vector3d forward =
      AxisAngleToRotation(pose.pose.data()) * Eigen::Vector3d::UnitZ();
  Eigen::Vector3d to_camera = world_from_cam.translation() - pose.translation;
  forward -= forward.dot(up) * up;
  to_camera -= to_camera.dot(up) * up;
  if (forward.norm() < 1e-9 || to_camera.norm() < 1e-9) return 1.0;
  const double cosine = forward.normalized().dot(to_camera.normalized());
  return 1 + options_.facing_bias * 0.5 * (1 - cosine);
}

FramePose BodyFitter::AutomaticStart(const FrameObservation& frame,
                                     const PoseVector& body_pose,
                                     const BetasVector& betas) const {
  return AutomaticStartCandidates(frame, body_pose, betas).front().first;
}

std::vector<Eigen::Vector3d> BodyFitter::StartPlacements(
    const FrameObservation& frame,
    const FramePose& oriented,
    const BetasVector& betas) const {
  CHECK(frame.usable());
  const Eigen::Isometry3d world_from_cam = cam_from_world_.inverse();
  const Eigen::Vector3d up =
      (world_from_cam.linear() * Eigen::Vector3d(0, -1, 0)).normalized();
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  double cloud_top = -std::numeric_limits<double>::infinity();
  double cloud_bottom = std::numeric_limits<double>::infinity();
  for (const Eigen::Vector3d& p : frame.points) {
    centroid += p;
    cloud_top = std::max(cloud_top, p.dot(up));
    cloud_bottom = std::min(cloud_bottom, p.dot(up));
  }
  centroid /= frame.points.size();
  // The visible surface lies in front of the body's axis.
  const Eigen::Vector3d view =
      frame.whole_surface
          ? Eigen::Vector3d::Zero()
          : Eigen::Vector3d(
                (centroid - world_from_cam.translation()).normalized());

  BodyState state;
  const Eigen::Vector3d no_translation = Eigen::Vector3d::Zero();
  ComputeBodyState(fit_model_,
                   oriented.pose.data(),
                   no_translation.data(),
                   betas.data(),
                   false,
                   &state);
  double body_top = -std::numeric_limits<double>::infinity();
  double body_bottom = std::numeric_limits<double>::infinity();
  for (const Eigen::Vector3d& v : PosedVertices(fit_model_, state)) {
    body_top = std::max(body_top, v.dot(up));
    body_bottom = std::min(body_bottom, v.dot(up));
  }
  const Eigen::Vector3d centred = centroid + 0.08 * view - state.joint[0];
  std::vector<Eigen::Vector3d> placements = {centred};
  const double body_height = body_top - body_bottom;
  if (cloud_top - cloud_bottom < 0.8 * body_height) {
    // Legs out of view, or a standing pose for a crouch: the head at the
    // cloud's top.
    placements.push_back(centred +
                         (cloud_top - (body_top + centred.dot(up))) * up);
  } else {
    // The whole body in view: the feet on the cloud's bottom (a squat's
    // pelvis is far below the cloud's centroid).
    const double drop = cloud_bottom - (body_bottom + centred.dot(up));
    if (std::abs(drop) > 0.03) placements.push_back(centred + drop * up);
  }
  return placements;
}

std::vector<std::pair<FramePose, double>> BodyFitter::ShortFits(
    const FrameObservation& frame,
    const std::vector<FramePose>& starts,
    const std::vector<std::string>& labels,
    const BetasVector& betas,
    int first_margin_iteration,
    bool fit_shape) const {
  CHECK_EQ(starts.size(), labels.size());
  std::vector<std::pair<FramePose, double>> fitted(starts.size());
  ParallelFor(0, static_cast<int64_t>(starts.size()), [&](int64_t c) {
    FramePose candidate = starts[c];
    BetasVector candidate_betas = betas;
    FitFrame(frame,
             {},
             options_.search_outer_iterations,
             options_.search_inner_iterations,
             first_margin_iteration,
             fit_shape,
             1,
             &candidate,
             &candidate_betas);
    const double score = Assess(frame, candidate, candidate_betas).score;
    if (options_.verbose) {
      VLOG(1) << frame.name << ": start " << labels[c] << " (translation "
              << starts[c].translation.transpose() << "), score " << 1e3 * score
              << " mm";
    }
    fitted[c] = {candidate, score};
  });
  return fitted;
}

std::vector<std::pair<FramePose, double>> BodyFitter::AutomaticStartCandidates(
    const FrameObservation& frame,
    const PoseVector& body_pose,
    const BetasVector& betas,
    bool with_library) const {
  CHECK(frame.usable());
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : frame.points) centroid += p;
  centroid /= frame.points.size();
  const Eigen::Isometry3d world_from_cam = cam_from_world_.inverse();
  const Eigen::Vector3d up =
      (world_from_cam.linear() * Eigen::Vector3d(0, -1, 0)).normalized();
  Eigen::Vector3d forward =
      frame.whole_surface
          ? -(world_from_cam.linear() * Eigen::Vector3d::UnitZ())
          : Eigen::Vector3d(world_from_cam.translation() - centroid);
  forward -= forward.dot(up) * up;
  if (forward.norm() < 1e-6) forward = up.unitOrthogonal();
  forward.normalize();
  Eigen::Matrix3d facing;  // Body axes (left, up, forward) in the world.
  facing.col(0) = up.cross(forward);
  facing.col(1) = up;
  facing.col(2) = forward;
  const auto oriented = [&](const PoseVector& pose, double yaw) {
    const Eigen::AngleAxisd orientation(
        Eigen::AngleAxisd(yaw, up).toRotationMatrix() * facing);
    FramePose start;
    start.pose = pose;
    start.pose.head<3>() = orientation.angle() * orientation.axis();
    return start;
  };
  // Short fits of `starts` in parallel, scored with the facing bias (a mesh
  // has no camera to face).
  const auto fit = [&](const std::vector<FramePose>& starts,
                       const std::vector<std::string>& labels) {
    std::vector<std::pair<FramePose, double>> fitted =
        ShortFits(frame,
                  starts,
                  labels,
                  betas,
                  options_.search_outer_iterations,
                  options_.search_fit_shape);
    if (!frame.whole_surface) {
      for (auto& [candidate, score] : fitted) score *= FacingBias(candidate);
    }
    return fitted;
  };

  // The given body pose at every yaw and its placements.
  const int yaws = std::max(1, options_.num_yaw_candidates);
  std::vector<FramePose> starts;
  std::vector<std::string> labels;
  for (int k = 0; k < yaws; ++k) {
    const double yaw = 2.0 * M_PI * k / yaws;
    FramePose start = oriented(body_pose, yaw);
    const std::vector<Eigen::Vector3d> placements =
        StartPlacements(frame, start, betas);
    for (size_t p = 0; p < placements.size(); ++p) {
      start.translation = placements[p];
      starts.push_back(start);
      labels.push_back("yaw " + std::to_string(k * 360 / yaws) +
                       " deg, placement " + std::to_string(p));
    }
  }
  std::vector<std::pair<FramePose, double>> candidates = fit(starts, labels);
  if (with_library && options_.use_pose_library) {
    // The library's poses (a person may start in a squat or with raised
    // arms) from the fitted orientation of the best candidate and of the
    // best one facing the other way (the yaw grid is 45 degrees coarse, and
    // a library pose started that far off is not pulled round), each at the
    // candidate's fitted translation and at its own placements: 2 x 8 x up
    // to 3 more short fits rather than every yaw.
    std::vector<int> order(candidates.size());
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
      return candidates[a].second < candidates[b].second;
    });
    const auto rotation = [&](int c) {
      return AxisAngleToRotation(candidates[c].first.pose.data());
    };
    std::vector<int> anchors = {order[0]};
    for (int c : order) {
      if (Eigen::AngleAxisd(rotation(order[0]).transpose() * rotation(c))
              .angle() > 120 * kDegree) {
        anchors.push_back(c);
        break;
      }
    }
    std::vector<FramePose> library_starts;
    std::vector<std::string> library_labels;
    // And from the anchors' start orientations on the yaw grid.
    for (const int anchor : anchors) {
      for (const LibraryPose& library : PoseLibrary()) {
        if (library.pose == body_pose) continue;
        FramePose start = starts[anchor];
        start.pose.tail<kNumBodyPoseParameters>() =
            library.pose.tail<kNumBodyPoseParameters>();
        const std::vector<Eigen::Vector3d> placements =
            StartPlacements(frame, start, betas);
        for (size_t p = 0; p < placements.size(); ++p) {
          start.translation = placements[p];
          library_starts.push_back(start);
          library_labels.push_back(library.name + " at " + labels[anchor] +
                                   "'s yaw, placement " + std::to_string(p));
        }
      }
    }
    for (const int anchor : anchors) {
      for (const LibraryPose& library : PoseLibrary()) {
        if (library.pose == body_pose) continue;
        FramePose start = candidates[anchor].first;
        start.pose.tail<kNumBodyPoseParameters>() =
            library.pose.tail<kNumBodyPoseParameters>();
        const std::string label =
            library.name + " at the fit of " + labels[anchor];
        library_starts.push_back(start);
        library_labels.push_back(label);
        const Eigen::Vector3d fitted = start.translation;
        const std::vector<Eigen::Vector3d> placements =
            StartPlacements(frame, start, betas);
        for (size_t p = 0; p < placements.size(); ++p) {
          if ((placements[p] - fitted).norm() <= 0.03) continue;
          start.translation = placements[p];
          library_starts.push_back(start);
          library_labels.push_back(label + ", placement " + std::to_string(p));
        }
      }
    }
    const std::vector<std::pair<FramePose, double>> library_candidates =
        fit(library_starts, library_labels);
    candidates.insert(
        candidates.end(), library_candidates.begin(), library_candidates.end());
  }
  std::stable_sort(
      candidates.begin(), candidates.end(), [](const auto& a, const auto& b) {
        return a.second < b.second;
      });
  return candidates;
}

double BodyFitter::FitRms(const FrameObservation& frame,
                          const FramePose& pose,
                          const BetasVector& betas,
                          double* near_fraction,
                          double* capped_rms,
                          double* outside_fraction) const {
  if (!frame.usable()) return std::numeric_limits<double>::infinity();
  BodyState state;
  ComputeBodyState(fit_model_,
                   pose.pose.data(),
                   pose.translation.data(),
                   betas.data(),
                   false,
                   &state);
  const MeshDistanceField field(
      BodyMesh(body_, PosedVertices(fit_model_, state)));
  std::vector<double> squared;
  squared.reserve(frame.points.size());
  // Outside the body, clothing explains up to clothing_margin.
  const double outside_limit =
      options_.clothing_aware && options_.clothing_margin > 0
          ? options_.clothing_margin
          : std::numeric_limits<double>::infinity();
  const double near_distance =
      options_.clothing_margin > 0 ? options_.clothing_margin : 0.03;
  int near = 0;
  int outside = 0;
  double capped_sum = 0;
  for (const Eigen::Vector3d& p : frame.points) {
    const double signed_distance = field.SignedDistance(p);
    near += std::abs(signed_distance) <= near_distance;
    outside += signed_distance > near_distance;
    const double d = signed_distance < 0
                         ? -signed_distance
                         : std::min(signed_distance, outside_limit);
    squared.push_back(d * d);
    // Every point, each capped: a limb the body misses (raised arms) costs
    // the cap per point instead of being trimmed as flying pixels.
    const double capped = std::min(signed_distance < 0 ? 0.1 : near_distance,
                                   std::abs(signed_distance));
    capped_sum += capped * capped;
  }
  if (outside_fraction != nullptr) {
    *outside_fraction = static_cast<double>(outside) / frame.points.size();
  }
  if (capped_rms != nullptr) {
    *capped_rms = std::sqrt(capped_sum / frame.points.size());
  }
  const size_t count = std::max<size_t>(
      1,
      static_cast<size_t>(
          std::ceil(options_.fit_error_fraction * squared.size())));
  if (near_fraction != nullptr) {
    *near_fraction = static_cast<double>(near) / frame.points.size();
  }
  std::nth_element(
      squared.begin(), squared.begin() + (count - 1), squared.end());
  double sum = 0;
  for (size_t i = 0; i < count; ++i) sum += squared[i];
  return std::sqrt(sum / count);
}

FrameAssessment BodyFitter::Assess(const FrameObservation& frame,
                                   const FramePose& pose,
                                   const BetasVector& betas) const {
  FrameAssessment assessment;
  if (!frame.usable()) return assessment;
  double capped_rms = 0;
  assessment.fit_rms = FitRms(frame,
                              pose,
                              betas,
                              &assessment.near_fraction,
                              &capped_rms,
                              &assessment.outside_fraction);
  BodyState state;
  ComputeBodyState(fit_model_,
                   pose.pose.data(),
                   pose.translation.data(),
                   betas.data(),
                   false,
                   &state);
  TriangleMesh mesh = BodyMesh(body_, PosedVertices(fit_model_, state));
  std::vector<int> seen;
  if (frame.whole_surface) {
    seen.resize(mesh.num_vertices());
    std::iota(seen.begin(), seen.end(), 0);
    assessment.evidence.visible = mesh.num_vertices();
    assessment.evidence.explained = mesh.num_vertices();
    assessment.valid = assessment.fit_rms <= options_.max_fit_rms;
    assessment.score = capped_rms;
  } else {
    mesh.ComputeVertexNormals();
    const VisibleVertices visible =
        FindVisibleVertices(mesh,
                            camera_,
                            cam_from_world_,
                            options_.visibility_render_width,
                            options_.occlusion_tolerance);
    const ObservedDepthMap observed(frame, camera_, cam_from_world_);
    const std::vector<VertexEvidence> evidence =
        ClassifyVisibleVertices(mesh,
                                visible.vertices,
                                frame,
                                observed,
                                camera_,
                                cam_from_world_,
                                options_.evidence);
    for (size_t i = 0; i < evidence.size(); ++i) {
      if (evidence[i] != VertexEvidence::kHidden) {
        seen.push_back(visible.vertices[i]);
      }
    }
    const BodyEvidence& counts = assessment.evidence = CountEvidence(evidence);
    assessment.valid =
        counts.visible >= options_.min_visible_vertices &&
        counts.in_front_fraction() <= options_.max_in_front_fraction &&
        counts.explained_fraction() >= options_.min_explained_fraction &&
        assessment.near_fraction >= options_.min_near_fraction;
    // A tenth of the body in front costs 5 mm, half of it unexplained 1 cm.
    assessment.score = capped_rms + 0.05 * counts.in_front_fraction() +
                       0.02 * (1 - counts.explained_fraction());
  }
  const std::array<double, kNumJoints> seen_fraction = SeenFractions(seen);
  for (int j = 0; j < kNumJoints; ++j) {
    assessment.observed[j] =
        seen_fraction[j] >= options_.occluded_visible_fraction;
  }
  return assessment;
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

std::pair<FramePose, FrameAssessment> BodyFitter::Track(
    const FrameObservation& frame,
    const FramePose& start,
    bool fit_shape,
    BetasVector* betas) const {
  FramePose pose = start;
  FitFrame(frame,
           {},
           options_.outer_iterations,
           options_.inner_iterations,
           1,
           fit_shape,
           0,
           &pose,
           betas);
  return {pose, Assess(frame, pose, *betas)};
}

bool BodyFitter::Recover(const FrameObservation& frame,
                         const FramePose& tracked,
                         const BetasVector& betas,
                         bool with_automatic_start,
                         std::pair<FramePose, FrameAssessment>* current) const {
  // Starts at the tracked placement: the natural pose and the library.
  // Each also placed for its own extent (StartPlacements: a squat's pelvis
  // is lower than a standing pose's) when that moves it by more than 3 cm.
  std::vector<FramePose> starts;
  std::vector<std::string> labels;
  const auto add = [&](const PoseVector& body_pose, const std::string& label) {
    FramePose start = tracked;
    start.pose.tail<kNumBodyPoseParameters>() =
        body_pose.tail<kNumBodyPoseParameters>();
    starts.push_back(start);
    labels.push_back(label);
    for (const Eigen::Vector3d& placement :
         StartPlacements(frame, start, betas)) {
      if ((placement - tracked.translation).norm() <= 0.03) continue;
      start.translation = placement;
      starts.push_back(start);
      labels.push_back(label + ", re-placed");
    }
  };
  add(NaturalPose(), "the natural pose");
  if (options_.use_pose_library) {
    for (const LibraryPose& library : PoseLibrary()) {
      if (library.name != "natural") {
        add(library.pose, "library pose " + library.name);
      }
    }
  }
  std::vector<std::pair<FramePose, double>> candidates =
      ShortFits(frame, starts, labels, betas, 1, false);
  // And the automatic start (all orientations, and the library).
  if (with_automatic_start) {
    // Its candidates were scored with their own shapes and the facing
    // bias; rescored like the others.
    const FramePose automatic =
        AutomaticStartCandidates(frame, NaturalPose(), betas, true)
            .front()
            .first;
    candidates.push_back({automatic, Assess(frame, automatic, betas).score});
    labels.push_back("the automatic start");
  }
  const auto best = std::min_element(
      candidates.begin(), candidates.end(), [](const auto& a, const auto& b) {
        return a.second < b.second;
      });
  for (size_t s = 0; s < candidates.size(); ++s) {
    VLOG(1) << frame.name << ": recovery candidate " << labels[s] << ", score "
            << 1e3 * candidates[s].second << " mm";
  }
  BetasVector scratch = betas;
  std::pair<FramePose, FrameAssessment> recovered =
      Track(frame, best->first, false, &scratch);
  if (options_.verbose) {
    LOG(INFO) << frame.name << ": recovery from "
              << labels[best - candidates.begin()] << ": score "
              << 1e3 * current->second.score << " -> "
              << 1e3 * recovered.second.score << " mm";
  }
  // A turn of more than 90 degrees away from the tracked orientation (the
  // front/back confusion of a side view, where the automatic start's bias
  // towards facing the camera is wrong) must fit clearly better: the
  // sequence decides, not one frame.
  const double turn =
      Eigen::AngleAxisd(AxisAngleToRotation(tracked.pose.data()).transpose() *
                        AxisAngleToRotation(recovered.first.pose.data()))
          .angle();
  const double required = turn > 90 * kDegree ? 1 + options_.facing_bias : 1.0;
  if (recovered.second.score * required < current->second.score) {
    *current = recovered;
    return true;
  }
  return false;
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
  BodyFitResult result;
  std::vector<int> usable;  // Frames with points, in order.
  for (int f = 0; f < num_frames; ++f) {
    if (frames[f].usable()) {
      usable.push_back(f);
    } else {
      ++result.num_skipped;
      LOG(WARNING) << frames[f].name << ": skipped ("
                   << (frames[f].skip_reason.empty() ? "no points"
                                                     : frames[f].skip_reason)
                   << "); marked invalid";
    }
  }
  std::vector<FramePose> poses(num_frames);
  std::vector<FrameAssessment> assessed(num_frames);
  if (usable.empty()) {
    LOG(WARNING) << "no frame has points to fit the body to";
    result.poses.poses.assign(num_frames, NaturalPose());
    result.poses.translations.assign(num_frames, Eigen::Vector3d::Zero());
    result.poses.betas = betas.head(std::max(1, fit_model_.num_active_betas()));
    result.valid.assign(num_frames, false);
    result.fit_rms.assign(num_frames, std::numeric_limits<double>::infinity());
    result.evidence.assign(num_frames, BodyEvidence());
    result.near_fraction.assign(num_frames, 0.0);
    result.outside_fraction.assign(num_frames, 0.0);
    result.observed.assign(num_frames, std::array<bool, kNumJoints>{});
    return result;
  }
  const int num_usable = static_cast<int>(usable.size());
  const auto progress = [&](int u, const char* stage, double seconds) {
    if (!options_.verbose) return;
    const int f = usable[u];
    LOG(INFO) << stage << " frame " << u + 1 << "/" << num_usable << " ("
              << frames[f].name << "): fit rms " << 1e3 * assessed[f].fit_rms
              << " mm, explained "
              << static_cast<int>(std::round(
                     100 * assessed[f].evidence.explained_fraction()))
              << "%, in front "
              << static_cast<int>(
                     std::round(100 * assessed[f].evidence.in_front_fraction()))
              << "%, points near "
              << static_cast<int>(std::round(100 * assessed[f].near_fraction))
              << "%" << (assessed[f].valid ? "" : " (invalid)") << ", "
              << seconds << " s";
  };

  // First usable frame: the user's start, or the automatic start; a
  // runner-up facing the other way that scores nearly as well is tracked
  // over the first frames too and the better hypothesis kept.
  const int f0 = usable[0];
  std::vector<FramePose> first_starts;
  if (first_pose != nullptr) {
    first_starts.push_back(*first_pose);
  } else {
    // The natural pose at every yaw, then the library's poses at the best
    // yaws (a person may start in a squat or with raised arms).
    const std::vector<std::pair<FramePose, double>> candidates =
        AutomaticStartCandidates(frames[f0], NaturalPose(), betas, true);
    first_starts.push_back(candidates[0].first);
    if (options_.front_back_frames > 0) {
      for (size_t c = 1; c < candidates.size(); ++c) {
        if (candidates[c].second >
            options_.front_back_ratio * candidates[0].second) {
          break;
        }
        const Eigen::Matrix3d a =
            AxisAngleToRotation(candidates[0].first.pose.data());
        const Eigen::Matrix3d b =
            AxisAngleToRotation(candidates[c].first.pose.data());
        if (Eigen::AngleAxisd(a.transpose() * b).angle() > 120 * kDegree) {
          first_starts.push_back(candidates[c].first);
          break;
        }
      }
    }
  }
  // Tracks usable frames [0, end) forward from `first`; returns the summed
  // score.
  const auto forward = [&](const FramePose& first,
                           int end,
                           BetasVector* track_betas) {
    double score_sum = 0;
    double rms_sum = 0;
    int last_good = -1;
    for (int u = 0; u < end; ++u) {
      const auto frame_start = std::chrono::steady_clock::now();
      const int f = usable[u];
      FramePose predicted = first;
      const FramePose* previous = nullptr;  // Set when `predicted` differs.
      if (u > 0) {
        const int from = usable[last_good >= 0 ? last_good : u - 1];
        predicted = poses[from];
        if (last_good == u - 1 && u >= 2 && assessed[usable[u - 2]].valid) {
          previous = &poses[from];
          predicted = Extrapolate(poses[usable[u - 1]],
                                  poses[usable[u - 2]],
                                  assessed[usable[u - 1]].observed);
        }
      }
      std::pair<FramePose, FrameAssessment> tracked =
          Track(frames[f], predicted, false, track_betas);
      if (u == 0 && options_.fit_shape) {
        tracked = Track(frames[f], tracked.first, true, track_betas);
      }
      const double reinit_rms =
          u == 0 ? std::numeric_limits<double>::infinity()
                 : std::max(options_.reinit_min_rms,
                            options_.reinit_factor * rms_sum / u);
      const auto poor = [&] {
        return u > 0 &&
               (!tracked.second.valid || tracked.second.fit_rms > reinit_rms);
      };
      if (poor() && previous != nullptr) {
        // At a turning point of the motion (the bottom of a squat) the
        // extrapolation overshoots twice the step: the previous pose itself.
        BetasVector scratch = *track_betas;
        const std::pair<FramePose, FrameAssessment> again =
            Track(frames[f], *previous, false, &scratch);
        if (again.second.score < tracked.second.score) tracked = again;
      }
      if (poor()) {
        if (options_.verbose) {
          LOG(INFO) << frames[f].name << ": tracking poor (fit rms "
                    << 1e3 * tracked.second.fit_rms << " mm, limit "
                    << 1e3 * reinit_rms << " mm"
                    << (tracked.second.valid ? "" : ", invalid")
                    << "), recovering";
        }
        if (Recover(frames[f], tracked.first, *track_betas, true, &tracked)) {
          ++result.num_recovered;
        }
      }
      poses[f] = tracked.first;
      assessed[f] = tracked.second;
      rms_sum += assessed[f].fit_rms;
      score_sum += assessed[f].score;
      if (assessed[f].valid) last_good = u;
      progress(u, "tracking", Seconds(frame_start));
    }
    return score_sum;
  };
  const int front_back_end = std::min(num_usable, options_.front_back_frames);
  if (first_starts.size() > 1 && front_back_end > 1) {
    BetasVector betas_a = betas, betas_b = betas;
    // The facing prior still applies: a sequence must fit clearly better to
    // be seen from the back.
    const double score_a = forward(first_starts[0], front_back_end, &betas_a) *
                           FacingBias(first_starts[0]);
    const double score_b = forward(first_starts[1], front_back_end, &betas_b) *
                           FacingBias(first_starts[1]);
    if (options_.verbose) {
      LOG(INFO) << "front/back: the first " << front_back_end
                << " frames score " << 1e3 * score_a << " facing one way and "
                << 1e3 * score_b << " the other";
    }
    if (score_a <= score_b)
      first_starts.resize(1);
    else
      first_starts.erase(first_starts.begin());
  }
  result.num_recovered = 0;
  forward(first_starts[0], num_usable, &betas);
  result.first_frame_seconds = Seconds(start);

  // Backward pass: a frame that is still poor is tracked from the next
  // frame, which recovers a run lost going forward from its far end.
  if (options_.backward_pass) {
    std::vector<double> rms_sorted;
    for (int f : usable) rms_sorted.push_back(assessed[f].fit_rms);
    std::nth_element(rms_sorted.begin(),
                     rms_sorted.begin() + rms_sorted.size() / 2,
                     rms_sorted.end());
    const double poor_rms =
        std::max(options_.reinit_min_rms,
                 options_.reinit_factor * rms_sorted[rms_sorted.size() / 2]);
    for (int u = num_usable - 2; u >= 0; --u) {
      const int f = usable[u];
      const int next = usable[u + 1];
      if (assessed[f].valid && assessed[f].fit_rms <= poor_rms) continue;
      if (!assessed[next].valid) continue;
      FramePose predicted = poses[next];
      if (u + 2 < num_usable && assessed[usable[u + 2]].valid) {
        predicted = Extrapolate(
            poses[next], poses[usable[u + 2]], assessed[next].observed);
      }
      BetasVector scratch = betas;
      const std::pair<FramePose, FrameAssessment> backward =
          Track(frames[f], predicted, false, &scratch);
      const bool better = backward.second.score < assessed[f].score;
      if (options_.verbose) {
        LOG(INFO) << frames[f].name << ": backward pass, score "
                  << 1e3 * assessed[f].score << " -> "
                  << 1e3 * backward.second.score << " mm"
                  << (better ? " (kept)" : "");
      }
      if (better) {
        poses[f] = backward.first;
        assessed[f] = backward.second;
        ++result.num_recovered;
      }
    }
  }

  FinishFit(frames,
            usable,
            options_.refine_outer_iterations,
            start,
            &poses,
            &assessed,
            &betas,
            &result);
  return result;
}

BodyFitResult BodyFitter::Refine(const std::vector<FrameObservation>& frames,
                                 const PoseSequence& starts) const {
  CHECK_EQ(static_cast<int>(frames.size()), starts.num_frames());
  const auto start = std::chrono::steady_clock::now();
  const int num_frames = static_cast<int>(frames.size());
  BetasVector betas = BetasVector::Zero();
  for (int b = 0; b < std::min<int>(kFitBetas, starts.betas.size()); ++b) {
    betas[b] = starts.betas[b];
  }
  BodyFitResult result;
  std::vector<int> usable;
  for (int f = 0; f < num_frames; ++f) {
    if (frames[f].usable()) {
      usable.push_back(f);
    } else {
      ++result.num_skipped;
    }
  }
  std::vector<FramePose> poses(num_frames);
  for (int f = 0; f < num_frames; ++f) {
    poses[f].pose = starts.poses[f];
    poses[f].translation = starts.translations[f];
  }
  std::vector<FrameAssessment> assessed(num_frames);
  ParallelFor(0, static_cast<int64_t>(usable.size()), [&](int64_t u) {
    assessed[usable[u]] = Assess(frames[usable[u]], poses[usable[u]], betas);
  });
  if (usable.empty()) return result;
  FinishFit(frames,
            usable,
            std::max(1, options_.outer_iterations),
            start,
            &poses,
            &assessed,
            &betas,
            &result);
  return result;
}

void BodyFitter::FinishFit(const std::vector<FrameObservation>& frames,
                           const std::vector<int>& usable,
                           int refine_outer_iterations,
                           std::chrono::steady_clock::time_point start,
                           std::vector<FramePose>* poses_out,
                           std::vector<FrameAssessment>* assessed_out,
                           BetasVector* betas_out,
                           BodyFitResult* result_out) const {
  std::vector<FramePose>& poses = *poses_out;
  std::vector<FrameAssessment>& assessed = *assessed_out;
  BetasVector& betas = *betas_out;
  BodyFitResult& result = *result_out;
  const int num_frames = static_cast<int>(frames.size());
  const int num_usable = static_cast<int>(usable.size());
  // Refinement: every frame against its valid neighbours, in parallel.
  if (options_.refine_in_parallel && num_usable > 1 &&
      refine_outer_iterations > 0) {
    const std::vector<FramePose> tracked = poses;
    const std::vector<FrameAssessment> tracked_assessed = assessed;
    ParallelFor(0, num_usable, [&](int64_t u) {
      const int f = usable[u];
      std::vector<const FramePose*> neighbors;
      if (u > 0 && tracked_assessed[usable[u - 1]].valid) {
        neighbors.push_back(&tracked[usable[u - 1]]);
      }
      if (u + 1 < num_usable && tracked_assessed[usable[u + 1]].valid) {
        neighbors.push_back(&tracked[usable[u + 1]]);
      }
      FramePose pose = tracked[f];
      BetasVector frame_betas = betas;
      FitFrame(frames[f],
               neighbors,
               refine_outer_iterations,
               options_.inner_iterations,
               0,
               false,
               1,
               &pose,
               &frame_betas);
      const FrameAssessment refined = Assess(frames[f], pose, betas);
      if (refined.score < tracked_assessed[f].score + 1e-3) {
        poses[f] = pose;
        assessed[f] = refined;
      }
    });
  }

  // Joint pass: all valid frames and the shared shape.
  if (options_.joint_pass) {
    std::vector<bool> use(num_frames, false);
    for (int f : usable) use[f] = assessed[f].valid;
    FitJointly(frames, use, &poses, &betas);
  }
  ParallelFor(0, num_usable, [&](int64_t u) {
    assessed[usable[u]] = Assess(frames[usable[u]], poses[usable[u]], betas);
  });

  // Skipped frames: the pose of the nearest usable frame (invalid anyway).
  for (int f = 0, u = 0; f < num_frames; ++f) {
    while (u + 1 < num_usable &&
           std::abs(usable[u + 1] - f) <= std::abs(usable[u] - f))
      ++u;
    if (!frames[f].usable()) poses[f] = poses[usable[u]];
  }
  result.poses.poses.resize(num_frames);
  result.poses.translations.resize(num_frames);
  result.valid.resize(num_frames);
  result.fit_rms.resize(num_frames);
  result.evidence.resize(num_frames);
  result.near_fraction.resize(num_frames);
  result.outside_fraction.resize(num_frames);
  result.observed.resize(num_frames);
  for (int f = 0; f < num_frames; ++f) {
    result.poses.poses[f] = poses[f].pose;
    result.poses.translations[f] = poses[f].translation;
    result.valid[f] = frames[f].usable() && assessed[f].valid;
    result.fit_rms[f] = frames[f].usable()
                            ? assessed[f].fit_rms
                            : std::numeric_limits<double>::infinity();
    result.evidence[f] = assessed[f].evidence;
    result.near_fraction[f] = assessed[f].near_fraction;
    result.outside_fraction[f] = assessed[f].outside_fraction;
    result.observed[f] = assessed[f].observed;
    if (frames[f].usable() && !result.valid[f]) {
      const BodyEvidence& e = assessed[f].evidence;
      LOG(WARNING) << frames[f].name << ": could not be fitted (fit rms "
                   << 1e3 * assessed[f].fit_rms << " mm; " << e.visible
                   << " visible body vertices, " << 100 * e.explained_fraction()
                   << "% explained (minimum "
                   << 100 * options_.min_explained_fraction << "%), "
                   << 100 * e.in_front_fraction()
                   << "% in front of the observation (maximum "
                   << 100 * options_.max_in_front_fraction << "%), "
                   << 100 * assessed[f].near_fraction
                   << "% of the points near it (minimum "
                   << 100 * options_.min_near_fraction << "%)); marked invalid";
    }
  }
  const int num_betas = std::max(1, fit_model_.num_active_betas());
  result.poses.betas = betas.head(num_betas);
  result.total_seconds = Seconds(start);
}

}  // namespace pina
