// Pose initialisation: fits the body model to every frame of a depth sequence
// with Ceres (paper Sec. 3.2, "Initialization"), producing the initial poses
// and the shared shape that the avatar fit starts from.
//
// Per frame and per outer iteration (correspondences are refreshed between
// solves, each solve is a few Levenberg-Marquardt iterations):
//   * point-to-surface: every sampled observed point to its closest point on
//     the posed body (a BodyPoint inside the triangle, so it moves with the
//     pose), PointDistanceCost along the body's pseudo-normal;
//   * body-to-observation: body vertices facing the camera and not occluded
//     (decided by a depth render of the current body) to their nearest
//     observed point;
//   * silhouette: the same visible vertices projected into the mask's distance
//     transform;
//   * 2D keypoints (optional, OpenPose BODY_25), confidence weighted;
//   * pose prior (init/pose_prior.h), shape prior, and temporal smoothness to
//     the neighbouring frames (cost_functions/pose_residuals.h).
//   * occluded-joint hold (JointHoldCost): joints whose body part the
//     visibility render shows (almost) nothing of are held towards the
//     frame's start, the neighbours' mean, or (joint pass) the previous frame,
//     rather than drifting into other parts' points.
// Data terms are means over their samples (ScaledLoss with 1 / count) under a
// Cauchy loss; pixel residuals are converted to metres at the body's depth.
// Observed points outside the body (clothing) pull less once a fit is near
// its solution (BodyFitOptions::clothing_aware).
//
// Sequence schedule: frame 0 from the given pose, or automatically (upright,
// facing the camera, at the cloud's centroid, the best of `num_yaw_candidates`
// rotations about the vertical, with a bias towards facing the camera); then
// the shape on frame 0; then tracking, each frame from the previous one
// (extrapolated), a frame whose fit error jumps re-initialised from the
// natural pose and then automatically; then every frame refined in parallel
// against its tracked neighbours; finally all frames and the shared shape
// jointly (a frame that this joint pass leaves invalid is fitted again from
// its pose before it, RepairFrames). Frames whose fit error exceeds
// max_fit_rms, or with too few points near the body (min_inlier_fraction),
// are reported (LOG(WARNING)) and marked invalid.
//
// Frames: the body is posed in the "world" frame; `cam_from_world` maps it to
// the camera (x right, y down, z forward). The world's up direction is taken
// to be the camera's -y.
#ifndef PINA_CERES_INIT_BODY_FITTER_H_
#define PINA_CERES_INIT_BODY_FITTER_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <chrono>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/geometry/camera.h"
#include "pina_ceres/geometry/mesh_distance.h"
#include "pina_ceres/init/body_fit_model.h"
#include "pina_ceres/init/body_fit_residuals.h"
#include "pina_ceres/init/body_visibility.h"
#include "pina_ceres/init/frame_observation.h"
#include "pina_ceres/init/keypoints.h"
#include "pina_ceres/init/pose_prior.h"
#include "pina_ceres/io/image_io.h"

namespace pina {

// Where pass two of a two-pass sequence fit (FitSequence,
// BodyFitOptions::personal_first_frames) starts from an automatic start.
enum class PassTwoStart {
  kPassOne,  // Pass one's pose of the first frame, fitted on the first body.
  kSearch,   // The automatic start, searched again on the first body.
  kBoth,     // Both tracked; the sequence whose frames fit better finished.
};

struct BodyFitOptions {
  // Observation sampling.
  int max_points = 1000;           // Observed points per frame.
  int max_visible_vertices = 600;  // Body-to-observation / silhouette samples.
  double occlusion_tolerance = 0.02;    // Metres behind the rendered depth.
  double max_neighbor_distance = 0.15;  // Body-to-observation search radius.
  int visibility_render_width = 320;    // Visibility render size (scaled).

