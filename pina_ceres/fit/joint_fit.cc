#include "pina_ceres/fit/joint_fit.h"

#include <ceres/ceres.h>
#include <ceres/gradient_problem.h>
#include <ceres/gradient_problem_solver.h>
#include <ceres/iteration_callback.h>
#include <glog/logging.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <numeric>
#include <random>
#include <unordered_set>
#include <utility>

#include "cost_functions/canonical_terms.h"
#include "cost_functions/deformed_sdf_terms.h"
#include "cost_functions/one_sided_term.h"
#include "cost_functions/pose_residuals.h"
#include "cost_functions/residual_term_cost_function.h"
#include "pina_ceres/deform/canonical_skeleton.h"
#include "pina_ceres/deform/diffused_skinning.h"
#include "pina_ceres/deform/network_skinning_field.h"
#include "pina_ceres/fit/avatar_mesh.h"
#include "pina_ceres/fit/pretrain.h"
#include "pina_ceres/fit/term_objective.h"
#include "pina_ceres/geometry/mesh_distance.h"
#include "pina_ceres/util/error.h"

namespace pina {
namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// The networks, skeleton and search settings of one avatar, wired into a
// DeformedAvatarModel (which points into this object: not copyable).
struct AvatarContext {
  AvatarContext(const BodyModel& body, const Avatar& avatar)
      : poser(body, avatar.betas),
        skeleton(poser, avatar.canonical_pose),
        shape(avatar.shape_options),
        skinning(avatar.skinning_options),
        canonical_mesh(
            CanonicalBodyMesh(body, avatar.betas, avatar.canonical_pose)) {
    CHECK_EQ(static_cast<int>(avatar.shape_parameters.size()),
             shape.num_parameters());
    CHECK_EQ(static_cast<int>(avatar.skinning_parameters.size()),
             skinning.num_parameters());
    model.shape = &shape;
    model.skinning = &skinning;
    model.skeleton = &skeleton;
    // 10 cm around the canonical body: Broyden iterates wander a few
    // centimetres in the body's thin direction.
    model.search.canonical_box = CanonicalAvatarBox(avatar, body, 0.1);
    // Broyden on a grid of the skinning network (resampled whenever its
    // weights change), Newton on the network: BENCHMARKS.md, ~5x faster.
    model.search_grid =
        std::make_shared<NetworkSkinningGridCache>(model.search.canonical_box);
    model.newton_steps = 4;
  }
  AvatarContext(const AvatarContext&) = delete;
  AvatarContext& operator=(const AvatarContext&) = delete;

  BodyPoser poser;
  CanonicalSkeleton skeleton;
  ShapeNetwork shape;
  SkinningNetwork skinning;
  TriangleMesh canonical_mesh;
  DeformedAvatarModel model;
};

// `count` distinct indices of [0, n) (all of them, shuffled, when count >= n).
std::vector<int> SampleIndices(int n, int count, std::mt19937_64* random) {
  std::vector<int> indices(n);
  std::iota(indices.begin(), indices.end(), 0);
  count = std::min(count, n);
  for (int i = 0; i < count; ++i) {
    std::uniform_int_distribution<int> pick(i, n - 1);
    std::swap(indices[i], indices[pick(*random)]);
  }
  indices.resize(count);
  return indices;
}

Eigen::Matrix3Xd Columns(const Eigen::Matrix3Xd& matrix,
                         const std::vector<int>& indices,
                         int begin,
                         int end) {
  Eigen::Matrix3Xd selected(3, end - begin);
  for (int i = begin; i < end; ++i)
    selected.col(i - begin) = matrix.col(indices[i]);
  return selected;
}

// Cells of side `cell` holding an observed point: a query whose 27
// neighbouring cells are all empty is at least `cell` away from every point.
class OccupancyGrid {
 public:
  OccupancyGrid(const Eigen::Matrix3Xd& points, double cell) : cell_(cell) {
    for (int i = 0; i < points.cols(); ++i)
      cells_.insert(Key(Cell(points.col(i))));
  }
  bool Near(const Eigen::Vector3d& query) const {
    const Eigen::Vector3i center = Cell(query);
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dz = -1; dz <= 1; ++dz) {
          if (cells_.count(Key(center + Eigen::Vector3i(dx, dy, dz)))) {
            return true;
          }
        }
      }
    }
    return false;
  }

 private:
  Eigen::Vector3i Cell(const Eigen::Vector3d& point) const {
    return (point / cell_).array().floor().cast<int>();
  }
  static int64_t Key(const Eigen::Vector3i& cell) {
    // 21 bits per axis: +-10^6 cells, kilometres at centimetre cells.
    const int64_t mask = (int64_t{1} << 21) - 1;
    return ((cell.x() & mask) << 42) | ((cell.y() & mask) << 21) |
           (cell.z() & mask);
  }

  double cell_;
  std::unordered_set<int64_t> cells_;
};

// The generator of frame `frame`'s samples in round `round`: seeded by
// (seed, round, frame) alone, so that a round draws the same samples whether
// the fit ran through or was resumed before it (and whatever other frames or
// rounds drew).
std::mt19937_64 SampleGenerator(uint64_t seed, int round, int frame) {
  std::seed_seq sequence{static_cast<uint32_t>(seed),
                         static_cast<uint32_t>(seed >> 32),
                         static_cast<uint32_t>(round),
                         static_cast<uint32_t>(frame)};
  return std::mt19937_64(sequence);
}

