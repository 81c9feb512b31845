#include "pina_ceres/init/personal_shape.h"

#include <ceres/ceres.h>
#include <glog/logging.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <limits>
#include <memory>
#include <set>
#include <string>
#include <utility>

#include "pina_ceres/geometry/mesh_distance.h"
#include "pina_ceres/geometry/triangle.h"
#include "pina_ceres/init/personal_shape_residuals.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

// Up to `max_frames` of the usable frames, spread evenly.
std::vector<int> SelectFrames(const std::vector<FrameObservation>& frames,
                              const std::vector<bool>& use,
                              int max_frames) {
  std::vector<int> usable;
  for (size_t f = 0; f < frames.size(); ++f) {
    if (use[f] && frames[f].usable()) usable.push_back(static_cast<int>(f));
  }
  const int count = std::min<int>(std::max(1, max_frames), usable.size());
  if (count == static_cast<int>(usable.size())) return usable;
  std::vector<int> selected;
  for (int i = 0; i < count; ++i) {
    const double position =
        count == 1 ? 0.5 * (usable.size() - 1)
                   : static_cast<double>(i) * (usable.size() - 1) / (count - 1);
    selected.push_back(usable[static_cast<size_t>(std::lround(position))]);
  }
  return selected;
}

// The 1-ring of every vertex.
std::vector<std::vector<int>> VertexNeighbors(const BodyModel& body) {
  std::vector<std::set<int>> rings(body.num_vertices());
  for (int f = 0; f < body.faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int a = body.faces(f, k), b = body.faces(f, (k + 1) % 3);
      rings[a].insert(b);
      rings[b].insert(a);
    }
  }
  std::vector<std::vector<int>> neighbors(rings.size());
  for (size_t v = 0; v < rings.size(); ++v) {
    neighbors[v].assign(rings[v].begin(), rings[v].end());
  }
  return neighbors;
}

// One data pair: an observed point against a body point (1 vertex, or the 3
// corners of a triangle with barycentric weights).
struct DataPair {
  std::vector<int> vertices;
  std::vector<double> barycentric;
  Eigen::Vector3d target;
  Eigen::Vector3d normal;
  bool outside = false;
};

struct FramePairs {
  std::vector<DataPair> surface;  // Observed point -> closest body point.
  std::vector<DataPair> body;     // Visible body vertex -> observed point.
};

// The fit error of one frame's first `max_points` points (squared capped
// distances, appended to `squared`).
void AppendSquaredErrors(const FrameObservation& frame,
                         const TriangleMesh& mesh,
                         int max_points,
                         double clothing_margin,
                         std::vector<double>* squared) {
  const int count = std::min<int>(max_points, frame.points.size());
  const std::vector<Eigen::Vector3d> points(frame.points.begin(),
                                            frame.points.begin() + count);
  const MeshDistanceField field(mesh);
  std::vector<double> sdf;
  field.SignedDistances(points, &sdf);
  const double cap = clothing_margin > 0
                         ? clothing_margin
                         : std::numeric_limits<double>::infinity();
  for (double d : sdf) {
    const double e = d < 0 ? -d : std::min(d, cap);
    squared->push_back(e * e);
  }
}

double RmsOfClosest(std::vector<double> squared, double fraction) {
  if (squared.empty()) return 0;
  const size_t count = std::clamp<size_t>(
      static_cast<size_t>(std::ceil(fraction * squared.size())),
      1,
      squared.size());
  std::nth_element(
      squared.begin(), squared.begin() + (count - 1), squared.end());
  double sum = 0;
  for (size_t i = 0; i < count; ++i) sum += squared[i];
  return std::sqrt(sum / count);
}

double Seconds(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
      .count();
}

