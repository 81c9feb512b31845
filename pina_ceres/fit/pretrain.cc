#include "pina_ceres/fit/pretrain.h"

#include <ceres/gradient_problem.h>
#include <ceres/gradient_problem_solver.h>
#include <ceres/iteration_callback.h>
#include <glog/logging.h>

#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <memory>
#include <mutex>
#include <random>
#include <thread>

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

SkinningKlTerm::SkinningKlTerm(const SkinningNetwork* network,
                               Eigen::Matrix3Xd points,
                               Eigen::MatrixXd target_weights,
                               double weight)
    : CanonicalTerm(network, std::move(points), weight),
      target_(std::move(target_weights)) {
  CHECK_EQ(target_.cols(), points_.cols());
  CHECK_EQ(target_.rows(), network->num_bones());
  entropy_.resize(target_.cols());
  for (int s = 0; s < target_.cols(); ++s) {
    double h = 0.0;
    for (int b = 0; b < target_.rows(); ++b) {
      const double t = target_(b, s);
      if (t > 0) h -= t * std::log(t);
    }
    entropy_[s] = h;
  }
}

bool SkinningKlTerm::Run(double const* const* parameters,
                         const SampleRange& range) const {
  const int count = range.count();
  const double scale = network_->options().logit_scale;
  const Eigen::MatrixXd points = points_.middleCols(range.begin, count);
  const auto target = target_.middleCols(range.begin, count);
  // The network's MLP directly, for a log-softmax that stays finite where a
  // weight underflows.
  Mlp::Workspace workspace;
  Eigen::MatrixXd logits;
  network_->mlp().Forward(parameters[0],
                          points,
                          &logits,
                          range.takes_gradient() ? &workspace : nullptr);
  // log w = scale l - logsumexp(scale l), per column.
  Eigen::MatrixXd log_weights = scale * logits;
  for (int s = 0; s < count; ++s) {
    auto column = log_weights.col(s);
    const double top = column.maxCoeff();
    column.array() -= top + std::log((column.array() - top).exp().sum());
  }
  Eigen::Map<Eigen::VectorXd> r(range.residuals, count);
  for (int s = 0; s < count; ++s) {
    // KL = -H(t) - sum_b t_b log w_b >= 0 (clamped against rounding).
    const double kl = std::max(
        0.0,
        -entropy_[range.begin + s] - target.col(s).dot(log_weights.col(s)));
    r[s] = weight_ * std::sqrt(2.0 * kl);
  }
  std::vector<double> storage;
  const double* residual_weights = GradientWeights(range, count, &storage);
  if (residual_weights == nullptr) return r.allFinite();
  // d r_s / d(scaled logits) = weight^2 (w - t) / r_s. Where r_s = 0 the
  // training weight q_s = rho' r_s is 0 as well and q_s / r_s is rho' (1
  // without a loss function); a Jacobian row there (Problem path, q_s = 1)
  // is the subgradient 0 of |.| at its kink, taken as 0.
  Eigen::MatrixXd logit_gradient(log_weights.rows(), count);
  for (int s = 0; s < count; ++s) {
    double factor = 0.0;
    if (r[s] > 0) {
      factor = residual_weights[s] / r[s];
    } else if (range.weight_function != nullptr) {
      factor = 1.0;
    }
    logit_gradient.col(s) =
        (factor * weight_ * weight_ * scale) *
        (log_weights.col(s).array().exp().matrix() - target.col(s));
  }
  network_->mlp().Backward(
      parameters[0], workspace, logit_gradient, range.gradients[0], nullptr);
  return r.allFinite();
}

Avatar DefaultAvatarLayout() {
  Avatar avatar;
  avatar.shape_options.hidden_widths = {96, 96, 96, 96};
  avatar.shape_options.skip_layers = {2};
  avatar.shape_options.num_frequencies = 6;
  avatar.skinning_options.hidden_widths = {64, 64, 64};
  return avatar;
}