// One round's samples of one frame.
struct FrameSamples {
  Eigen::Matrix3Xd surface_points;
  Eigen::Matrix3Xd normal_points;
  Eigen::Matrix3Xd normal_normals;
  Eigen::Matrix3Xd off_points;
  Eigen::VectorXd off_body_sdf;
  Eigen::Matrix3Xd eikonal_points;
  Eigen::Matrix3Xd free_points;
};

// What a frame's free-space samples are drawn from: its map and the
// observations' occupancy at free_space_min_observation_distance.
struct FreeSpaceView {
  FreeSpaceView(const FitObservation& frame, const JointFitOptions& options)
      : map(frame.points, *frame.camera, options.free_space_cell_size),
        occupancy(frame.points, options.free_space_min_observation_distance) {}
  FreeSpaceMap map;
  OccupancyGrid occupancy;
};

FrameSamples DrawSamples(const AvatarContext& context,
                         const FitObservation& frame,
                         const OccupancyGrid& occupancy,
                         const FreeSpaceView* free_space,
                         const PoseVector& pose,
                         const Eigen::Vector3d& translation,
                         const JointFitOptions& options,
                         std::mt19937_64* random) {
  FrameSamples samples;
  const int num_points = static_cast<int>(frame.points.cols());
  const std::vector<int> indices =
      SampleIndices(num_points, options.surface_points, random);
  const int num_surface = static_cast<int>(indices.size());
  const int num_normals = std::min(options.normal_points, num_surface);
  samples.surface_points = Columns(frame.points, indices, 0, num_surface);
  samples.normal_points = Columns(frame.points, indices, 0, num_normals);
  samples.normal_normals = Columns(frame.normals, indices, 0, num_normals);

  // Off-surface: rejection sampling in the posed proxy's grown box, in
  // batches (one batched signed-distance query each).
  const TriangleMesh proxy = context.poser.PosedMesh(pose, translation);
  const MeshDistanceField proxy_distance(proxy);
  Eigen::Vector3d box_min, box_max;
  proxy.BoundingBox(&box_min, &box_max);
  box_min.array() -= options.off_surface_padding;
  box_max.array() += options.off_surface_padding;
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<Eigen::Vector3d> kept;
  std::vector<double> kept_sdf;
  for (int attempt = 0; attempt < 20 && static_cast<int>(kept.size()) <
                                            options.off_surface_points;
       ++attempt) {
    std::vector<Eigen::Vector3d> candidates;
    for (int i = 0; i < 2 * options.off_surface_points; ++i) {
      const Eigen::Vector3d t(unit(*random), unit(*random), unit(*random));
      const Eigen::Vector3d candidate =
          box_min + t.cwiseProduct(box_max - box_min);
      if (!occupancy.Near(candidate)) candidates.push_back(candidate);
    }
    std::vector<double> sdf;
    proxy_distance.SignedDistances(candidates, &sdf);
    for (size_t i = 0; i < candidates.size(); ++i) {
      if (std::abs(sdf[i]) < options.off_surface_min_body_distance) continue;
      if (static_cast<int>(kept.size()) == options.off_surface_points) break;
      kept.push_back(candidates[i]);
      kept_sdf.push_back(sdf[i]);
    }
  }
  samples.off_points.resize(3, kept.size());
  samples.off_body_sdf.resize(kept.size());
  for (size_t i = 0; i < kept.size(); ++i) {
    samples.off_points.col(i) = kept[i];
    samples.off_body_sdf[i] = kept_sdf[i];
  }

  // Eikonal: canonical body vertices, jittered.
  const int num_vertices = context.canonical_mesh.num_vertices();
  const std::vector<int> vertices =
      SampleIndices(num_vertices, options.eikonal_points, random);
  std::normal_distribution<double> jitter(0.0, options.eikonal_sigma);
  samples.eikonal_points.resize(3, vertices.size());
  for (size_t i = 0; i < vertices.size(); ++i) {
    samples.eikonal_points.col(i) =
        context.canonical_mesh.vertices[vertices[i]] +
        Eigen::Vector3d(jitter(*random), jitter(*random), jitter(*random));
  }

  // Free space: around observed points (the surface seen) and proxy vertices
  // (the body, e.g. a hand whose wrongly grown surface is seen through).
  if (free_space != nullptr && options.free_space_points > 0 &&
      options.free_space_weight > 0) {
    const int per_source = options.free_space_points;
    const std::vector<int> observed =
        SampleIndices(num_points, per_source, random);
    const std::vector<int> proxy_vertices =
        SampleIndices(proxy.num_vertices(), per_source, random);
    Eigen::Matrix3Xd anchors(3, observed.size() + proxy_vertices.size());
    for (size_t i = 0; i < observed.size(); ++i) {
      anchors.col(i) = frame.points.col(observed[i]);
    }
    for (size_t i = 0; i < proxy_vertices.size(); ++i) {
      anchors.col(observed.size() + i) = proxy.vertices[proxy_vertices[i]];
    }
    samples.free_points = SampleFreeSpace(
        free_space->map,
        anchors,
        options.free_space_points,
        options.free_space_sigma,
        options.free_space_depth_margin,
        [&](const Eigen::Vector3d& point) {
          return !free_space->occupancy.Near(point);
        },
        random);
  }
  return samples;
}