class PersonalShapeFitter {
 public:
  PersonalShapeFitter(const BodyModel& body,
                      const Eigen::VectorXd& betas,
                      const CameraIntrinsics& camera,
                      const Eigen::Isometry3d& cam_from_world,
                      const PersonalShapeOptions& options)
      : body_(body),
        model_(body, betas, MakeBoneScaleGroups(options.symmetric_bone_scales)),
        camera_(camera),
        cam_from_world_(cam_from_world),
        options_(options),
        neighbors_(VertexNeighbors(body)),
        scales_(model_.num_scales(), 1.0),
        heights_(body.num_vertices(), 0.0) {}

  PersonalShape Fit(const std::vector<FrameObservation>& frames,
                    const std::vector<FramePose>& poses,
                    const std::vector<int>& selected);

 private:
  // The offsets d_v = h_v n_v, vertex-major (3 V values).
  std::vector<double> Offsets() const {
    std::vector<double> offsets(3 * heights_.size());
    for (size_t v = 0; v < heights_.size(); ++v) {
      const Eigen::Vector3d offset = heights_[v] * model_.OffsetDirection(v);
      std::copy(offset.data(), offset.data() + 3, &offsets[3 * v]);
    }
    return offsets;
  }
  TriangleMesh PosedMesh(const PosedFrame& frame) const {
    TriangleMesh mesh =
        BodyMesh(body_, frame.PoseVertices(scales_.data(), Offsets().data()));
    mesh.ComputeVertexNormals();
    return mesh;
  }
  FramePairs MakePairs(const FrameObservation& frame,
                       const PosedFrame& posed) const;
  double FitError(const std::vector<const FrameObservation*>& frames,
                  const std::vector<std::unique_ptr<PosedFrame>>& posed) const;
  void Solve(const std::vector<FramePairs>& pairs,
             const std::vector<std::unique_ptr<PosedFrame>>& posed,
             int outer);

  const BodyModel& body_;
  PersonalShapeModel model_;
  CameraIntrinsics camera_;
  Eigen::Isometry3d cam_from_world_;
  PersonalShapeOptions options_;
  std::vector<std::vector<int>> neighbors_;
  std::vector<double> scales_;
  std::vector<double> heights_;  // Per vertex, the offset along its normal.
};

FramePairs PersonalShapeFitter::MakePairs(const FrameObservation& frame,
                                          const PosedFrame& posed) const {
  const TriangleMesh mesh = PosedMesh(posed);
  const int num_vertices = mesh.num_vertices();
  // Vertices that may be pulled: visible and not hidden by an observed
  // surface in front of them (every vertex for a whole-surface observation).
  std::vector<char> pullable(num_vertices, frame.whole_surface ? 1 : 0);
  std::vector<int> candidates;
  if (frame.whole_surface) {
    for (int v = 0; v < num_vertices; ++v) candidates.push_back(v);
  } else {
    const MeshEvidence found =
        FindMeshEvidence(mesh,
                         frame,
                         camera_,
                         cam_from_world_,
                         options_.visibility_render_width,
                         options_.occlusion_tolerance,
                         options_.evidence);
    const VisibleVertices& visible = found.visible;
    const std::vector<VertexEvidence>& evidence = found.evidence;
    for (size_t i = 0; i < visible.vertices.size(); ++i) {
      if (evidence[i] == VertexEvidence::kHidden) continue;
      pullable[visible.vertices[i]] = 1;
      candidates.push_back(visible.vertices[i]);
    }
  }
  const double margin = options_.clothing_aware && options_.clothing_margin > 0
                            ? options_.clothing_margin
                            : std::numeric_limits<double>::infinity();
  const int num_points =
      std::min<int>(options_.max_points, frame.points.size());
  FramePairs pairs;

  // Observed points to the closest body point, when that lies on a triangle
  // with a pullable corner.
  const MeshDistanceField field(mesh);
  for (int i = 0; i < num_points; ++i) {
    const Eigen::Vector3d& point = frame.points[i];
    const MeshDistanceField::Closest closest = field.ClosestPoint(point);
    if (closest.face < 0) continue;
    const Eigen::Vector3i corners = mesh.faces[closest.face];
    if (!pullable[corners[0]] && !pullable[corners[1]] &&
        !pullable[corners[2]]) {
      continue;
    }
    const Eigen::Vector3d normal =
        field.PseudoNormal(closest.face, closest.feature);
    const double outside = normal.dot(point - closest.point);
    if (outside > margin) continue;
    const Eigen::Vector3d barycentric =
        BarycentricCoordinates(closest.point,
                               mesh.vertices[corners[0]],
                               mesh.vertices[corners[1]],
                               mesh.vertices[corners[2]]);
    pairs.surface.push_back({{corners[0], corners[1], corners[2]},
                             {barycentric[0], barycentric[1], barycentric[2]},
                             point,
                             normal,
                             outside > 0});
  }

  // Pullable body vertices to their nearest observed point.
  if (!candidates.empty() && options_.body_to_observation_weight > 0) {
    const int max_visible = std::max(1, options_.max_visible_vertices);
    const size_t stride = (candidates.size() + max_visible - 1) /
                          static_cast<size_t>(max_visible);
    const double radius2 =
        options_.max_neighbor_distance * options_.max_neighbor_distance;
    for (size_t c = 0; c < candidates.size(); c += stride) {
      const int v = candidates[c];
      const Eigen::Vector3d& x = mesh.vertices[v];
      int nearest = -1;
      double best = radius2;
      for (int i = 0; i < num_points; ++i) {
        const double d2 = (frame.points[i] - x).squaredNorm();
        if (d2 < best) {
          best = d2;
          nearest = i;
        }
      }
      if (nearest < 0 || mesh.vertex_normals[v].norm() == 0) continue;
      const Eigen::Vector3d normal = mesh.vertex_normals[v].normalized();
      const double outside = normal.dot(frame.points[nearest] - x);
      if (outside > margin) continue;
      pairs.body.push_back(
          {{v}, {1.0}, frame.points[nearest], normal, outside > 0});
    }
  }
  return pairs;
}