  // Term weights (costs are means of squared metres) and robust scales.
  double point_to_surface_weight = 1.0;
  double body_to_observation_weight = 0.5;
  double silhouette_weight = 0.5;
  double keypoint_weight = 0.5;
  double tangent_weight = 0.0;  // PointDistanceCost's (0: point-to-plane).
  double robust_scale = 0.02;   // Cauchy scale, metres.
  // The Cauchy scale (metres) of observed points on a limb
  // (FrameObservation::on_thin_part) outside the body when clothing_aware is
  // off (a naked or tight subject), so that a limb the body has missed by
  // tens of centimetres still pulls (a raised arm held down); <= 0, or a
  // clothing-aware fit: robust_scale. At 0.05 the squat with raised arms at
  // 320 x 288 goes from 48.9 to 22.4 mm MPJPE; on the dress (clothing-aware)
  // it would cost 37.5 -> 79.3 mm, hence naked only (BENCHMARKS.md, issue 10).
  double limb_robust_scale = 0.05;
  // Clothing-aware iterations (all but the first outer iteration of a
  // tracking solve, and the refinement and joint passes, when the fit is near
  // its solution) treat observed points outside the body differently: beyond
  // clothing_margin (metres, along the body normal; <= 0: no limit) they are
  // left out (loose clothing, hair, flying pixels); closer ones get
  // outside_weight (PointDistanceCost's) and a Cauchy scale of
  // outside_robust_scale (decided when the correspondence is made). Points on
  // a limb (FrameObservation::on_thin_part) are the exception: kept at full
  // weight and robust_scale however far outside, since a limb the body has
  // missed is not clothing. So points
  // within a few millimetres (noise) still pull and the pull of points further
  // out (clothing) fades. The first iteration treats all points alike so that
  // limbs that moved since the previous frame are attracted. Off: every
  // iteration treats all points alike (best for a naked or skin-tight
  // subject, whose shape the asymmetric weighting biases towards a thinner
  // body).
  bool clothing_aware = true;
  double outside_weight = 0.3;
  double outside_robust_scale = 0.006;
  double clothing_margin = 0.03;
  double min_keypoint_confidence = 0.1;
  PosePriorWeights pose_prior = {0.005, 1.0};
  double shape_prior_weight = 0.003;
  double temporal_rotation_weight = 0.01;     // Per radian.
  double temporal_translation_weight = 0.05;  // Per metre.
  // Occluded joints: a joint whose subtree (the body vertices skinned mostly
  // to it or its descendants) has a visible fraction v below
  // occluded_visible_fraction (visibility render of the current fit) is held
  // towards a reference with occluded_hold_weight (per radian) x (1 - v /
  // occluded_visible_fraction): in tracking the frame's start (the previous
  // frame, extrapolated), in refinement the mean of the neighbours, in the
  // joint pass the previous frame. 0: off.
  double occluded_hold_weight = 0.05;
  double occluded_visible_fraction = 0.05;
  // Legs out of view (a close camera framing the upper body): with both
  // hips' subtrees unseen (their hold weights), the root's tilt from the
  // vertical is pulled with unseen_legs_upright_weight (per unit of
  // |R up - up|, about per radian) x the smaller of the two hips' hold
  // weights / occluded_hold_weight (UprightCost), so the pelvis does not tilt
  // for free (the unseen legs follow it and the spine compensates). Off (0)
  // by default: on four close-camera sequences every weight tried (0.02,
  // 0.05, 0.1) improved the frames it tracked (close camera at 640 x 576:
  // 47.7 -> 27.1 mm on the joints in view at 0.05) but flipped front and
  // back on another sequence (BENCHMARKS.md, issue 10, stop 13).
  double unseen_legs_upright_weight = 0.0;