// A frame's loss terms for one round, and their losses (term cost = lambda x
// mean over the term's samples).
struct FrameTerms {
  std::unique_ptr<OnSurfaceSdfTerm> surface;
  std::unique_ptr<SurfaceNormalTerm> normal;
  std::unique_ptr<OffSurfaceSdfTerm> off_surface;
  std::unique_ptr<EikonalTerm> eikonal;
  // One-sided OffSurfaceSdfTerm: SDF >= free_space_margin.
  std::unique_ptr<OneSidedTerm> free_space;
  std::unique_ptr<ceres::LossFunction> surface_loss, normal_loss, off_loss,
      eikonal_loss, free_loss;
};

// lambda |r| / n for |r| >> scale (SoftLOneLoss: 1/2 rho(r^2) ~ scale |r|).
std::unique_ptr<ceres::LossFunction> MeanL1Loss(double lambda,
                                                double scale,
                                                int count) {
  return std::make_unique<ceres::ScaledLoss>(
      new ceres::SoftLOneLoss(scale),
      lambda / (scale * std::max(count, 1)),
      ceres::TAKE_OWNERSHIP);
}

FrameTerms MakeFrameTerms(const AvatarContext& context,
                          FrameSamples samples,
                          const PoseVector& pose,
                          const JointFitOptions& options) {
  FrameTerms terms;
  const int num_surface = static_cast<int>(samples.surface_points.cols());
  const int num_normals = static_cast<int>(samples.normal_points.cols());
  const int num_off = static_cast<int>(samples.off_points.cols());
  const int num_eikonal = static_cast<int>(samples.eikonal_points.cols());
  const int num_free = static_cast<int>(samples.free_points.cols());
  terms.surface = std::make_unique<OnSurfaceSdfTerm>(
      context.model, std::move(samples.surface_points), 1.0);
  terms.surface_loss =
      MeanL1Loss(options.sdf_weight, options.sdf_loss_scale, num_surface);
  if (num_normals > 0 && options.normal_weight > 0) {
    terms.normal =
        std::make_unique<SurfaceNormalTerm>(context.model,
                                            std::move(samples.normal_points),
                                            std::move(samples.normal_normals),
                                            1.0);
    terms.normal_loss = MeanL1Loss(
        options.normal_weight, options.normal_loss_scale, num_normals);
  }
  if (num_off > 0 && options.off_surface_weight > 0) {
    terms.off_surface =
        std::make_unique<OffSurfaceSdfTerm>(context.model,
                                            std::move(samples.off_points),
                                            std::move(samples.off_body_sdf),
                                            1.0);
    terms.off_loss =
        MeanL1Loss(options.off_surface_weight, options.sdf_loss_scale, num_off);
  }
  if (num_free > 0 && options.free_space_weight > 0) {
    terms.free_space =
        std::make_unique<OneSidedTerm>(std::make_unique<OffSurfaceSdfTerm>(
            context.model,
            std::move(samples.free_points),
            Eigen::VectorXd::Constant(num_free, options.free_space_margin),
            1.0));
    terms.free_loss =
        MeanL1Loss(options.free_space_weight, options.sdf_loss_scale, num_free);
  }
  if (num_eikonal > 0 && options.eikonal_weight > 0) {
    terms.eikonal = std::make_unique<EikonalTerm>(
        &context.shape,
        std::move(samples.eikonal_points),
        Eigen::VectorXd(pose.tail<kNumPoseParameters - 3>()),
        1.0);
    // 1/2 (2 lambda / n) r^2 = lambda r^2 / n.
    terms.eikonal_loss = std::make_unique<ceres::ScaledLoss>(
        nullptr,
        2.0 * options.eikonal_weight / num_eikonal,
        ceres::TAKE_OWNERSHIP);
  }
  return terms;
}

// The canonical samples of the skinning prior for one round: uniform points
// of the canonical search box, then the canonical correspondences of the
// first root_points surface samples of every frame of the round (`terms[k]`
// is frame batch[k]'s) at the current weights and poses.
Eigen::Matrix3Xd SkinningPriorPoints(const AvatarContext& context,
                                     const std::vector<int>& batch,
                                     const std::vector<FrameTerms>& terms,
                                     const JointFitState& state,
                                     const SkinningPriorOptions& options,
                                     std::mt19937_64* random) {
  const Eigen::AlignedBox3d& box = context.model.search.canonical_box;
  std::vector<Eigen::Matrix3Xd> parts;
  Eigen::Matrix3Xd uniform(3, options.box_points);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int i = 0; i < options.box_points; ++i) {
    const Eigen::Vector3d t(unit(*random), unit(*random), unit(*random));
    uniform.col(i) = box.min() + t.cwiseProduct(box.sizes());
  }
  parts.push_back(std::move(uniform));
  for (size_t k = 0; k < terms.size() && options.root_points > 0; ++k) {
    const int f = batch[k];
    const Eigen::Matrix3Xd& observed = terms[k].surface->points();
    const int count =
        std::min(options.root_points, static_cast<int>(observed.cols()));
    const double* parameters[] = {state.avatar.shape_parameters.data(),
                                  state.avatar.skinning_parameters.data(),
                                  state.poses.poses[f].data(),
                                  state.poses.translations[f].data()};
    parts.push_back(CanonicalCorrespondences(
        context.model, parameters, observed.leftCols(count)));
  }
  int total = 0;
  for (const Eigen::Matrix3Xd& part : parts) total += part.cols();
  Eigen::Matrix3Xd points(3, total);
  int offset = 0;
  for (const Eigen::Matrix3Xd& part : parts) {
    points.middleCols(offset, part.cols()) = part;
    offset += part.cols();
  }
  return points;
}

