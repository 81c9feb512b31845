// Stage 2 of PINA's protocol (paper Sec. 3.2, "Optimization"): the shape
// network, the skinning network and every frame's pose, optimised together
// against the depth frames, starting from a pretrained avatar (stage 1,
// fit/pretrain.h) and the initial poses (pina_init or the user's file).
//
// Objective (paper eqs. 8-11), summed over frames i, each term a mean over its
// samples of frame i:
//   lambda_sdf |SDF(x_d)|           observed points (on-surface, eq. 9)
//   lambda_n   ||n_obs - n_d(x_d)|| a subset of them (normals, eq. 9)
//   lambda_off |SDF(x_d) - SDF_body(x_d)|  points far from the posed proxy
//                                   body and from the observations (eq. 10)
//   lambda_eik (|grad f_sdf(x_c)| - 1)^2   canonical body points jittered by
//                                   eikonal_sigma, conditioned on p_i (eq. 11)
//   lambda_free |min(SDF(x_d) - m, 0)|  points the camera saw through, near
//                                   the person (fit/free_space.h; not in the
//                                   paper; frames with a camera only)
//   lambda_skin |w(x_c) - w_diffused(x_c)|^2  the skinning prior for clothing
//                                   off the body (fit/skinning_prior.h; not in
//                                   the paper; off by default)
// plus two weak pose terms that the paper leaves implicit: a prior towards
// the initial poses (unseen directions, e.g. a limb's twist, would drift) and
// temporal smoothness between consecutive frames (cost_functions/
// pose_residuals.h). The L1 norms are Ceres' SoftLOneLoss (smooth near 0).
//
// Optimisation: rounds of block-coordinate descent on that one objective.
// Every round works on a batch of at most frames_per_round frames
// (RoundFrames: one frame from each of that many equal stretches of the
// sequence, the next one of each stretch every round, so that every frame
// and every part of a turn is visited every ceil(frames / batch) rounds),
// which makes a round's cost independent of the sequence's length. It draws
// fresh samples from the batch's frames (observed subsets, off-surface points
// around the current poses; frame f's samples in round r from a generator
// seeded by (seed, r, f) alone), then
//   1. poses: one ceres::Problem over the batch's pose and translation blocks
//      with the networks held constant (Levenberg-Marquardt; the deformed
//      terms enter as residual blocks through ResidualTermCache, their pose
//      rows batched; the temporal terms reach the neighbours outside the
//      batch, held constant), then
//   2. networks: shape and skinning weights (the shape alone without
//      optimize_skinning) with the poses held constant, by
//      ceres::GradientProblemSolver (L-BFGS) on TermObjective over the batch's
//      terms.
// Why not one L-BFGS over everything: 10^4-10^5 network weights and 75 pose
// values per frame have curvatures orders of magnitude apart, which a single
// quasi-Newton scaling handles badly, while the pose blocks are small enough
// for a second-order solver. Each step lowers the same objective, so the
// rounds minimise it jointly.
//
// Resuming: both solvers start afresh every round (a new Levenberg-Marquardt
// trust region, an empty L-BFGS history), so what a round depends on is the
// round index and JointFitState below. A fit continued from a state saved
// after a round (ContinueJointFit, fit/joint_fit_checkpoint.h) runs the same
// rounds as one that never stopped: bit for bit with the same seed and thread
// count, as long as no time limit cuts a step short.
//
// Frames: observations and poses are in the world frame of the initial poses
// (the body model's frame, y up).
#ifndef PINA_CERES_FIT_JOINT_FIT_H_
#define PINA_CERES_FIT_JOINT_FIT_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/fit/avatar.h"
#include "pina_ceres/fit/free_space.h"
#include "pina_ceres/fit/pretrain.h"
#include "pina_ceres/fit/skinning_prior.h"