double PersonalShapeFitter::FitError(
    const std::vector<const FrameObservation*>& frames,
    const std::vector<std::unique_ptr<PosedFrame>>& posed) const {
  std::vector<double> squared;
  const std::vector<double> offsets = Offsets();
  for (size_t i = 0; i < frames.size(); ++i) {
    AppendSquaredErrors(
        *frames[i],
        BodyMesh(body_, posed[i]->PoseVertices(scales_.data(), offsets.data())),
        options_.max_points,
        options_.clothing_margin,
        &squared);
  }
  return RmsOfClosest(std::move(squared), options_.fit_error_fraction);
}

void PersonalShapeFitter::Solve(
    const std::vector<FramePairs>& pairs,
    const std::vector<std::unique_ptr<PosedFrame>>& posed,
    int outer) {
  ceres::Problem::Options problem_options;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  std::vector<std::unique_ptr<ceres::LossFunction>> losses;
  const auto scaled_cauchy = [&](double scale, double weight) {
    losses.push_back(std::make_unique<ceres::ScaledLoss>(
        new ceres::CauchyLoss(scale), weight, ceres::TAKE_OWNERSHIP));
    return losses.back().get();
  };
  double* scales = scales_.data();
  problem.AddParameterBlock(scales, model_.num_scales());
  const int num_frames = static_cast<int>(pairs.size());
  int num_residuals = 0;
  const double outside_weight =
      options_.clothing_aware ? options_.outside_weight : 1.0;
  for (int f = 0; f < num_frames; ++f) {
    const auto add_term = [&](const std::vector<DataPair>& term,
                              double weight) {
      if (term.empty() || weight <= 0) return;
      const double mean_weight = weight / (num_frames * term.size());
      ceres::LossFunction* inside_loss =
          scaled_cauchy(options_.robust_scale, mean_weight);
      ceres::LossFunction* outside_loss =
          options_.clothing_aware
              ? scaled_cauchy(options_.outside_robust_scale, mean_weight)
              : inside_loss;
      for (const DataPair& pair : term) {
        std::vector<double*> blocks = {scales};
        for (int v : pair.vertices) blocks.push_back(&heights_[v]);
        problem.AddResidualBlock(new SurfacePointCost(*posed[f],
                                                      pair.vertices,
                                                      pair.barycentric,
                                                      pair.target,
                                                      pair.normal,
                                                      1.0,
                                                      outside_weight),
                                 pair.outside ? outside_loss : inside_loss,
                                 blocks);
        ++num_residuals;
      }
    };
    add_term(pairs[f].surface, options_.point_to_surface_weight);
    add_term(pairs[f].body, options_.body_to_observation_weight);
  }
  if (num_residuals == 0) return;
  const int num_vertices = model_.num_vertices();
  if (options_.fit_offsets) {
    const double smoothness =
        std::sqrt(options_.offset_smoothness_weight / num_vertices);
    const double magnitude =
        std::sqrt(options_.offset_magnitude_weight / num_vertices);
    for (int v = 0; v < num_vertices; ++v) {
      if (smoothness > 0 && !neighbors_[v].empty()) {
        std::vector<double*> blocks = {&heights_[v]};
        for (int n : neighbors_[v]) blocks.push_back(&heights_[n]);
        problem.AddResidualBlock(
            new OffsetLaplacianCost(neighbors_[v].size(), smoothness),
            nullptr,
            blocks);
      }
      if (magnitude > 0) {
        problem.AddResidualBlock(
            new OffsetMagnitudeCost(magnitude), nullptr, &heights_[v]);
      }
      problem.SetParameterLowerBound(
          &heights_[v], 0, -options_.max_inward_offset);
      problem.SetParameterUpperBound(
          &heights_[v], 0, options_.max_outward_offset);
    }
  } else {
    for (int v = 0; v < num_vertices; ++v) {
      if (problem.HasParameterBlock(&heights_[v])) {
        problem.SetParameterBlockConstant(&heights_[v]);
      }
    }
  }
  if (options_.fit_bone_scales && model_.num_scales() > 0) {
    if (options_.bone_scale_prior_weight > 0) {
      problem.AddResidualBlock(
          new BoneScalePriorCost(model_.num_scales(),
                                 std::sqrt(options_.bone_scale_prior_weight)),
          nullptr,
          scales);
    }
    for (int g = 0; g < model_.num_scales(); ++g) {
      problem.SetParameterLowerBound(scales, g, options_.min_bone_scale);
      problem.SetParameterUpperBound(scales, g, options_.max_bone_scale);
    }
  } else {
    problem.SetParameterBlockConstant(scales);
  }

  ceres::Solver::Options solver;
  if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE)) {
    solver.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    solver.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
  } else if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(
                 ceres::EIGEN_SPARSE)) {
    solver.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    solver.sparse_linear_algebra_library_type = ceres::EIGEN_SPARSE;
  } else {
    solver.linear_solver_type = ceres::CGNR;
  }
  solver.max_num_iterations = options_.inner_iterations;
  solver.num_threads =
      options_.num_threads > 0 ? options_.num_threads : NumThreads();
  solver.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &problem, &summary);
  if (options_.verbose) {
    std::string scales;
    for (double scale : scales_) scales += " " + std::to_string(scale);
    LOG(INFO) << "personal shape pass " << outer + 1 << "/"
              << options_.outer_iterations << ": " << num_residuals
              << " data pairs, cost " << summary.initial_cost << " -> "
              << summary.final_cost << ", " << summary.iterations.size()
              << " iterations, " << summary.total_time_in_seconds
              << " s; bone scales" << scales;
  }
}

