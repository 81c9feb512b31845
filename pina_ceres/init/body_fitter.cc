// BodyFitter's fit of one frame and of all frames jointly: the data terms
// (point-to-surface, body-to-observation, silhouette, keypoints, free space),
// the priors, the occluded-joint hold and the Ceres solves. The search for a
// start is in body_fitter_start.cc, the assessment of a fit in
// body_fitter_assess.cc, the sequence passes in body_fitter_sequence.cc.
#include "pina_ceres/init/body_fitter.h"

#include <ceres/ceres.h>
#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <unordered_map>
#include <vector>

#include "cost_functions/pose_residuals.h"
#include "pina_ceres/geometry/mesh_distance.h"
#include "pina_ceres/geometry/triangle.h"
#include "pina_ceres/init/body_visibility.h"
#include "pina_ceres/init/split_pose_cost.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

// Whether observed point `i` lies on a thin part of the silhouette (a limb).
bool OnThinPart(const FrameObservation& frame, int i) {
  return i < static_cast<int>(frame.on_thin_part.size()) &&
         frame.on_thin_part[i];
}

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

// The body's template vertices (rest pose, mean shape) with its faces.
TriangleMesh TemplateMesh(const BodyModel& body) {
  std::vector<Eigen::Vector3d> vertices(body.num_vertices());
  for (int v = 0; v < body.num_vertices(); ++v) {
    vertices[v] = body.v_template.row(v).transpose();
  }
  return BodyMesh(body, std::move(vertices));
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

  // Adds a residual over `blocks`; pose_joints[k] != 0 marks blocks[k] as a
  // pose and gives the joints that move the residual. With split_poses, the
  // pose blocks are presented per joint (SplitPoseCost).
  void Add(ceres::CostFunction* cost,
           ceres::LossFunction* loss,
           const std::vector<double*>& blocks,
           const std::vector<uint32_t>& pose_joints) {
    if (!split_poses) {
      problem->AddResidualBlock(cost, loss, blocks);
      return;
    }
    auto* split = new SplitPoseCost(cost, blocks, pose_joints);
    problem->AddResidualBlock(split, loss, split->parameter_blocks());
  }

  // A many-frame fit: the sparse normal equations of a body point then cover
  // its chain only, instead of all 72 pose columns.
  bool split_poses = false;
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
      keypoint_sources_(Body25Mapping(body)),
      rest_distance_(TemplateMesh(body)) {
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
    vertex_chains_.push_back(
        BodyPoint::Vertex(fit_model_, v).Chain(fit_model_));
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

MeshEvidence BodyFitter::Evidence(const TriangleMesh& mesh,
                                  const FrameObservation& frame) const {
  return FindMeshEvidence(mesh,
                          frame,
                          camera_,
                          cam_from_world_,
                          options_.visibility_render_width,
                          options_.occlusion_tolerance,
                          options_.evidence);
}

Eigen::Vector3d BodyFitter::WorldUp() const {
  return (cam_from_world_.inverse().linear() * Eigen::Vector3d(0, -1, 0))
      .normalized();
}

MeshDistanceField BodyFitter::PosedDistanceField(
    const TriangleMesh& mesh) const {
  return MeshDistanceField(rest_distance_, mesh.vertices);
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

  // Point-to-surface: observed points to their closest body points.
  const MeshDistanceField field = PosedDistanceField(mesh);
  const int num_points =
      std::min(max_points, static_cast<int>(frame.points.size()));
  ceres::LossFunction* surface_loss = parts->ScaledCauchy(
      options_.robust_scale, options_.point_to_surface_weight / num_points);
  ceres::LossFunction* surface_outside_loss =
      clothing_aware
          ? parts->ScaledCauchy(options_.outside_robust_scale,
                                options_.point_to_surface_weight / num_points)
          : surface_loss;
  // Points on a limb the body has missed (FrameObservation::on_thin_part)
  // outside the body pull from further away: a raised arm the body still
  // holds down lies tens of centimetres from it. Only for a naked or tight
  // subject: on a clothed one a thin part may be a garment's (a flap seen
  // edge-on, a sleeve), which would then pull a limb away.
  ceres::LossFunction* limb_loss =
      options_.limb_robust_scale > 0 && !options_.clothing_aware
          ? parts->ScaledCauchy(options_.limb_robust_scale,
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
    // A limb the body missed (a thin part of the silhouette) is not clothing:
    // it keeps pulling with the inside points' weight and scale.
    const bool on_limb = OnThinPart(frame, i);
    if (outside > outside_margin && !on_limb) continue;
    const Eigen::Vector3i corners = mesh.faces[closest.face];
    const Eigen::Vector3d barycentric =
        BarycentricCoordinates(closest.point,
                               mesh.vertices[corners[0]],
                               mesh.vertices[corners[1]],
                               mesh.vertices[corners[2]]);
    BodyPoint on_body = BodyPoint::OnTriangle(fit_model_, corners, barycentric);
    const uint32_t chain = on_body.Chain(fit_model_);
    parts->Add(new PointDistanceCost(fit_model_,
                                     &parts->cache,
                                     index,
                                     std::move(on_body),
                                     point,
                                     normal,
                                     options_.tangent_weight,
                                     1.0,
                                     on_limb ? 1.0 : outside_weight),
               on_limb ? (outside > 0 ? limb_loss : surface_loss)
                       : (outside > 0 ? surface_outside_loss : surface_loss),
               blocks,
               {chain, 0, 0});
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
    const MeshEvidence found = Evidence(mesh, frame);
    visible = found.visible.vertices;
    mean_depth = found.visible.mean_depth;
    const std::vector<VertexEvidence>& evidence = found.evidence;
    const std::vector<double>& observed_depth = found.in_front_depth;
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
      parts->Add(new PointDistanceCost(fit_model_,
                                       &parts->cache,
                                       index,
                                       BodyPoint::Vertex(fit_model_, v),
                                       target,
                                       ray,
                                       0.0,
                                       1.0),
                 loss,
                 blocks,
                 {vertex_chains_[v], 0, 0});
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
      const bool on_limb = OnThinPart(frame, nearest);
      if (outside > outside_margin && !on_limb) continue;
      pairs.push_back({v, nearest, outside > 0 && !on_limb});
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
        parts->Add(new PointDistanceCost(fit_model_,
                                         &parts->cache,
                                         index,
                                         BodyPoint::Vertex(fit_model_, v),
                                         frame.points[nearest],
                                         mesh.vertex_normals[v],
                                         options_.tangent_weight,
                                         1.0,
                                         pair.outside ? outside_weight : 1.0),
                   pair.outside ? outside_loss : loss,
                   blocks,
                   {vertex_chains_[v], 0, 0});
      }
    }
    if (!frame.whole_surface && frame.mask_distance != nullptr &&
        options_.silhouette_weight > 0) {
      ceres::LossFunction* loss = parts->ScaledCauchy(
          options_.robust_scale, options_.silhouette_weight / samples.size());
      for (int v : samples) {
        parts->Add(new SilhouetteCost(fit_model_,
                                      &parts->cache,
                                      index,
                                      BodyPoint::Vertex(fit_model_, v),
                                      frame.mask_distance.get(),
                                      camera_,
                                      cam_from_world_,
                                      metres_per_pixel),
                   loss,
                   blocks,
                   {vertex_chains_[v], 0, 0});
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
        parts->Add(new KeypointCost(fit_model_,
                                    &parts->cache,
                                    index,
                                    *keypoint_points_[k],
                                    frame.keypoints.pixel[k],
                                    camera_,
                                    cam_from_world_,
                                    std::sqrt(confidence) * metres_per_pixel),
                   loss,
                   blocks,
                   {keypoint_points_[k]->Chain(fit_model_), 0, 0});
      }
    }
  }
}