// Appends a row per solver iteration, tells the caller, and ends the solve
// after the iteration in which a stop was requested.
class RecordingCallback : public ceres::IterationCallback {
 public:
  // `seconds` gives the fit's time so far.
  RecordingCallback(int round,
                    const std::string& stage,
                    std::function<double()> seconds,
                    std::vector<JointFitIteration>* rows,
                    const JointFitCallbacks* callbacks)
      : round_(round),
        stage_(stage),
        seconds_(std::move(seconds)),
        rows_(rows),
        callbacks_(callbacks) {}
  ceres::CallbackReturnType operator()(
      const ceres::IterationSummary& summary) override {
    JointFitIteration row;
    row.round = round_;
    row.stage = stage_;
    row.iteration = summary.iteration;
    row.seconds = seconds_();
    row.cost = summary.cost;
    rows_->push_back(row);
    if (callbacks_->progress) callbacks_->progress(row);
    if (callbacks_->should_stop && callbacks_->should_stop()) {
      stopped_ = true;
      // The solver keeps the parameters of this iteration.
      return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    }
    return ceres::SOLVER_CONTINUE;
  }
  bool stopped() const { return stopped_; }

 private:
  int round_;
  std::string stage_;
  std::function<double()> seconds_;
  std::vector<JointFitIteration>* rows_;
  const JointFitCallbacks* callbacks_;
  bool stopped_ = false;
};

// The objective over the first `num_free` entries of a TermObjective's flat
// parameter vector, the rest held at `fixed` (the network step: networks
// free, poses fixed). Not owned.
class PrefixObjective : public ceres::FirstOrderFunction {
 public:
  PrefixObjective(const TermObjective* objective,
                  std::vector<double> parameters,
                  int num_free)
      : objective_(objective),
        parameters_(std::move(parameters)),
        gradient_(parameters_.size()),
        num_free_(num_free) {}
  int NumParameters() const override { return num_free_; }
  bool Evaluate(const double* free,
                double* cost,
                double* gradient) const override {
    std::copy(free, free + num_free_, parameters_.begin());
    if (!objective_->Evaluate(
            parameters_.data(),
            cost,
            gradient != nullptr ? gradient_.data() : nullptr)) {
      return false;
    }
    if (gradient != nullptr) {
      std::copy(gradient_.begin(), gradient_.begin() + num_free_, gradient);
    }
    return true;
  }

 private:
  const TermObjective* objective_;
  mutable std::vector<double> parameters_;
  mutable std::vector<double> gradient_;
  int num_free_;
};

}  // namespace

FitObservation ObservationInWorld(const std::string& name,
                                  const std::vector<Eigen::Vector3d>& points,
                                  const std::vector<Eigen::Vector3d>& normals,
                                  const Eigen::Isometry3d& world_from_cam) {
  PINA_INPUT_CHECK(!points.empty(), name, ": no observed points");
  PINA_INPUT_CHECK(points.size() == normals.size(),
                   name,
                   ": ",
                   points.size(),
                   " points but ",
                   normals.size(),
                   " normals");
  FitObservation observation;
  observation.name = name;
  observation.points.resize(3, points.size());
  observation.normals.resize(3, points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    observation.points.col(i) = world_from_cam * points[i];
    observation.normals.col(i) = world_from_cam.linear() * normals[i];
  }
  return observation;
}

namespace {

// EvaluateSurfaceErrors with the avatar's context and weights.
std::vector<FrameSurfaceError> SurfaceErrors(
    const AvatarContext& context,
    const std::vector<double>& shape_weights,
    const std::vector<double>& skinning_weights,
    const std::vector<FitObservation>& frames,
    const PoseSequence& poses,
    int max_points,
    uint64_t seed) {
  CHECK_EQ(static_cast<int>(frames.size()), poses.num_frames());
  std::mt19937_64 random(seed);
  std::vector<FrameSurfaceError> errors(frames.size());
  for (size_t f = 0; f < frames.size(); ++f) {
    const int num_points = static_cast<int>(frames[f].points.cols());
    const std::vector<int> indices =
        SampleIndices(num_points, max_points, &random);
    const int count = static_cast<int>(indices.size());
    const OnSurfaceSdfTerm term(
        context.model, Columns(frames[f].points, indices, 0, count), 1.0);
    PoseVector pose = poses.poses[f];
    Eigen::Vector3d translation = poses.translations[f];
    const double* parameters[] = {shape_weights.data(),
                                  skinning_weights.data(),
                                  pose.data(),
                                  translation.data()};
    Eigen::VectorXd residuals(count);
    const bool ok =
        term.Evaluate(parameters, 0, count, residuals.data(), nullptr, nullptr);
    const int with_root = count - term.num_without_root();
    errors[f].without_root_fraction =
        static_cast<double>(term.num_without_root()) / std::max(count, 1);
    errors[f].mean_abs_sdf = ok && with_root > 0
                                 ? residuals.cwiseAbs().sum() / with_root
                                 : std::numeric_limits<double>::infinity();
  }
  return errors;
}

}  // namespace