  // Schedule.
  int num_yaw_candidates = 8;
  // Tie-break towards facing the camera: a candidate's cost is multiplied by
  // 1 + facing_bias (1 - cos(yaw)) / 2 (yaw 0 = facing the camera), so a
  // person seen from the back must fit clearly better to be chosen (front and
  // back views of a clothed body fit almost equally well).
  double facing_bias = 0.3;
  // The automatic start's short fits also fit the shape (each candidate its
  // own, discarded after scoring): with the model's mean shape a person of
  // other proportions lies partly in front of the observation in every pose,
  // and that penalty then outweighs a missed limb (raised arms).
  bool search_fit_shape = true;
  // Sequence level (FitSequence with a personal body): a first personal body
  // from the first this many usable frames (their own fit, pass one), then the
  // whole sequence fitted on it (pass two). With ten shape coefficients the
  // model misses a person's proportions (arms 8 % too long), and the tracking
  // then loses raised arms or turns the body; BENCHMARKS.md, stop 18. 0: off;
  // off when the sequence has no more usable frames than this. Sensitive: 3 or
  // 12 lose the dress on two of three noise draws (stop 19).
  int personal_first_frames = 6;
  // Where pass two starts when the first frame's start is automatic.
  // kBoth: over three noise draws of the issue-10 scenarios at 640x576 and
  // 320x288 (24 sequences), each single start lost sequences that the other
  // kept, and where the two differed by more than 2 mm the better-fitting one
  // was the better one (9 of 9; BENCHMARKS.md, stop 19).
  PassTwoStart pass_two_start = PassTwoStart::kBoth;
  // kBoth: the search's track is compared over pass one's frames first, and
  // tracked through the sequence only when it leaves the other track there
  // (a joint's rotation by more than this many degrees, or the translation
  // by more than this many metres, in a frame both fitted validly).
  double pass_two_agreement_degrees = 15.0;
  double pass_two_agreement_metres = 0.03;
  // Pass two fits its own personal body (on the first, from frames spread
  // over the whole sequence) and refits every frame with it. Off saves about
  // a quarter of the time and loses accuracy (dress 26.5 -> 53.2 mm, stop 19).
  bool pass_two_personal_shape = true;
  int search_outer_iterations = 2;
  int search_inner_iterations = 6;
  int outer_iterations = 3;
  int inner_iterations = 8;
  int refine_outer_iterations = 1;
  int joint_outer_iterations = 2;
  int joint_inner_iterations = 8;
  int joint_max_points = 500;  // Per frame, in the joint pass.
  bool fit_shape = true;
  bool refine_in_parallel = true;
  bool joint_pass = true;
  // A frame whose fit error (FitRms) exceeds max(reinit_min_rms,
  // reinit_factor x the mean of the frames tracked so far), or that fails the
  // validity test below, is recovered: short fits from the natural pose, from
  // every PoseLibrary() pose at the tracked placement and from the automatic
  // start, the best by FrameAssessment::score fitted fully; then a backward
  // pass re-tracks every frame that is still poor from the next good one.
  double reinit_min_rms = 0.008;
  double reinit_factor = 1.5;
  bool use_pose_library = true;
  bool backward_pass = true;
  // Front/back: when the automatic start's runner-up faces the other way
  // (more than 120 degrees apart) and scores within this factor of the best,
  // both are tracked over the first front_back_frames frames and the
  // hypothesis with the lower summed score is kept (0 frames: off).
  double front_back_ratio = 1.25;
  int front_back_frames = 4;
  // The same decision for a recovery that turns the body by more than 90
  // degrees (a side view's front/back confusion): the turned recovery and
  // the best fit keeping the tracked orientation are both tracked over this
  // many frames from the recovered one, and the lower summed score wins
  // (0 or 1: the recovered frame alone decides).
  int recovery_front_back_frames = 6;