PersonalShape PersonalShapeFitter::Fit(
    const std::vector<FrameObservation>& frames,
    const std::vector<FramePose>& poses,
    const std::vector<int>& selected) {
  const auto start = std::chrono::steady_clock::now();
  const std::clock_t cpu_start = std::clock();
  std::vector<const FrameObservation*> used;
  std::vector<std::unique_ptr<PosedFrame>> posed;
  for (int f : selected) {
    used.push_back(&frames[f]);
    posed.push_back(std::make_unique<PosedFrame>(
        model_, poses[f].pose, poses[f].translation));
  }
  PersonalShape result;
  result.frames_used = selected;
  result.rms_before = FitError(used, posed);
  for (int outer = 0; outer < options_.outer_iterations; ++outer) {
    std::vector<FramePairs> pairs(used.size());
    ParallelFor(0, used.size(), [&](int64_t i) {
      pairs[i] = MakePairs(*used[i], *posed[i]);
    });
    Solve(pairs, posed, outer);
  }
  result.rms_after = FitError(used, posed);

  const BoneScaleGroups& groups = model_.groups();
  result.bone_scales = Eigen::VectorXd::Ones(kNumJoints);
  for (int j = 1; j < kNumJoints; ++j) {
    if (groups.group[j] >= 0) result.bone_scales[j] = scales_[groups.group[j]];
  }
  const std::vector<double> offsets = Offsets();
  result.vertex_offsets = Eigen::Map<
      const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(
      offsets.data(), model_.num_vertices(), 3);
  result.seconds = Seconds(start);
  if (options_.verbose) {
    LOG(INFO) << "personal shape: " << used.size() << " frames, fit rms "
              << 1e3 * result.rms_before << " -> " << 1e3 * result.rms_after
              << " mm, " << result.seconds << " s, cpu "
              << static_cast<double>(std::clock() - cpu_start) / CLOCKS_PER_SEC
              << " s";
  }
  return result;
}

