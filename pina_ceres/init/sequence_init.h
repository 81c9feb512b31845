// Pose initialisation of a whole sequence on disk, shared by pina_init and
// pina_fit (which runs it when no initial poses are given): every frame loaded
// as a FrameObservation (frames without person points or keypoints tolerated),
// the initial-poses file, and which frames pina_fit's stage 2 fits.
#ifndef PINA_CERES_INIT_SEQUENCE_INIT_H_
#define PINA_CERES_INIT_SEQUENCE_INIT_H_

#include <Eigen/Geometry>
#include <array>
#include <string>
#include <vector>

#include "pina_ceres/data/prepared_frame.h"
#include "pina_ceres/data/sequence.h"
#include "pina_ceres/init/body_fitter.h"
#include "pina_ceres/init/frame_observation.h"

namespace pina {

// What LoadFrameObservations met: frames without person points (skipped: an
// unusable FrameObservation) and frames without keypoints, by cause.
struct FrameLoadSummary {
  int num_frames = 0;
  int num_empty_mask = 0;      // Skipped: the mask has no nonzero pixel.
  int num_no_valid_depth = 0;  // Skipped: no valid depth (inside the mask).
  // With a keypoints folder, usable frames fitted without keypoints: no file
  // for the frame, or a file that cannot be read or parsed.
  int num_keypoints_missing = 0;
  int num_keypoints_unreadable = 0;