void ApplySolverOptions(const PretrainSolverOptions& solver,
                        ceres::GradientProblemSolver::Options* options) {
  options->line_search_direction_type = solver.line_search_direction;
  options->line_search_type = solver.line_search_type;
  options->nonlinear_conjugate_gradient_type =
      solver.nonlinear_conjugate_gradient_type;
  options->max_lbfgs_rank = solver.max_lbfgs_rank;
  options->use_approximate_eigenvalue_bfgs_scaling =
      solver.use_approximate_eigenvalue_bfgs_scaling;
}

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
  return ExtractCanonicalMesh(avatar, grid);
}

TriangleMesh ExtractCanonicalMesh(const Avatar& avatar,
                                  const IsoSurfaceGrid& grid) {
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
  using Clock = std::chrono::steady_clock;
  const Clock::time_point start = Clock::now();
  PretrainResult result;
  result.avatar = initial;
  Avatar& avatar = result.avatar;
  const ShapeNetwork shape(avatar.shape_options);
  const SkinningNetwork skinning(avatar.skinning_options);
  if (avatar.shape_parameters.empty()) {
    avatar.shape_parameters.resize(shape.num_parameters());
    shape.InitializeGeometric(0.5,
                              options.seed,
                              avatar.shape_parameters.data(),
                              options.spherical_quadrature_init);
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

  // Conditioned on a zero pose input: the proxy is the same at every pose, so
  // the weights of the pose input get no gradient and stay as initialised
  // (zero after geometric initialisation). Stage 2 then starts from a shape
  // that does not depend on the pose. Conditioned on the canonical pose, they
  // would act as extra biases and give an arbitrary shape at the frames'
  // poses (measured on data_samples/walk: mean |SDF| at the observed points
  // 57 mm before stage 2).
  const Eigen::VectorXd body_pose = Eigen::VectorXd::Zero(kBodyPoseDim);
  const CanonicalSdfTerm sdf_term(
      &shape,
      ToMatrix(sdf_points),
      Eigen::Map<const Eigen::VectorXd>(sdf_targets.data(), sdf_targets.size()),
      body_pose,
      options.sdf_weight);
  const EikonalTerm eikonal_term(
      &shape, ToMatrix(eikonal_points), body_pose, options.eikonal_weight);
  const Eigen::MatrixXd skinning_targets =
      SampleWeights(canonical, skinning_surface);
  std::unique_ptr<ResidualTerm> skinning_term, bone_term;
  if (options.skinning_loss == PretrainSkinningLoss::kKlDivergence) {
    skinning_term =
        std::make_unique<SkinningKlTerm>(&skinning,
                                         ToMatrix(skinning_surface.points),
                                         skinning_targets,
                                         options.skinning_weight);
    bone_term = std::make_unique<SkinningKlTerm>(
        &skinning, bone_points, bone_weights, options.bone_weight);
  } else {
    skinning_term =
        std::make_unique<SkinningWeightTerm>(&skinning,
                                             ToMatrix(skinning_surface.points),
                                             skinning_targets,
                                             options.skinning_weight);
    bone_term = std::make_unique<SkinningWeightTerm>(
        &skinning, bone_points, bone_weights, options.bone_weight);
  }

  result.initial_errors = EvaluatePretraining(body,
                                              avatar,
                                              options.num_evaluation_points,
                                              options.near_surface_sigma,
                                              options.seed + 100);
  // One ceres::GradientProblemSolver per network, each over one block: its
  // weights. Both problems' iterations are collected per problem and
  // concatenated (skinning, then shape) at the end.
  struct Solve {
    std::string name;
    std::unique_ptr<TermObjective> objective;
    const PretrainSolverOptions* solver;
    std::vector<double>* weights;
    double time_limit = 0.0;
    std::vector<PretrainIteration> iterations;
    PretrainSolveStats stats;
    std::string report;
    std::exception_ptr error;
  };
  std::mutex progress_mutex;
  const auto run = [&](Solve* solve) {
    try {
      const ceres::GradientProblem problem(solve->objective.release());
      ProgressCallback callback(
          solve->name, &solve->iterations, [&](const PretrainIteration& row) {
            if (!progress) return;
            std::lock_guard<std::mutex> lock(progress_mutex);
            progress(row);
          });
      ceres::GradientProblemSolver::Options solver_options;
      ApplySolverOptions(*solve->solver, &solver_options);
      solver_options.max_num_iterations = options.max_iterations;
      solver_options.max_solver_time_in_seconds =
          std::max(0.1, solve->time_limit);
      // Stop on the iteration or time budget, not on small relative decrease.
      solver_options.function_tolerance = 1e-15;
      solver_options.gradient_tolerance = 1e-15;
      solver_options.parameter_tolerance = 1e-15;
      solver_options.logging_type = ceres::SILENT;
      solver_options.callbacks.push_back(&callback);
      std::string invalid;
      CHECK(solver_options.IsValid(&invalid)) << invalid;
      ceres::GradientProblemSolver::Summary summary;
      ceres::Solve(solver_options, problem, solve->weights->data(), &summary);
      PretrainSolveStats& stats = solve->stats;
      stats.problem = solve->name;
      stats.iterations = static_cast<int>(summary.iterations.size());
      stats.cost_evaluations = summary.num_cost_evaluations;
      stats.gradient_evaluations = summary.num_gradient_evaluations;
      stats.seconds = summary.total_time_in_seconds;
      stats.evaluation_seconds = summary.cost_evaluation_time_in_seconds +
                                 summary.gradient_evaluation_time_in_seconds;
      stats.initial_cost = summary.initial_cost;
      stats.final_cost = summary.final_cost;
      solve->report = solve->name + ": " + summary.BriefReport();
    } catch (...) {
      solve->error = std::current_exception();
    }
  };

  Solve skinning_solve;
  skinning_solve.name = "skinning";
  skinning_solve.objective = std::make_unique<TermObjective>(
      std::vector<int>{skinning.num_parameters()});
  skinning_solve.objective->AddTerm("skinning", skinning_term.get(), {0});
  if (options.bone_weight > 0 && bone_term->num_samples() > 0) {
    skinning_solve.objective->AddTerm("bones", bone_term.get(), {0});
  }
  skinning_solve.solver = &options.skinning_solver;
  skinning_solve.weights = &avatar.skinning_parameters;
  Solve shape_solve;
  shape_solve.name = "shape";
  shape_solve.objective =
      std::make_unique<TermObjective>(std::vector<int>{shape.num_parameters()});
  shape_solve.objective->AddTerm("sdf", &sdf_term, {0});
  if (eikonal_term.num_samples() > 0 && options.eikonal_weight > 0) {
    shape_solve.objective->AddTerm("eikonal", &eikonal_term, {0});
  }
  shape_solve.solver = &options.shape_solver;
  shape_solve.weights = &avatar.shape_parameters;

  // The time limit covers the set-up above too.
  const auto seconds_left = [&]() {
    return options.time_limit_seconds -
           std::chrono::duration<double>(Clock::now() - start).count();
  };
  if (options.concurrent_solves && NumThreads() >= 2) {
    // One thread per problem; the networks' passes then run single-threaded
    // (one chunk, Eigen without its own threads) and the settings are put back
    // afterwards.
    const int num_threads = NumThreads();
    const int eigen_threads = Eigen::nbThreads();
    SetNumThreads(1);
    Eigen::setNbThreads(1);
    skinning_solve.time_limit = shape_solve.time_limit = seconds_left();
    std::thread skinning_thread(run, &skinning_solve);
    run(&shape_solve);
    skinning_thread.join();
    SetNumThreads(num_threads);
    Eigen::setNbThreads(eigen_threads);
  } else {
    skinning_solve.time_limit = options.skinning_time_fraction * seconds_left();
    run(&skinning_solve);
    shape_solve.time_limit = seconds_left();
    if (!skinning_solve.error) run(&shape_solve);
  }
  for (Solve* solve : {&skinning_solve, &shape_solve}) {
    if (solve->error) std::rethrow_exception(solve->error);
    result.iterations.insert(result.iterations.end(),
                             solve->iterations.begin(),
                             solve->iterations.end());
    result.solves.push_back(solve->stats);
  }
  result.solver_report = skinning_solve.report + "; " + shape_solve.report;
  result.final_errors = EvaluatePretraining(body,
                                            avatar,
                                            options.num_evaluation_points,
                                            options.near_surface_sigma,
                                            options.seed + 100);
  return result;
}

}  // namespace pina
