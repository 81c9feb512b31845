#include "pina_ceres/fit/pretrain.h"

#include <ceres/gradient_problem.h>
#include <ceres/gradient_problem_solver.h>
#include <ceres/iteration_callback.h>
#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>

#include "cost_functions/canonical_terms.h"
#include "pina_ceres/fit/term_objective.h"
#include "pina_ceres/geometry/iso_surface.h"
#include "pina_ceres/geometry/mesh_distance.h"
#include "pina_ceres/geometry/surface_sampling.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

Eigen::VectorXd BodyPoseOf(const PoseVector& pose) {
  return pose.tail<kBodyPoseDim>();
}

Eigen::Matrix3Xd ToMatrix(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Matrix3Xd matrix(3, points.size());
  for (size_t i = 0; i < points.size(); ++i) matrix.col(i) = points[i];
  return matrix;
}

std::vector<Eigen::Vector3d> Jitter(const std::vector<Eigen::Vector3d>& points,
                                    double sigma,
                                    uint64_t seed) {
  std::mt19937_64 random(seed);
  std::normal_distribution<double> normal(0.0, sigma);
  std::vector<Eigen::Vector3d> jittered = points;
  for (Eigen::Vector3d& point : jittered) {
    point += Eigen::Vector3d(normal(random), normal(random), normal(random));
  }
  return jittered;
}

// Canonical-space samples and targets of the proxy body.
struct CanonicalBody {
  TriangleMesh mesh;
  Eigen::MatrixXd vertex_weights;  // (V, 24), the body model's.
  std::array<Eigen::Vector3d, kNumJoints> joints;
  Eigen::Vector3d box_min, box_max;
};

CanonicalBody MakeCanonicalBody(const BodyModel& body,
                                const Eigen::VectorXd& betas,
                                const PoseVector& canonical_pose,
                                double box_padding) {
  CanonicalBody canonical;
  const BodyPoser poser(body, betas);
  BoneTransforms<double> bone_transforms;
  poser.PoseVertices(canonical_pose, Eigen::Vector3d::Zero(), &bone_transforms);
  canonical.mesh = poser.PosedMesh(canonical_pose, Eigen::Vector3d::Zero());
  canonical.vertex_weights = body.skinning_weights;
  for (int j = 0; j < kNumJoints; ++j) {
    const Eigen::Vector3d rest = poser.rest_joints().row(j).transpose();
    canonical.joints[j] =
        bone_transforms[j].leftCols<3>() * rest + bone_transforms[j].col(3);
  }
  canonical.mesh.BoundingBox(&canonical.box_min, &canonical.box_max);
  canonical.box_min.array() -= box_padding;
  canonical.box_max.array() += box_padding;
  return canonical;
}

// Body skinning weights at surface samples (barycentric blend of the corners').
Eigen::MatrixXd SampleWeights(const CanonicalBody& canonical,
                              const SurfaceSamples& samples) {
  Eigen::MatrixXd weights(kNumJoints, samples.size());
  for (int s = 0; s < samples.size(); ++s) {
    const Eigen::Vector3i face = canonical.mesh.faces[samples.faces[s]];
    weights.col(s).setZero();
    for (int corner = 0; corner < 3; ++corner) {
      weights.col(s) += samples.barycentrics[s][corner] *
                        canonical.vertex_weights.row(face[corner]).transpose();
    }
  }
  return weights;
}