// The model with one scale per bone, for a PersonalShape's per-joint scales.
PersonalShapeModel PerBoneModel(const BodyModel& body,
                                const Eigen::VectorXd& betas) {
  return PersonalShapeModel(body, betas, MakeBoneScaleGroups(false));
}

std::vector<double> PerBoneScales(const PersonalShape& shape) {
  CHECK_EQ(shape.bone_scales.size(), kNumJoints);
  return std::vector<double>(shape.bone_scales.data() + 1,
                             shape.bone_scales.data() + kNumJoints);
}

}  // namespace

PersonalShape IdentityPersonalShape(const BodyModel& body) {
  PersonalShape shape;
  shape.bone_scales = Eigen::VectorXd::Ones(kNumJoints);
  shape.vertex_offsets = Eigen::MatrixXd::Zero(body.num_vertices(), 3);
  return shape;
}

PersonalShape FitPersonalShape(const BodyModel& body,
                               const Eigen::VectorXd& betas,
                               const std::vector<FrameObservation>& frames,
                               const std::vector<FramePose>& poses,
                               const std::vector<bool>& use,
                               const CameraIntrinsics& camera,
                               const Eigen::Isometry3d& cam_from_world,
                               const PersonalShapeOptions& options) {
  CHECK_EQ(frames.size(), poses.size());
  CHECK_EQ(frames.size(), use.size());
  const std::vector<int> selected =
      SelectFrames(frames, use, options.max_frames);
  if (selected.empty()) {
    LOG(WARNING) << "personal shape: no usable frame; keeping the body's shape";
    return IdentityPersonalShape(body);
  }
  PersonalShapeFitter fitter(body, betas, camera, cam_from_world, options);
  return fitter.Fit(frames, poses, selected);
}

RestJoints PersonalRestJoints(const BodyModel& body,
                              const Eigen::VectorXd& betas,
                              const PersonalShape& shape) {
  const std::vector<double> scales = PerBoneScales(shape);
  return PerBoneModel(body, betas).ScaledJoints(scales.data());
}