  // Evidence of the visible body in the observation (init/body_visibility.h)
  // and the free-space term: visible body vertices in front of the observed
  // surface are pulled back to it along their camera ray.
  EvidenceOptions evidence;
  double free_space_weight = 0.5;
  // Validity: a frame is valid when the fitted body lies inside the
  // observation (at most max_in_front_fraction of its visible vertices in
  // front of the observed surface or outside the mask) and explains part of
  // it (at least min_explained_fraction of the visible vertices, and
  // min_visible_vertices visible at all). Loose clothing only hides body
  // parts, so it does not make a frame invalid; but some of the observed
  // points must lie near the body (min_near_fraction of them within
  // clothing_margin), or a body pressed against a wall of points would pass;
  // and the body must span the mask's rows (FrameAssessment::row_coverage at
  // least min_row_coverage), or a body folded up inside a dress, every point
  // outside it explained as clothing, would pass too (measured: 94-100 % in
  // fitted frames of a dress, a skirt and naked subjects, 43-78 % in the
  // frames where a body had sunk into a dress). Whole-surface observations
  // (meshes) use the fit error: FitRms <= max_fit_rms.
  double max_in_front_fraction = 0.15;
  double min_explained_fraction = 0.08;
  double min_near_fraction = 0.1;
  double min_row_coverage = 0.85;
  int min_visible_vertices = 60;
  double max_fit_rms = 0.03;
  // FitRms: the fit_error_fraction closest observed points.
  double fit_error_fraction = 0.9;
  int num_threads = 0;  // 0: NumThreads().
  bool verbose = true;  // Progress and per-frame errors on LOG(INFO).
};

struct FramePose {
  PoseVector pose = PoseVector::Zero();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
};

// How well a pose explains a frame.
struct FrameAssessment {
  double fit_rms = 0;           // FitRms, metres.
  double near_fraction = 0;     // Observed points near the body (FitRms).
  double outside_fraction = 0;  // Points beyond clothing_margin outside.
  // The fraction of the mask's rows (those with at least 3 person pixels)
  // that the posed body's projection reaches: clothing widens a silhouette
  // and lengthens it a little, but the body spans it from head to foot, so a
  // body that has folded up or sunk inside a garment leaves rows uncovered.
  // 1 without a mask.
  double row_coverage = 1;
  BodyEvidence evidence;
  // Per joint: its body part is seen (not hidden, inside the image) — a
  // joint whose subtree shows less than occluded_visible_fraction is not.
  std::array<bool, kNumJoints> observed{};
  bool valid = false;
  // Lower is better; compares candidate poses of one frame: the capped RMS
  // over all points (FitRms) plus 0.05 m x the fraction of the visible body
  // in front of the observation and 0.02 m x the fraction not explained
  // (not the row coverage: as a cost it tilted the close camera's start,
  // BENCHMARKS.md, issue 10, stop 14).
  double score = std::numeric_limits<double>::infinity();
};

struct BodyFitResult {
  PoseSequence poses;  // betas: kFitBetas values (or the model's count).
  std::vector<bool> valid;
  std::vector<double> fit_rms;  // Metres, observed points to the body.
  std::vector<BodyEvidence> evidence;
  std::vector<double> near_fraction;     // FrameAssessment::near_fraction.
  std::vector<double> outside_fraction;  // FrameAssessment::outside_fraction.
  // Per frame and joint (see FrameAssessment::observed); all false for a
  // skipped frame.
  std::vector<std::array<bool, kNumJoints>> observed;
  int num_skipped = 0;    // Unusable frames (FrameObservation::usable()).
  int num_recovered = 0;  // Frames a recovery or the backward pass improved.
  // Frames the joint pass left invalid that were refitted (RepairFrames).
  int num_repaired = 0;
  // Recoveries that turned the body by more than 90 degrees, weighed over
  // the next frames against the best fit keeping the orientation
  // (BodyFitOptions::recovery_front_back_frames), in frame order.
  struct TurnDecision {
    int frame = -1;
    bool turned = false;      // The turn was kept.
    double turned_score = 0;  // Mean FrameAssessment::score over the window.
    double kept_score = 0;
  };
  std::vector<TurnDecision> turn_decisions;
  // From the start of the fit to the end of the first frame's (the start
  // search, the front/back hypotheses, its track), and to the end.
  double first_frame_seconds = 0;
  double total_seconds = 0;
  // The first usable frame's start hypotheses the fit compared (the given
  // start, or the automatic start's best and a runner-up facing the other
  // way that scored nearly as well).
  std::vector<FramePose> first_starts;
};

class BodyFitter {
 public:
  // Keeps references to `body`, which must outlive the fitter.
  BodyFitter(const BodyModel& body,
             const CameraIntrinsics& camera,
             const Eigen::Isometry3d& cam_from_world,
             const BodyFitOptions& options);