  int num_skipped() const { return num_empty_mask + num_no_valid_depth; }
  int num_usable() const { return num_frames - num_skipped(); }
  // One line, e.g. "20 frames: 18 usable, 2 skipped (1 empty mask, 1 without
  // valid depth); 1 fitted without keypoints (1 keypoints file missing)".
  std::string ToString() const;
};

// Every selected frame's depth (and mask) back-projected, at most
// `max_points` points each, in the world frame; with `keypoints_dir` not
// empty, each frame's OpenPose file <depth stem>_keypoints.json too (the
// person overlapping the frame's mask, see ReadOpenPoseKeypoints). Frames load
// in parallel. A real recording's bad frames do not stop the fit:
//   * a frame without person points (an all-zero mask, no valid depth inside
//     it) becomes an UnusableFrameObservation (the fitter skips it);
//   * a missing or unreadable keypoints file leaves that frame without
//     keypoints (has_keypoints = false);
// each with a LOG(WARNING) naming the file and why, in frame order, after
// every frame has loaded. `summary` (may be null) receives the counts.
// `thin_part_width`: the silhouette width below which long parts are limbs
// (MakeFrameObservation).
// InputError for a missing keypoints folder, unreadable images, wrong image
// sizes or pixel types (naming the file), and when no frame has person points
// ("no frame of DIR has person points: ..."; then nothing is logged).
std::vector<FrameObservation> LoadFrameObservations(
    const Sequence& sequence,
    const Eigen::Isometry3d& cam_from_world,
    int max_points,
    const std::string& keypoints_dir,
    FrameLoadSummary* summary = nullptr,
    double thin_part_width = kThinPartWidth);

// The frames stage 2 of pina_fit fits: those with a valid initial pose whose
// prepared frame has points.
struct FitFrameSelection {
  std::vector<int> frames;     // Indices into sequence.frames, ascending.
  std::vector<bool> fitted;    // Per selected frame: in `frames`.
  int num_without_points = 0;  // Left out: no person points.
  int num_invalid_pose = 0;    // Left out: has points, initial pose invalid.
  // One line, e.g. "18 of 20 frames fitted; left out: 1 without person
  // points, 1 with an invalid initial pose".
  std::string ToString() const;
};

// InputError "no frame of DIR has person points: ..." (naming the first
// frame's reason) unless some frame of `prepared` (one per selected frame,
// EmptyFramePolicy::kKeep) has points: lets pina_fit fail before any output.
void RequirePersonPoints(const Sequence& sequence,
                         const std::vector<PreparedFrame>& prepared);

// `valid_pose` and `prepared` have one entry per selected frame (prepared
// with EmptyFramePolicy::kKeep). LOG(WARNING) naming each frame left out and
// why. InputError naming the depth folder when no frame is left.
FitFrameSelection SelectFramesToFit(const Sequence& sequence,
                                    const std::vector<bool>& valid_pose,
                                    const std::vector<PreparedFrame>& prepared);

// A poses file: poses (N, 72), trans (N, 3), betas (B,) as read by
// ReadPoseSequence, plus valid (N,) uint8 and `error_name` (N,) metres (how
// well each frame is explained). Atomic.
void WritePosesWithValidity(const std::string& path,
                            const PoseSequence& poses,
                            const std::vector<bool>& valid,
                            const std::string& error_name,
                            const std::vector<double>& errors);
// The initial-poses file of a body fit (error: fit_rms), with
// personal_body (1,) uint8 = 1 when the poses belong to the personal body
// body.npz beside the file, and observed
// (N, 24) uint8: 1 where the frame showed the joint's body part
// (BodyFitResult::observed); a joint the camera never saw keeps its prior
// pose.
void WriteInitPoses(const std::string& path,
                    const BodyFitResult& result,
                    bool personal_body = false);

// Whether the subject wears clothing the body cannot explain: the body
// fitted (clothing_aware off) to the first `num_frames` usable frames from
// `first_starts` (empty: the automatic start) and `initial_betas`, and the
// mean fraction of their points more than clothing_margin outside it above
// `outside_fraction` (a naked or tight-clothed subject: a few percent; a
// skirt or dress: tens of percent). Logs the decision.
struct ClothingDetection {
  bool loose = false;
  double outside_fraction = 0;  // The mean over the frames.
  // Not loose: the plain fit's start hypotheses for the first usable frame
  // (BodyFitResult::first_starts), which the sequence's fit (plain too)
  // reuses instead of searching again. Loose: the given `first_starts`, since
  // a clothing-aware fit scores the start's candidates differently (it caps
  // the distances of points outside the body) and searches again.
  std::vector<FramePose> first_starts;
};
ClothingDetection DetectLooseClothing(
    const BodyModel& body,
    const BodyFitOptions& options,
    const std::vector<FrameObservation>& frames,
    const CameraIntrinsics& camera,
    const Eigen::Isometry3d& cam_from_world,
    const std::vector<FramePose>& first_starts,
    const Eigen::VectorXd& initial_betas,
    int num_frames = 3,
    double outside_fraction = 0.08);

// The body fit of a sequence (BodyFitter::Fit) and, with
// `personal_body_path` not empty, the personal body (init/personal_shape.h)
// fitted to its valid frames, written there (WriteBodyModel) and every frame
// refitted with it at betas 0 (BodyFitter::Refine): the poses of the result
// then belong to that body (betas 0). `*fitted_body` (may be null) receives
// the body the poses belong to. With BodyFitOptions::personal_first_frames,
// the sequence is fitted in two passes: the first frames give a first
// personal body, on which the whole sequence is then fitted as above (its
// personal body built on the first, unless pass_two_personal_shape is off).
// `user_start`: `first_starts` (with `initial_betas`) are the user's, and pass
// two starts from them too; otherwise they are an automatic start (or empty)
// and pass two starts as BodyFitOptions::pass_two_start says. With kBoth the
// two tracked sequences are compared by their valid frames (more is better)
// and then by the mean fit error over them.
BodyFitResult FitSequence(const BodyModel& body,
                          const BodyFitOptions& options,
                          const std::vector<FrameObservation>& frames,
                          const CameraIntrinsics& camera,
                          const Eigen::Isometry3d& cam_from_world,
                          const std::vector<FramePose>& first_starts,
                          const Eigen::VectorXd& initial_betas,
                          bool user_start,
                          const std::string& personal_body_path,
                          BodyModel* fitted_body);

// The personal body that a pina_init poses file belongs to: body.npz beside
// it when the file says so (its 'personal_body' array), else empty.
std::string PersonalBodyOfPoses(const std::string& poses_path);

// One line on the joints the valid frames did not show: those never observed
// ("never seen: left_knee, ...") and those seen in fewer than half of the
// valid frames; empty when every joint was seen in most frames.
std::string DescribeUnobservedJoints(
    const std::vector<std::array<bool, kNumJoints>>& observed,
    const std::vector<bool>& valid);
// The `observed` array of the sequence's initial-poses file, per selected
// frame; empty when the file has none.
std::vector<std::array<bool, kNumJoints>> ReadInitPosesObserved(
    const Sequence& sequence);

// Per selected frame, the `valid` entry of the sequence's initial-poses file
// (all true when the file has no such array, e.g. poses not from pina_init, or
// when the sequence has no file). Like the poses, the array has one entry per
// selected frame or per depth image; InputError otherwise.
std::vector<bool> ReadInitPosesValidity(const Sequence& sequence);

}  // namespace pina

#endif  // PINA_CERES_INIT_SEQUENCE_INIT_H_