std::vector<FrameSurfaceError> EvaluateSurfaceErrors(
    const BodyModel& body,
    const Avatar& avatar,
    const std::vector<FitObservation>& frames,
    const PoseSequence& poses,
    int max_points,
    uint64_t seed) {
  const AvatarContext context(body, avatar);
  return SurfaceErrors(context,
                       avatar.shape_parameters,
                       avatar.skinning_parameters,
                       frames,
                       poses,
                       max_points,
                       seed);
}

namespace {

// The checks FitAvatarToFrames documents.
void CheckFitInputs(const std::vector<FitObservation>& frames,
                    const PoseSequence& initial_poses,
                    const JointFitOptions& options) {
  const int num_frames = static_cast<int>(frames.size());
  PINA_INPUT_CHECK(num_frames > 0, "no frames to fit");
  PINA_INPUT_CHECK(initial_poses.num_frames() == num_frames,
                   "initial poses: ",
                   initial_poses.num_frames(),
                   " frames, but ",
                   num_frames,
                   " observed frames");
  for (const FitObservation& frame : frames) {
    PINA_INPUT_CHECK(
        frame.points.cols() > 0, frame.name, ": no observed points");
    PINA_INPUT_CHECK(frame.points.cols() == frame.normals.cols(),
                     frame.name,
                     ": points and normals differ in number");
  }
  CHECK_GT(options.surface_points, 0);
  PINA_INPUT_CHECK(options.free_space_points >= 0 &&
                       options.free_space_weight >= 0.0 &&
                       options.free_space_cell_size > 0.0,
                   "free space: points and weight >= 0 and a positive cell "
                   "size expected");
  const SkinningPriorOptions& prior = options.skinning_prior;
  PINA_INPUT_CHECK(prior.weight >= 0.0 && prior.smoothness_weight >= 0.0 &&
                       prior.smoothness_sigma > 0.0 && prior.box_points >= 0 &&
                       prior.root_points >= 0,
                   "skinning prior: weights >= 0, smoothness sigma > 0 and "
                   "sample counts >= 0 expected");
}

// The same held-out points before and after.
uint64_t EvaluationSeed(const JointFitOptions& options) {
  return options.seed + 7919;
}

JointFitState StartState(const AvatarContext& context,
                         const Avatar& initial,
                         const std::vector<FitObservation>& frames,
                         const PoseSequence& initial_poses,
                         const JointFitOptions& options,
                         Clock::time_point start) {
  JointFitState state;
  state.avatar = initial;
  state.poses = initial_poses;
  state.poses.betas = initial.betas;
  state.initial_errors = SurfaceErrors(context,
                                       initial.shape_parameters,
                                       initial.skinning_parameters,
                                       frames,
                                       state.poses,
                                       options.num_evaluation_points,
                                       EvaluationSeed(options));
  state.seconds = SecondsSince(start);
  return state;
}

// Step 1 of a round: Levenberg-Marquardt over the pose and translation of
// the round's frames (`terms[k]` is frame batch[k]'s), the networks held
// constant, and so are the neighbours outside the batch that the temporal
// terms reach.
void PoseStep(const std::vector<int>& batch,
              const std::vector<FrameTerms>& terms,
              const PoseSequence& initial_poses,
              const JointFitOptions& options,
              double time_left,
              RecordingCallback* callback,
              JointFitState* state) {
  CHECK_EQ(batch.size(), terms.size());
  const int num_frames = state->poses.num_frames();
  std::vector<bool> in_batch(num_frames, false);
  for (int f : batch) in_batch[f] = true;
  std::vector<PoseVector>& poses = state->poses.poses;
  std::vector<Eigen::Vector3d>& translations = state->poses.translations;
  double* shape_weights = state->avatar.shape_parameters.data();
  double* skinning_weights = state->avatar.skinning_parameters.data();
  ResidualTermCache cache;
  ceres::Problem::Options problem_options;
  problem_options.evaluation_callback = &cache;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  auto add_term =
      [&](const ResidualTerm* term, const ceres::LossFunction* loss, int f) {
        if (term == nullptr) return;
        const std::vector<double*> blocks = {shape_weights,
                                             skinning_weights,
                                             poses[f].data(),
                                             translations[f].data()};
        const int index = cache.AddTerm(term, blocks);
        for (int s = 0; s < term->num_samples(); ++s) {
          problem.AddResidualBlock(
              new ResidualTermCostFunction(term, s, &cache, index),
              const_cast<ceres::LossFunction*>(loss),
              blocks);
        }
      };
  PoseResidualWeights prior_weights;
  prior_weights.rotation = options.initial_pose_rotation_weight;
  prior_weights.translation = options.initial_pose_translation_weight;
  PoseResidualWeights temporal_weights;
  temporal_weights.rotation = options.temporal_rotation_weight;
  temporal_weights.translation = options.temporal_translation_weight;
  // Consecutive frames a and a + 1 (each pair once).
  const auto add_temporal = [&](int a) {
    problem.AddResidualBlock(new TemporalSmoothnessCost(temporal_weights),
                             nullptr,
                             poses[a].data(),
                             translations[a].data(),
                             poses[a + 1].data(),
                             translations[a + 1].data());
  };
  for (size_t k = 0; k < batch.size(); ++k) {
    const int f = batch[k];
    add_term(terms[k].surface.get(), terms[k].surface_loss.get(), f);
    add_term(terms[k].off_surface.get(), terms[k].off_loss.get(), f);
    add_term(terms[k].free_space.get(), terms[k].free_loss.get(), f);
    if (options.pose_step_normals) {
      add_term(terms[k].normal.get(), terms[k].normal_loss.get(), f);
    }
    problem.AddResidualBlock(new InitialPoseCost(initial_poses.poses[f],
                                                 initial_poses.translations[f],
                                                 prior_weights),
                             nullptr,
                             poses[f].data(),
                             translations[f].data());
    if (f > 0) add_temporal(f - 1);
    if (f + 1 < num_frames && !in_batch[f + 1]) add_temporal(f);
  }
  for (int f : batch) {
    for (int neighbour : {f - 1, f + 1}) {
      if (neighbour < 0 || neighbour >= num_frames || in_batch[neighbour]) {
        continue;
      }
      problem.SetParameterBlockConstant(poses[neighbour].data());
      problem.SetParameterBlockConstant(translations[neighbour].data());
    }
  }
  problem.SetParameterBlockConstant(shape_weights);
  problem.SetParameterBlockConstant(skinning_weights);
  cache.SetProblem(&problem);

  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type =
      batch.size() == 1 ? ceres::DENSE_QR : ceres::SPARSE_NORMAL_CHOLESKY;
  if (!ceres::IsSparseLinearAlgebraLibraryTypeAvailable(
          solver_options.sparse_linear_algebra_library_type)) {
    solver_options.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  }
  solver_options.max_num_iterations = options.pose_iterations;
  // At most half of the time left when the networks follow, so that a
  // short budget is not spent on poses alone.
  solver_options.max_solver_time_in_seconds =
      std::max(0.5, options.optimize_networks ? 0.5 * time_left : time_left);
  solver_options.num_threads = 1;  // The terms parallelise themselves.
  solver_options.logging_type = ceres::SILENT;
  solver_options.callbacks.push_back(callback);
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);
  VLOG(1) << "poses: " << summary.BriefReport();
}