  // Fits every frame. `first_pose` (may be null): the user's start for frame
  // 0; `initial_betas` (may be empty): the starting shape.
  BodyFitResult Fit(const std::vector<FrameObservation>& frames,
                    const FramePose* first_pose,
                    const Eigen::VectorXd& initial_betas) const;
  // The same from the first usable frame's start hypotheses: empty, the
  // automatic start's; one pose, that start; two, starts facing opposite ways
  // that the first frames decide between (BodyFitResult::first_starts of
  // another fit of the same frames, which saves its start search).
  BodyFitResult Fit(const std::vector<FrameObservation>& frames,
                    const std::vector<FramePose>& first_starts,
                    const Eigen::VectorXd& initial_betas) const;

  // Refits every frame from `starts` (e.g. the poses of a fit with another
  // body, such as the original model before the personal body): parallel
  // per-frame fits against the neighbours, then the joint pass, as at the
  // end of Fit. `starts.betas` is the starting shape. The per-frame fits run
  // `outer_iterations` outer iterations; -1: max(1, options' outer_iterations).
  // Refine(frames, Fit(...).poses, refine_outer_iterations) with
  // refine_in_parallel and joint_pass off for the Fit finishes that fit as Fit
  // does with them on.
  BodyFitResult Refine(const std::vector<FrameObservation>& frames,
                       const PoseSequence& starts,
                       int outer_iterations = -1) const;