void BodyFitter::AddPrior(const std::array<double, kNumJoints>& hold_weights,
                          FramePose* pose,
                          ProblemParts* parts) const {
  parts->Add(new PosePriorCost(options_.pose_prior),
             nullptr,
             {pose->pose.data()},
             {kAllJoints});
  if (options_.unseen_legs_upright_weight <= 0 ||
      options_.occluded_hold_weight <= 0) {
    return;
  }
  const double unseen =
      std::min(hold_weights[kLeftHip], hold_weights[kRightHip]) /
      options_.occluded_hold_weight;
  if (unseen <= 0) return;
  parts->Add(new UprightCost(options_.unseen_legs_upright_weight * unseen,
                             Eigen::Vector3d::UnitY(),
                             WorldUp()),
             nullptr,
             {pose->pose.data()},
             {1u});  // The root's orientation only.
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
    AddPrior(hold_weights, pose, &parts);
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
    parts.split_poses = true;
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
      AddPrior(hold, pose, &parts);
      if (previous >= 0 && static_cast<int>(f) == previous + 1) {
        FramePose* before = &(*poses)[previous];
        parts.Add(new TemporalSmoothnessCost(temporal),
                  nullptr,
                  {before->pose.data(),
                   before->translation.data(),
                   pose->pose.data(),
                   pose->translation.data()},
                  {kAllJoints, 0, kAllJoints, 0});
        if (options_.occluded_hold_weight > 0) {
          // A joint hidden in either frame moves little between them.
          std::array<double, kNumJoints> pair_hold;
          for (int j = 0; j < kNumJoints; ++j) {
            pair_hold[j] = std::max(hold[j], previous_hold[j]);
          }
          parts.Add(new JointHoldCost(pair_hold),
                    nullptr,
                    {before->pose.data(), pose->pose.data()},
                    {kAllJoints, kAllJoints});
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
                << summary.total_time_in_seconds << " s (Jacobians "
                << summary.jacobian_evaluation_time_in_seconds
                << " s, linear solver " << summary.linear_solver_time_in_seconds
                << " s)";
    }
  }
}

}  // namespace pina