// Step 2 of a round: L-BFGS over the shape and skinning weights (the shape
// alone without optimize_skinning) on the round's terms (`terms[k]` is frame
// batch[k]'s), the poses held constant.
void NetworkStep(const AvatarContext& context,
                 const std::vector<int>& batch,
                 const std::vector<FrameTerms>& terms,
                 const SkinningPriorTerms& prior,
                 const JointFitOptions& options,
                 double time_left,
                 RecordingCallback* callback,
                 JointFitState* state) {
  CHECK_EQ(batch.size(), terms.size());
  const int num_frames = static_cast<int>(terms.size());
  const int num_shape = context.shape.num_parameters();
  const int num_skinning = context.skinning.num_parameters();
  std::vector<double>& shape_weights = state->avatar.shape_parameters;
  std::vector<double>& skinning_weights = state->avatar.skinning_parameters;
  std::vector<int> block_sizes = {num_shape, num_skinning};
  for (int f = 0; f < num_frames; ++f) {
    block_sizes.push_back(kNumPoseParameters);
    block_sizes.push_back(3);
  }
  TermObjective objective(block_sizes);
  for (int f = 0; f < num_frames; ++f) {
    const std::vector<int> blocks = {0, 1, 2 + 2 * f, 3 + 2 * f};
    const FrameTerms& t = terms[f];
    objective.AddTerm("sdf", t.surface.get(), blocks, t.surface_loss.get());
    if (t.normal) {
      objective.AddTerm("normal", t.normal.get(), blocks, t.normal_loss.get());
    }
    if (t.off_surface) {
      objective.AddTerm(
          "off_surface", t.off_surface.get(), blocks, t.off_loss.get());
    }
    if (t.free_space) {
      objective.AddTerm(
          "free_space", t.free_space.get(), blocks, t.free_loss.get());
    }
    if (t.eikonal) {
      objective.AddTerm("eikonal", t.eikonal.get(), {0}, t.eikonal_loss.get());
    }
  }
  prior.AddTo(&objective, 1);
  std::vector<double> parameters(objective.NumParameters());
  std::copy(shape_weights.begin(), shape_weights.end(), parameters.begin());
  std::copy(skinning_weights.begin(),
            skinning_weights.end(),
            parameters.begin() + num_shape);
  for (int f = 0; f < num_frames; ++f) {
    const PoseVector& pose = state->poses.poses[batch[f]];
    const Eigen::Vector3d& translation = state->poses.translations[batch[f]];
    std::copy(pose.data(),
              pose.data() + kNumPoseParameters,
              parameters.begin() + objective.block_offset(2 + 2 * f));
    std::copy(translation.data(),
              translation.data() + 3,
              parameters.begin() + objective.block_offset(3 + 2 * f));
  }
  // The free parameters are a prefix of the layout (shape, skinning, poses):
  // a held skinning network joins the constant poses.
  const int num_free =
      num_shape + (options.optimize_skinning ? num_skinning : 0);
  std::vector<double> free(parameters.begin(), parameters.begin() + num_free);
  const ceres::GradientProblem problem(
      new PrefixObjective(&objective, parameters, num_free));
  ceres::GradientProblemSolver::Options solver_options;
  ApplySolverOptions(options.network_solver, &solver_options);
  solver_options.max_num_iterations = options.network_iterations;
  solver_options.max_solver_time_in_seconds = std::max(1.0, time_left);
  solver_options.function_tolerance = 1e-12;
  solver_options.gradient_tolerance = 1e-14;
  solver_options.parameter_tolerance = 1e-14;
  solver_options.logging_type = ceres::SILENT;
  solver_options.callbacks.push_back(callback);
  ceres::GradientProblemSolver::Summary summary;
  ceres::Solve(solver_options, problem, free.data(), &summary);
  // The evaluations per iteration show how hard the line search worked (a
  // slow network step is one whose steps shrink, BENCHMARKS.md, issue 11).
  VLOG(1) << "networks: " << summary.BriefReport() << ", "
          << summary.num_cost_evaluations << " cost and "
          << summary.num_gradient_evaluations << " gradient evaluations";
  if (summary.IsSolutionUsable()) {
    std::copy(free.begin(), free.begin() + num_shape, shape_weights.begin());
    if (options.optimize_skinning) {
      std::copy(free.begin() + num_shape, free.end(), skinning_weights.begin());
    }
  }
}