// Points along each bone, labelled with the bone that moves them: between joint
// j and each child, and past a leaf joint along its parent's direction.
void BonePoints(const CanonicalBody& canonical,
                int points_per_bone,
                Eigen::Matrix3Xd* points,
                Eigen::MatrixXd* weights) {
  std::vector<Eigen::Vector3d> positions;
  std::vector<int> labels;
  for (int j = 0; j < kNumJoints; ++j) {
    bool has_child = false;
    for (int child = 1; child < kNumJoints; ++child) {
      if (kSmplParents[child] != j) continue;
      has_child = true;
      for (int k = 0; k < points_per_bone; ++k) {
        const double t = (k + 1.0) / (points_per_bone + 1.0);
        positions.push_back((1 - t) * canonical.joints[j] +
                            t * canonical.joints[child]);
        labels.push_back(j);
      }
    }
    if (!has_child) {
      const Eigen::Vector3d direction =
          canonical.joints[j] - canonical.joints[kSmplParents[j]];
      positions.push_back(canonical.joints[j] + 0.3 * direction);
      labels.push_back(j);
    }
  }
  *points = ToMatrix(positions);
  *weights = Eigen::MatrixXd::Zero(kNumJoints, positions.size());
  for (size_t i = 0; i < labels.size(); ++i) (*weights)(labels[i], i) = 1.0;
}

class ProgressCallback : public ceres::IterationCallback {
 public:
  ProgressCallback(
      const std::string& problem,
      std::vector<PretrainIteration>* iterations,
      const std::function<void(const PretrainIteration&)>& progress)
      : problem_(problem), iterations_(iterations), progress_(progress) {}
  ceres::CallbackReturnType operator()(
      const ceres::IterationSummary& summary) override {
    PretrainIteration row;
    row.problem = problem_;
    row.iteration = summary.iteration;
    row.seconds = summary.cumulative_time_in_seconds;
    row.cost = summary.cost;
    row.gradient_norm = summary.gradient_norm;
    iterations_->push_back(row);
    if (progress_) progress_(row);
    return ceres::SOLVER_CONTINUE;
  }

 private:
  std::string problem_;
  std::vector<PretrainIteration>* iterations_;
  std::function<void(const PretrainIteration&)> progress_;
};

}  // namespace

TriangleMesh CanonicalBodyMesh(const BodyModel& body,
                               const Eigen::VectorXd& betas,
                               const PoseVector& canonical_pose) {
  return BodyPoser(body, betas)
      .PosedMesh(canonical_pose, Eigen::Vector3d::Zero());
}

Eigen::VectorXd EvaluateAvatarSdf(const Avatar& avatar,
                                  const Eigen::Matrix3Xd& points,
                                  const PoseVector& pose) {
  const ShapeNetwork network(avatar.shape_options);
  CHECK_EQ(static_cast<int>(avatar.shape_parameters.size()),
           network.num_parameters());
  const Eigen::MatrixXd body_pose = BodyPoseOf(pose);
  const int num_points = static_cast<int>(points.cols());
  constexpr int kChunk = 4096;
  const int num_chunks = (num_points + kChunk - 1) / kChunk;
  Eigen::VectorXd sdf(num_points);
  ParallelFor(0, num_chunks, [&](int64_t chunk) {
    const int begin = static_cast<int>(chunk) * kChunk;
    const int count = std::min(kChunk, num_points - begin);
    Eigen::MatrixXd values;
    network.Values(avatar.shape_parameters.data(),
                   points.middleCols(begin, count),
                   body_pose,
                   &values,
                   nullptr);
    sdf.segment(begin, count) = values.row(0).transpose();
  });
  return sdf;
}

TriangleMesh ExtractCanonicalMesh(const Avatar& avatar,
                                  const Eigen::Vector3d& min_corner,
                                  const Eigen::Vector3d& max_corner,
                                  int resolution) {
  CHECK_GE(resolution, 2);
  const Eigen::Vector3d extent = max_corner - min_corner;
  IsoSurfaceGrid grid;
  grid.min_corner = min_corner;
  grid.voxel_size = extent.maxCoeff() / (resolution - 1);
  for (int axis = 0; axis < 3; ++axis) {
    grid.resolution[axis] = std::max(
        2, static_cast<int>(std::ceil(extent[axis] / grid.voxel_size)) + 1);
  }
  Eigen::Matrix3Xd points(3, grid.num_samples());
  int64_t index = 0;
  for (int k = 0; k < grid.resolution.z(); ++k) {
    for (int j = 0; j < grid.resolution.y(); ++j) {
      for (int i = 0; i < grid.resolution.x(); ++i) {
        points.col(index++) = grid.SamplePosition(i, j, k);
      }
    }
  }
  const Eigen::VectorXd sdf =
      EvaluateAvatarSdf(avatar, points, avatar.canonical_pose);
  TriangleMesh mesh = ExtractIsoSurface(
      std::vector<double>(sdf.data(), sdf.data() + sdf.size()), grid);
  KeepLargestComponent(&mesh);
  return mesh;
}