  // Building blocks (also used by the tests).
  // Automatic start: the best of the yaw candidates after a short fit.
  // `body_pose` supplies joints 1..23 (NaturalPose() for a cold start).
  FramePose AutomaticStart(const FrameObservation& frame,
                           const PoseVector& body_pose,
                           const BetasVector& betas) const;
  // All candidates of the automatic start after their short fits, best
  // first by score (with the facing bias): `body_pose` at num_yaw_candidates
  // rotations about the vertical, each at its StartPlacements; with_library,
  // also every other PoseLibrary() pose at the best of those yaws and the
  // best facing the other way, at its own placements. In parallel.
  std::vector<std::pair<FramePose, double>> AutomaticStartCandidates(
      const FrameObservation& frame,
      const PoseVector& body_pose,
      const BetasVector& betas,
      bool with_library = false) const;
  // Root translations that place `oriented` (its pose; the translation is
  // ignored) in the frame: its pelvis at the cloud's centroid, pushed back
  // along the view ray; and, when the cloud is shorter than 0.8 of the posed
  // body (legs out of view, or a standing pose for a crouch), its top at the
  // cloud's top, otherwise its lowest point on the cloud's lowest (feet on
  // the floor: a squat), when that differs by more than 3 cm.
  std::vector<Eigen::Vector3d> StartPlacements(const FrameObservation& frame,
                                               const FramePose& oriented,
                                               const BetasVector& betas) const;
  // 1 + facing_bias (1 - cos(angle)) / 2 for the angle between the body's
  // forward direction and the direction to the camera, about the vertical.
  double FacingBias(const FramePose& pose) const;
  // The fit error, the evidence, the observed joints, validity and score.
  FrameAssessment Assess(const FrameObservation& frame,
                         const FramePose& pose,
                         const BetasVector& betas) const;
  // Fits one frame in place; `neighbors` (may be empty) are held fixed and
  // pull through temporal smoothness; joints the camera cannot see are held
  // towards the start `pose` (no neighbours) or the neighbours' mean
  // (BodyFitOptions::occluded_hold_weight). Outer iterations from
  // `first_margin_iteration` on apply the clothing margin. Returns the final
  // Ceres cost.
  double FitFrame(const FrameObservation& frame,
                  const std::vector<const FramePose*>& neighbors,
                  int outer_iterations,
                  int inner_iterations,
                  int first_margin_iteration,
                  bool fit_shape,
                  int num_threads,
                  FramePose* pose,
                  BetasVector* betas) const;
  // The joint pass's safeguard: every frame usable[u] (FrameObservation::
  // usable) that was valid before (was_valid[f]) and is invalid in `assessed`
  // (the joint pass left it invalid: the shared shape moved under it, or its
  // neighbours pulled it away) is fitted again from before[f] at `betas`
  // against its valid neighbours in `poses` (held), and keeps the refit when
  // it is valid or scores better. Returns the number of frames whose pose was
  // replaced.
  int RepairFrames(const std::vector<FrameObservation>& frames,
                   const std::vector<int>& usable,
                   const std::vector<FramePose>& before,
                   const std::vector<bool>& was_valid,
                   const BetasVector& betas,
                   int outer_iterations,
                   std::vector<FramePose>* poses,
                   std::vector<FrameAssessment>* assessed) const;
  // All frames and the shape together; frames with use[f] false are skipped.
  void FitJointly(const std::vector<FrameObservation>& frames,
                  const std::vector<bool>& use,
                  std::vector<FramePose>* poses,
                  BetasVector* betas) const;
  // The fit error (metres): RMS distance of the frame's points to the posed
  // body over the fit_error_fraction closest points (flying pixels), with
  // distances outside the body capped at clothing_margin when clothing_aware
  // (loose clothing).
  // `near_fraction` (may be null): the fraction of the points within
  // clothing_margin of the surface; `capped_rms` (may be null): the RMS over
  // all points of the distance capped at clothing_margin outside the body and
  // 10 cm inside (FrameAssessment::score's data part); `outside_fraction`:
  // the fraction of the points more than clothing_margin outside the body.
  double FitRms(const FrameObservation& frame,
                const FramePose& pose,
                const BetasVector& betas,
                double* near_fraction = nullptr,
                double* capped_rms = nullptr,
                double* outside_fraction = nullptr) const;
  // The occluded-joint hold weights FitFrame gives `frame`'s joints at
  // `pose` and `betas` (per joint; BodyFitOptions::occluded_hold_weight),
  // decided by the same visibility render as the fit (for tests and
  // diagnostics; builds and discards one frame's data terms).
  std::array<double, kNumJoints> OccludedHoldWeights(
      const FrameObservation& frame,
      const FramePose& pose,
      const BetasVector& betas) const;

  const BodyFitModel& fit_model() const { return fit_model_; }