namespace pina {

// One frame's observation in the world frame.
struct FitObservation {
  std::string name;          // For messages (the depth file).
  Eigen::Matrix3Xd points;   // Metres.
  Eigen::Matrix3Xd normals;  // Unit, facing the camera.
  // The camera the points were seen with; without it (e.g. points sampled all
  // round a mesh) the frame has no free-space samples.
  std::optional<FitCamera> camera;
};

// Camera-frame points and normals (data/prepared_frame.h) moved to the world
// frame. InputError naming `name` when there are no points or the counts
// differ.
FitObservation ObservationInWorld(const std::string& name,
                                  const std::vector<Eigen::Vector3d>& points,
                                  const std::vector<Eigen::Vector3d>& normals,
                                  const Eigen::Isometry3d& world_from_cam);

struct JointFitOptions {
  // Samples per frame and round.
  int surface_points = 800;  // On-surface SDF term.
  int normal_points = 200;   // Normal term (the first of those).
  int off_surface_points = 400;
  int eikonal_points = 100;
  // Off-surface points: uniform in the posed proxy body's box grown by
  // off_surface_padding, kept when at least off_surface_min_body_distance from
  // the proxy's surface and off_surface_min_observation_distance from every
  // observed point (so that clothing the proxy lacks is not carved away).
  double off_surface_padding = 0.2;
  double off_surface_min_body_distance = 0.08;
  double off_surface_min_observation_distance = 0.04;
  double eikonal_sigma = 0.05;
  // Free-space points: observed points and posed proxy vertices displaced by
  // N(0, free_space_sigma^2), kept when the camera saw through them by at
  // least free_space_depth_margin (FreeSpaceMap, cells of
  // free_space_cell_size) and they are at least
  // free_space_min_observation_distance from every observed point; their SDF
  // must be at least free_space_margin (half that distance: the surface the
  // camera saw is the nearest one, give or take the depth noise).
  int free_space_points = 200;
  double free_space_sigma = 0.05;
  double free_space_depth_margin = 0.02;
  double free_space_min_observation_distance = 0.02;
  double free_space_cell_size = 0.015;
  double free_space_margin = 0.01;
  // Term weights (lambda above). lambda_n 0.1 as in the public PINA-family
  // code (IMPLEMENTATION_NOTES.md); the paper states no lambda_off. That code's
  // lambda_eik 0.5 (with Adam) held the field back here: in joint_fit_test's
  // thicker subject, 2 rounds reached 11.9 -> 6.8 mm mean |SDF| with 0.5 and
  // passed the test's halving with 0.1 or 0.
  double sdf_weight = 1.0;
  double normal_weight = 0.1;
  double off_surface_weight = 0.1;
  double eikonal_weight = 0.1;
  double free_space_weight = 1.0;
  // SoftLOneLoss scales (metres; unit-free for normals): quadratic below,
  // L1 above.
  double sdf_loss_scale = 0.003;
  double normal_loss_scale = 0.1;
  // Pose terms (costs 1/2 |w d|^2 per frame; per radian / per metre). The
  // prior on the translation fixes a gauge freedom: under loose clothing the
  // surface does not pin the body inside it, so the canonical shape and the
  // root translation can shift together at almost no cost. Measured
  // (bench/fit_scenarios.sh, skirt, 240 s) without it: the root drifted from
  // 14.5 mm to 63 mm from the truth while the surface fitted better.
  double initial_pose_rotation_weight = 0.02;
  double initial_pose_translation_weight = 1.0;
  double temporal_rotation_weight = 0.02;
  double temporal_translation_weight = 0.1;
  // The skinning network's prior towards the body's diffused weights (and
  // optional smoothness), in the network step; off when both weights are 0
  // (the default). Per round its samples come from a generator seeded by
  // (seed, round) alone, as the frames' do.
  SkinningPriorOptions skinning_prior;
  // Schedule. A checkpoint records every option but these two
  // (fit/joint_fit_checkpoint.cc: an option added here that changes the
  // rounds belongs in its list too), so a resumed fit may run longer.
  int max_rounds = 1000;              // Rounds in all, resumed ones included.
  double time_limit_seconds = 300.0;  // Stage 2 in all, sampling included.
  int pose_iterations = 4;            // Levenberg-Marquardt per round.
  int network_iterations = 25;        // L-BFGS per round.
  // The networks' line-search minimiser (fit/pretrain.h): L-BFGS with the
  // s'y / y'y initial Hessian scaling (without it the first steps of every
  // round overshoot and the line search spends many evaluations).
  PretrainSolverOptions network_solver{
      ceres::LBFGS,
      ceres::WOLFE,
      ceres::POLAK_RIBIERE,
      /*max_lbfgs_rank=*/20,
      /*use_approximate_eigenvalue_bfgs_scaling=*/true};
  bool optimize_poses = true;
  bool optimize_networks = true;
  // Off: the network step leaves the skinning network as it came (stage 1
  // trained it to the body model's weights) and learns the shape network
  // alone; the skinning prior is then not used. The paper's ablation of
  // learned skinning against the body's weights.
  bool optimize_skinning = true;
  // The normal term also in the pose step (its rows are per-sample VJPs,
  // slower than the batched SDF rows).
  bool pose_step_normals = false;
  // Frames per round (0: all): a sequence longer than this is worked on in
  // batches (RoundFrames). A sequence of at most this many frames runs every
  // frame every round, as a full-batch fit.
  int frames_per_round = 20;
  // Observed points per frame for the reported surface errors (a fixed
  // subset, not the training samples).
  int num_evaluation_points = 1000;
  uint64_t seed = 1;
};

// One solver iteration, for logs and the losses CSV.
struct JointFitIteration {
  int round = 0;
  std::string stage;  // "poses" or "networks".
  int iteration = 0;
  double seconds = 0.0;  // Since the fit started (JointFitState::seconds).
  double cost = 0.0;
};

// How well the avatar explains a frame: mean |SDF| at observed points that
// have a canonical correspondence, and the fraction that have none.
struct FrameSurfaceError {
  double mean_abs_sdf = 0.0;  // Metres.
  double without_root_fraction = 0.0;
};

// Where a fit stands between rounds: everything the next round depends on
// besides the inputs (body, frames, initial poses) and the options, plus the
// history a result reports. Saved and read by fit/joint_fit_checkpoint.h.
struct JointFitState {
  Avatar avatar;       // The current weights (the start avatar's layout).
  PoseSequence poses;  // The current poses, one per frame; the avatar's betas.
  int rounds = 0;      // Rounds completed: the index of the next round.
  double seconds = 0.0;  // Time the fit has spent (counts to its limit).
  std::vector<FrameSurfaceError> initial_errors;  // Before round 0.
  std::vector<JointFitIteration> iterations;      // Every solver iteration.
};

// The state the fit ended in, and how well it explains the frames.
struct JointFitResult : JointFitState {
  std::vector<FrameSurfaceError> final_errors;
  // A stop request (JointFitCallbacks::should_stop) ended the fit before its
  // round and time limits.
  bool interrupted = false;
};

// The frames round `round` works on, ascending: all of them when
// frames_per_round is 0 or at least num_frames; otherwise frames_per_round
// of them, one from each of frames_per_round consecutive stretches of the
// sequence (as equal as the division allows), at the stretch's position
// `round` modulo its length.
std::vector<int> RoundFrames(int num_frames, int frames_per_round, int round);

// What a round works on, before its steps run.
struct JointFitRound {
  int round = 0;
  std::vector<int> frames;  // RoundFrames.
  // Samples of the round's terms over its frames (on-surface, normal,
  // off-surface, Eikonal): what every evaluation of its objective evaluates.
  int num_samples = 0;
};

// What the caller hears of a running fit; each may be empty. All are called
// from the calling thread.
struct JointFitCallbacks {
  // When a round's samples are drawn, before its steps.
  std::function<void(const JointFitRound&)> round_started;
  // After every solver iteration.
  std::function<void(const JointFitIteration&)> progress;
  // After every completed round, with the state the next round starts from
  // (e.g. to write a checkpoint).
  std::function<void(const JointFitState&)> round_done;
  // Polled before every step and after every solver iteration. Once it
  // returns true, the running step ends after that iteration (its parameters
  // are kept), no other step starts and the fit returns, interrupted. The
  // round it stopped in does not count in `rounds`: continuing from the
  // returned state runs that round again, with fresh samples at the
  // parameters reached (so unlike a state from round_done, it is not the
  // state an uninterrupted fit would have passed through).
  std::function<bool()> should_stop;
};

// Optimises `initial` (pretrained; its betas and canonical pose define the
// skeleton and the proxy body) and the poses, one per observation, starting
// from `initial_poses`: StartJointFit, then ContinueJointFit. InputError when
// the counts differ or a frame has no points.
JointFitResult FitAvatarToFrames(const BodyModel& body,
                                 const Avatar& initial,
                                 const std::vector<FitObservation>& frames,
                                 const PoseSequence& initial_poses,
                                 const JointFitOptions& options,
                                 const JointFitCallbacks& callbacks = {});

// The state before round 0 (`initial`, `initial_poses` with the avatar's
// betas, their surface errors), its time counted in `seconds`. InputError as
// FitAvatarToFrames.
JointFitState StartJointFit(const BodyModel& body,
                            const Avatar& initial,
                            const std::vector<FitObservation>& frames,
                            const PoseSequence& initial_poses,
                            const JointFitOptions& options);

// Runs rounds from `state` (StartJointFit's, one passed to round_done, or one
// read back from a checkpoint) until options.max_rounds rounds are done in
// all, the fit has spent options.time_limit_seconds in all (state.seconds
// included) or a stop is requested. `frames`, `initial_poses` and `options`
// must be those the state was fitted with (CheckJointFitCheckpoint tells);
// InputError as FitAvatarToFrames and when the state has another number of
// frames.
JointFitResult ContinueJointFit(const BodyModel& body,
                                const std::vector<FitObservation>& frames,
                                const PoseSequence& initial_poses,
                                const JointFitOptions& options,
                                JointFitState state,
                                const JointFitCallbacks& callbacks = {});

// Surface errors of `avatar` posed by `poses` on up to `max_points` observed
// points per frame (a deterministic subset for `seed`).
std::vector<FrameSurfaceError> EvaluateSurfaceErrors(
    const BodyModel& body,
    const Avatar& avatar,
    const std::vector<FitObservation>& frames,
    const PoseSequence& poses,
    int max_points,
    uint64_t seed);

}  // namespace pina

#endif  // PINA_CERES_FIT_JOINT_FIT_H_