PretrainErrors EvaluatePretraining(const BodyModel& body,
                                   const Avatar& avatar,
                                   int num_points,
                                   double near_surface_sigma,
                                   uint64_t seed) {
  const CanonicalBody canonical =
      MakeCanonicalBody(body, avatar.betas, avatar.canonical_pose, 0.0);
  const MeshDistanceField distance(canonical.mesh);
  const SurfaceSamples surface =
      SampleSurface(canonical.mesh, num_points, seed);
  const std::vector<Eigen::Vector3d> near =
      Jitter(surface.points, near_surface_sigma, seed + 1);
  std::vector<double> target;
  distance.SignedDistances(near, &target);
  const Eigen::VectorXd predicted =
      EvaluateAvatarSdf(avatar, ToMatrix(near), avatar.canonical_pose);
  PretrainErrors errors;
  errors.near_surface_sdf_rms =
      std::sqrt((predicted - Eigen::Map<const Eigen::VectorXd>(target.data(),
                                                               target.size()))
                    .squaredNorm() /
                num_points);
  const SkinningNetwork skinning(avatar.skinning_options);
  Eigen::MatrixXd weights;
  skinning.Weights(avatar.skinning_parameters.data(),
                   ToMatrix(surface.points),
                   &weights,
                   nullptr);
  errors.skinning_l1 = (weights - SampleWeights(canonical, surface))
                           .cwiseAbs()
                           .colwise()
                           .sum()
                           .mean();
  return errors;
}