// ContinueJointFit on a context of the state's avatar; `start` is when the
// call began (its time is added to state.seconds).
JointFitResult RunRounds(const AvatarContext& context,
                         const std::vector<FitObservation>& frames,
                         const PoseSequence& initial_poses,
                         const JointFitOptions& options,
                         JointFitState state,
                         const JointFitCallbacks& callbacks,
                         Clock::time_point start) {
  const int num_frames = static_cast<int>(frames.size());
  const double seconds_before = state.seconds;
  const auto seconds = [&] { return seconds_before + SecondsSince(start); };
  const auto stop_requested = [&] {
    return callbacks.should_stop && callbacks.should_stop();
  };
  std::vector<OccupancyGrid> occupancy;
  occupancy.reserve(num_frames);
  for (const FitObservation& frame : frames) {
    occupancy.emplace_back(frame.points,
                           options.off_surface_min_observation_distance);
  }
  std::vector<std::unique_ptr<FreeSpaceView>> free_space(num_frames);
  if (options.free_space_points > 0 && options.free_space_weight > 0) {
    for (int f = 0; f < num_frames; ++f) {
      if (frames[f].camera.has_value()) {
        free_space[f] = std::make_unique<FreeSpaceView>(frames[f], options);
      }
    }
  }
  // The skinning prior's field, solved once per call (deterministic, so a
  // resumed fit solves the same one).
  const SkinningPriorOptions& prior_options = options.skinning_prior;
  std::unique_ptr<SkinningWeightGrid> diffused_skinning;
  if (options.optimize_networks && options.optimize_skinning &&
      prior_options.enabled()) {
    DiffusedSkinningStats stats;
    diffused_skinning =
        std::make_unique<SkinningWeightGrid>(DiffuseBodySkinningWeights(
            context.poser, context.skeleton, prior_options.diffused, &stats));
    VLOG(1) << "diffused skinning: " << stats.dims.transpose() << " nodes, "
            << stats.seconds << " s";
  }

  bool interrupted = false;
  while (state.rounds < options.max_rounds &&
         seconds() < options.time_limit_seconds) {
    if (stop_requested()) {
      interrupted = true;
      break;
    }
    const int round = state.rounds;
    JointFitRound batch;
    batch.round = round;
    batch.frames = RoundFrames(num_frames, options.frames_per_round, round);
    std::vector<FrameTerms> terms;
    terms.reserve(batch.frames.size());
    for (int f : batch.frames) {
      std::mt19937_64 random = SampleGenerator(options.seed, round, f);
      terms.push_back(MakeFrameTerms(context,
                                     DrawSamples(context,
                                                 frames[f],
                                                 occupancy[f],
                                                 free_space[f].get(),
                                                 state.poses.poses[f],
                                                 state.poses.translations[f],
                                                 options,
                                                 &random),
                                     state.poses.poses[f],
                                     options));
      const FrameTerms& t = terms.back();
      for (const ResidualTerm* term :
           std::initializer_list<const ResidualTerm*>{t.surface.get(),
                                                      t.normal.get(),
                                                      t.off_surface.get(),
                                                      t.free_space.get(),
                                                      t.eikonal.get()}) {
        if (term != nullptr) batch.num_samples += term->num_samples();
      }
    }
    if (callbacks.round_started) callbacks.round_started(batch);
    // A step with its own callback; whether a stop request ended it.
    const auto run_step = [&](const char* stage, const auto& step) {
      RecordingCallback callback(
          round, stage, seconds, &state.iterations, &callbacks);
      step(options.time_limit_seconds - seconds(), &callback);
      return callback.stopped();
    };
    if (options.optimize_poses) {
      interrupted = run_step("poses", [&](double time_left, auto* callback) {
        PoseStep(batch.frames,
                 terms,
                 initial_poses,
                 options,
                 time_left,
                 callback,
                 &state);
      });
    }
    if (!interrupted && options.optimize_networks &&
        seconds() < options.time_limit_seconds) {
      interrupted = stop_requested() ||
                    run_step("networks", [&](double time_left, auto* callback) {
                      // The prior's samples: their own stream per round
                      // (the other terms draw the same with or without it).
                      SkinningPriorTerms prior;
                      if (diffused_skinning != nullptr) {
                        std::mt19937_64 prior_random =
                            SampleGenerator(options.seed + 104729, round, 0);
                        const Eigen::Matrix3Xd prior_points =
                            SkinningPriorPoints(context,
                                                batch.frames,
                                                terms,
                                                state,
                                                prior_options,
                                                &prior_random);
                        if (prior_points.cols() > 0) {
                          prior = MakeSkinningPriorTerms(
                              &context.skinning,
                              *diffused_skinning,
                              prior_points,
                              static_cast<double>(batch.frames.size()),
                              prior_options,
                              &prior_random);
                        }
                      }
                      NetworkStep(context,
                                  batch.frames,
                                  terms,
                                  prior,
                                  options,
                                  time_left,
                                  callback,
                                  &state);
                    });
    }
    if (interrupted) break;
    state.rounds = round + 1;
    state.seconds = seconds();
    if (callbacks.round_done) callbacks.round_done(state);
  }

  JointFitResult result;
  static_cast<JointFitState&>(result) = std::move(state);
  result.interrupted = interrupted;
  result.final_errors = SurfaceErrors(context,
                                      result.avatar.shape_parameters,
                                      result.avatar.skinning_parameters,
                                      frames,
                                      result.poses,
                                      options.num_evaluation_points,
                                      EvaluationSeed(options));
  result.seconds = seconds();
  return result;
}

}  // namespace