 private:
  struct ProblemParts;
  // Adds the data terms of `frame` at its current parameters to `parts`:
  // the first `max_points` observed points (a random subset) and up to
  // `max_visible` visible vertices. `clothing_aware`: observations more than
  // clothing_margin outside the body are skipped and those outside get the
  // outside weight and robust scale; otherwise all are treated alike.
  // `hold_weights` (may be null): per joint, the occluded-joint hold weight
  // from the visible vertices (BodyFitOptions::occluded_hold_weight).
  void AddDataTerms(const FrameObservation& frame,
                    int max_points,
                    int max_visible,
                    bool near_solution,
                    FramePose* pose,
                    BetasVector* betas,
                    ProblemParts* parts,
                    std::array<double, kNumJoints>* hold_weights) const;
  // Per joint, the fraction of its subtree's vertices among `seen_vertices`.
  std::array<double, kNumJoints> SeenFractions(
      const std::vector<int>& seen_vertices) const;
  std::array<double, kNumJoints> HoldWeights(
      const std::vector<int>& seen_vertices) const;
  // The pose prior; with `hold_weights` of the frame, the upright pull of
  // unseen legs (unseen_legs_upright_weight).
  void AddPrior(const std::array<double, kNumJoints>& hold_weights,
                FramePose* pose,
                ProblemParts* parts) const;
  // Frame usable[u] fitted from `start` at `betas` (held) against the valid
  // ones of its neighbours usable[u - 1] and usable[u + 1] in `around` (held):
  // the pose and its assessment.
  void RefitAgainstNeighbors(
      const std::vector<FrameObservation>& frames,
      const std::vector<int>& usable,
      int u,
      const FramePose& start,
      const std::vector<FramePose>& around,
      const std::vector<FrameAssessment>& around_assessed,
      const BetasVector& betas,
      int outer_iterations,
      FramePose* pose,
      FrameAssessment* assessment) const;
  // The end of a fit: refinement against the neighbours, the joint pass (and
  // RepairFrames), the final assessment and the result.
  void FinishFit(const std::vector<FrameObservation>& frames,
                 const std::vector<int>& usable,
                 int refine_outer_iterations,
                 std::chrono::steady_clock::time_point start,
                 std::vector<FramePose>* poses,
                 std::vector<FrameAssessment>* assessed,
                 BetasVector* betas,
                 BodyFitResult* result) const;
  // Fits frame f from `start` (tracking schedule); with its assessment.
  std::pair<FramePose, FrameAssessment> Track(const FrameObservation& frame,
                                              const FramePose& start,
                                              bool fit_shape,
                                              BetasVector* betas) const;
  // Short fits from the natural pose and the pose library at `tracked`'s
  // placement (and, with_automatic_start, from the automatic start); the
  // best fitted fully. Replaces `current` when it scores better (by a factor
  // 1 + facing_bias when it turns the body by more than 90 degrees). When
  // the replacement turns the body and `kept` is not null, `kept` gets the
  // best fit that keeps the tracked orientation (the best such candidate,
  // fully fitted, or the tracked `current`), for a decision over the next
  // frames.
  bool Recover(const FrameObservation& frame,
               const FramePose& tracked,
               const BetasVector& betas,
               bool with_automatic_start,
               std::pair<FramePose, FrameAssessment>* current,
               std::optional<std::pair<FramePose, FrameAssessment>>* kept =
                   nullptr) const;
  // Short fits (search_outer/inner_iterations) of every start in parallel,
  // each with its own copy of `betas` (fitted when fit_shape); with their
  // scores (FrameAssessment::score at the fitted shape).
  std::vector<std::pair<FramePose, double>> ShortFits(
      const FrameObservation& frame,
      const std::vector<FramePose>& starts,
      const std::vector<std::string>& labels,
      const BetasVector& betas,
      int first_margin_iteration,
      bool fit_shape) const;
  // FrameAssessment::row_coverage of the posed body `mesh`.
  double RowCoverage(const FrameObservation& frame,
                     const TriangleMesh& mesh) const;
  // FindMeshEvidence with the fitter's camera and options.
  MeshEvidence Evidence(const TriangleMesh& mesh,
                        const FrameObservation& frame) const;
  int Threads(int requested) const;
  // The world's up direction: the camera's -y.
  Eigen::Vector3d WorldUp() const;
  // The distance field of a posed body `mesh` (the body's faces), refitted
  // from the rest body's tree: a fit builds one per iteration.
  MeshDistanceField PosedDistanceField(const TriangleMesh& mesh) const;

  const BodyModel& body_;
  BodyFitModel fit_model_;
  CameraIntrinsics camera_;
  Eigen::Isometry3d cam_from_world_;
  BodyFitOptions options_;
  std::array<Body25Source, kNumBody25Keypoints> keypoint_sources_;
  std::array<std::unique_ptr<BodyPoint>, kNumBody25Keypoints> keypoint_points_;
  // Per vertex, the joint with the largest skinning weight; per joint, the
  // number of vertices in its subtree.
  std::vector<int> dominant_joint_;
  std::array<int, kNumJoints> subtree_vertices_{};
  // Per vertex, the joints whose pose moves it (BodyPoint::Chain).
  std::vector<uint32_t> vertex_chains_;
  // The template body's distance field, whose tree PosedDistanceField reuses.
  MeshDistanceField rest_distance_;
};

}  // namespace pina

#endif  // PINA_CERES_INIT_BODY_FITTER_H_