PretrainResult PretrainAvatar(
    const BodyModel& body,
    const Avatar& initial,
    const PretrainOptions& options,
    const std::function<void(const PretrainIteration&)>& progress) {
  PretrainResult result;
  result.avatar = initial;
  Avatar& avatar = result.avatar;
  const ShapeNetwork shape(avatar.shape_options);
  const SkinningNetwork skinning(avatar.skinning_options);
  if (avatar.shape_parameters.empty()) {
    avatar.shape_parameters.resize(shape.num_parameters());
    shape.InitializeGeometric(
        0.5, options.seed, avatar.shape_parameters.data());
  }
  if (avatar.skinning_parameters.empty()) {
    avatar.skinning_parameters.resize(skinning.num_parameters());
    skinning.Initialize(options.seed + 1, avatar.skinning_parameters.data());
  }
  CHECK_EQ(static_cast<int>(avatar.shape_parameters.size()),
           shape.num_parameters());
  CHECK_EQ(static_cast<int>(avatar.skinning_parameters.size()),
           skinning.num_parameters());

  // Samples and targets.
  const CanonicalBody canonical = MakeCanonicalBody(
      body, avatar.betas, avatar.canonical_pose, options.box_padding);
  const MeshDistanceField distance(canonical.mesh);
  const SurfaceSamples surface = SampleSurface(
      canonical.mesh, options.num_near_surface_points, options.seed + 2);
  std::vector<Eigen::Vector3d> sdf_points =
      Jitter(surface.points, options.near_surface_sigma, options.seed + 3);
  std::mt19937_64 random(options.seed + 4);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int i = 0; i < options.num_uniform_points; ++i) {
    const Eigen::Vector3d t(unit(random), unit(random), unit(random));
    sdf_points.push_back(canonical.box_min +
                         t.cwiseProduct(canonical.box_max - canonical.box_min));
  }
  std::vector<double> sdf_targets;
  distance.SignedDistances(sdf_points, &sdf_targets);
  const SurfaceSamples eikonal_surface = SampleSurface(
      canonical.mesh, options.num_eikonal_points, options.seed + 5);
  const std::vector<Eigen::Vector3d> eikonal_points =
      Jitter(eikonal_surface.points, options.eikonal_sigma, options.seed + 6);
  const SurfaceSamples skinning_surface = SampleSurface(
      canonical.mesh, options.num_skinning_points, options.seed + 7);
  Eigen::Matrix3Xd bone_points;
  Eigen::MatrixXd bone_weights;
  BonePoints(
      canonical, options.bone_points_per_bone, &bone_points, &bone_weights);

  const Eigen::VectorXd body_pose = BodyPoseOf(avatar.canonical_pose);
  const CanonicalSdfTerm sdf_term(
      &shape,
      ToMatrix(sdf_points),
      Eigen::Map<const Eigen::VectorXd>(sdf_targets.data(), sdf_targets.size()),
      body_pose,
      options.sdf_weight);
  const EikonalTerm eikonal_term(
      &shape, ToMatrix(eikonal_points), body_pose, options.eikonal_weight);
  const SkinningWeightTerm skinning_term(
      &skinning,
      ToMatrix(skinning_surface.points),
      SampleWeights(canonical, skinning_surface),
      options.skinning_weight);
  const SkinningWeightTerm bone_term(
      &skinning, bone_points, bone_weights, options.bone_weight);

  result.initial_errors = EvaluatePretraining(body,
                                              avatar,
                                              options.num_evaluation_points,
                                              options.near_surface_sigma,
                                              options.seed + 100);
  // Skinning first, then shape; each one block of one network's weights.
  const auto solve = [&](const std::string& name,
                         TermObjective* objective,
                         double time_limit,
                         std::vector<double>* weights) {
    const ceres::GradientProblem problem(objective);  // Owns the objective.
    ProgressCallback callback(name, &result.iterations, progress);
    ceres::GradientProblemSolver::Options solver_options;
    solver_options.line_search_direction_type = ceres::LBFGS;
    solver_options.max_num_iterations = options.max_iterations;
    solver_options.max_solver_time_in_seconds = time_limit;
    // Stop on the iteration or time budget, not on small relative decrease.
    solver_options.function_tolerance = 1e-15;
    solver_options.gradient_tolerance = 1e-15;
    solver_options.parameter_tolerance = 1e-15;
    solver_options.logging_type = ceres::SILENT;
    solver_options.callbacks.push_back(&callback);
    ceres::GradientProblemSolver::Summary summary;
    ceres::Solve(solver_options, problem, weights->data(), &summary);
    if (!result.solver_report.empty()) result.solver_report += "; ";
    result.solver_report += name + ": " + summary.BriefReport();
  };
  auto* skinning_objective = new TermObjective({skinning.num_parameters()});
  skinning_objective->AddTerm("skinning", &skinning_term, {0});
  skinning_objective->AddTerm("bones", &bone_term, {0});
  solve("skinning",
        skinning_objective,
        options.skinning_time_fraction * options.time_limit_seconds,
        &avatar.skinning_parameters);
  auto* shape_objective = new TermObjective({shape.num_parameters()});
  shape_objective->AddTerm("sdf", &sdf_term, {0});
  shape_objective->AddTerm("eikonal", &eikonal_term, {0});
  const double elapsed =
      result.iterations.empty() ? 0.0 : result.iterations.back().seconds;
  solve("shape",
        shape_objective,
        std::max(1.0, options.time_limit_seconds - elapsed),
        &avatar.shape_parameters);
  result.final_errors = EvaluatePretraining(body,
                                            avatar,
                                            options.num_evaluation_points,
                                            options.near_surface_sigma,
                                            options.seed + 100);
  return result;
}

}  // namespace pina