Eigen::MatrixXd PersonalRestVertices(const BodyModel& body,
                                     const Eigen::VectorXd& betas,
                                     const PersonalShape& shape) {
  CHECK_EQ(shape.vertex_offsets.rows(), body.num_vertices());
  CHECK_EQ(shape.vertex_offsets.cols(), 3);
  const PersonalShapeModel model = PerBoneModel(body, betas);
  const std::vector<double> scales = PerBoneScales(shape);
  Eigen::MatrixXd rest(model.num_vertices(), 3);
  for (int v = 0; v < model.num_vertices(); ++v) {
    const Eigen::Vector3d offset = shape.vertex_offsets.row(v).transpose();
    rest.row(v) = model.RestVertex(v, scales.data(), offset.data()).transpose();
  }
  return rest;
}

BodyModel PersonalizedBody(const BodyModel& body,
                           const Eigen::VectorXd& betas,
                           const PersonalShape& shape) {
  BodyModel personal = body;
  personal.v_template = PersonalRestVertices(body, betas, shape);
  personal.j_regressor =
      RefitJointRegressor(body.j_regressor,
                          personal.v_template,
                          PersonalRestJoints(body, betas, shape));
  personal.source = body.source + " (personalised)";
  personal.Validate();
  return personal;
}

Eigen::MatrixXd RefitJointRegressor(const Eigen::MatrixXd& j_regressor,
                                    const Eigen::MatrixXd& vertices,
                                    const RestJoints& joints) {
  CHECK_EQ(j_regressor.rows(), kNumJoints);
  CHECK_EQ(j_regressor.cols(), vertices.rows());
  CHECK_EQ(vertices.cols(), 3);
  Eigen::MatrixXd refitted = j_regressor;
  const int num_vertices = static_cast<int>(vertices.rows());
  for (int j = 0; j < kNumJoints; ++j) {
    const Eigen::Vector3d target = joints.row(j).transpose();
    const Eigen::Vector3d error =
        target - (j_regressor.row(j) * vertices).transpose();
    // Minimise sum_i delta_i^2 / m_i subject to sum_i delta_i x_i = error
    // and sum_i delta_i = 0: delta_i = m_i lambda . (x_i - mean), with the
    // m-weighted covariance C lambda = error.
    const auto correct =
        [&](const std::vector<std::pair<int, double>>& metric) {
          double total = 0;
          Eigen::Vector3d mean = Eigen::Vector3d::Zero();
          for (const auto& [v, m] : metric) {
            total += m;
            mean += m * vertices.row(v).transpose();
          }
          if (metric.size() < 4 || total <= 0) return false;
          mean /= total;
          Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
          for (const auto& [v, m] : metric) {
            const Eigen::Vector3d x = vertices.row(v).transpose() - mean;
            covariance += m * x * x.transpose();
          }
          const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(
              covariance);
          if (eigen.eigenvalues()[0] <= 1e-12 * std::max(1.0, total))
            return false;
          const Eigen::Vector3d lambda = covariance.ldlt().solve(error);
          for (const auto& [v, m] : metric) {
            refitted(j, v) +=
                m * lambda.dot(vertices.row(v).transpose() - mean);
          }
          return true;
        };
    std::vector<std::pair<int, double>> support;
    for (int v = 0; v < num_vertices; ++v) {
      if (j_regressor(j, v) != 0.0) {
        support.emplace_back(v, std::abs(j_regressor(j, v)));
      }
    }
    if (correct(support)) continue;
    // A degenerate support: the vertices nearest the target joint.
    std::vector<std::pair<double, int>> by_distance;
    for (int v = 0; v < num_vertices; ++v) {
      by_distance.emplace_back(
          (vertices.row(v).transpose() - target).squaredNorm(), v);
    }
    const size_t count = std::min<size_t>(32, by_distance.size());
    std::partial_sort(
        by_distance.begin(), by_distance.begin() + count, by_distance.end());
    std::vector<std::pair<int, double>> nearest;
    for (size_t i = 0; i < count; ++i) {
      nearest.emplace_back(by_distance[i].second, 1.0 / count);
    }
    CHECK(correct(nearest)) << "joint " << kJointNames[j]
                            << ": the mesh has no 4 affinely independent "
                               "vertices near it";
  }
  return refitted;
}

}  // namespace pina