std::vector<int> RoundFrames(int num_frames, int frames_per_round, int round) {
  CHECK_GE(num_frames, 0);
  CHECK_GE(frames_per_round, 0);
  CHECK_GE(round, 0);
  std::vector<int> batch;
  if (frames_per_round == 0 || frames_per_round >= num_frames) {
    batch.resize(num_frames);
    std::iota(batch.begin(), batch.end(), 0);
    return batch;
  }
  for (int s = 0; s < frames_per_round; ++s) {
    const int64_t begin = int64_t{s} * num_frames / frames_per_round;
    const int64_t end = int64_t{s + 1} * num_frames / frames_per_round;
    batch.push_back(static_cast<int>(begin + round % (end - begin)));
  }
  return batch;
}

JointFitResult FitAvatarToFrames(const BodyModel& body,
                                 const Avatar& initial,
                                 const std::vector<FitObservation>& frames,
                                 const PoseSequence& initial_poses,
                                 const JointFitOptions& options,
                                 const JointFitCallbacks& callbacks) {
  const Clock::time_point start = Clock::now();
  CheckFitInputs(frames, initial_poses, options);
  // One context for both parts (its skinning grid is sampled once).
  const AvatarContext context(body, initial);
  JointFitState state =
      StartState(context, initial, frames, initial_poses, options, start);
  return RunRounds(context,
                   frames,
                   initial_poses,
                   options,
                   std::move(state),
                   callbacks,
                   Clock::now());
}

JointFitState StartJointFit(const BodyModel& body,
                            const Avatar& initial,
                            const std::vector<FitObservation>& frames,
                            const PoseSequence& initial_poses,
                            const JointFitOptions& options) {
  const Clock::time_point start = Clock::now();
  CheckFitInputs(frames, initial_poses, options);
  const AvatarContext context(body, initial);
  return StartState(context, initial, frames, initial_poses, options, start);
}

JointFitResult ContinueJointFit(const BodyModel& body,
                                const std::vector<FitObservation>& frames,
                                const PoseSequence& initial_poses,
                                const JointFitOptions& options,
                                JointFitState state,
                                const JointFitCallbacks& callbacks) {
  const Clock::time_point start = Clock::now();
  CheckFitInputs(frames, initial_poses, options);
  PINA_INPUT_CHECK(state.poses.num_frames() == static_cast<int>(frames.size()),
                   "the fit's state has ",
                   state.poses.num_frames(),
                   " frames, but there are ",
                   frames.size(),
                   " observed frames");
  const AvatarContext context(body, state.avatar);
  return RunRounds(context,
                   frames,
                   initial_poses,
                   options,
                   std::move(state),
                   callbacks,
                   start);
}

}  // namespace pina
