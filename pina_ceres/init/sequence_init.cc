#include "pina_ceres/init/sequence_init.h"

#include <glog/logging.h>

#include <filesystem>

#include "pina_ceres/data/rgbd_frame.h"
#include "pina_ceres/init/personal_shape.h"
#include "pina_ceres/io/image_io.h"
#include "pina_ceres/io/npz.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "pina_ceres/util/math.h"
#include "pina_ceres/util/parallel.h"

namespace pina {

namespace {

// "1 empty mask" / "2 empty masks".
std::string Count(int count, const std::string& one, const std::string& many) {
  return StrCat(count, " ", count == 1 ? one : many);
}

// The non-empty parts, comma-separated.
std::string JoinParts(const std::vector<std::string>& parts) {
  std::string result;
  for (const std::string& part : parts) {
    if (part.empty()) continue;
    result += (result.empty() ? "" : ", ") + part;
  }
  return result;
}

// One frame's loading outcome, logged in frame order once all have loaded.
struct FrameLoadOutcome {
  EmptyFrameCause empty_cause = EmptyFrameCause::kNone;
  enum class Keypoints {
    kNotAsked,
    kRead,
    kMissing,
    kUnreadable
  } keypoints = Keypoints::kNotAsked;
  std::string keypoints_error;
};

}  // namespace

std::string FrameLoadSummary::ToString() const {
  std::string text = StrCat(Count(num_frames, "frame", "frames"), ": ");
  if (num_skipped() == 0) {
    text += "all usable";
  } else {
    text += StrCat(
        num_usable(),
        " usable, ",
        num_skipped(),
        " skipped (",
        JoinParts({num_empty_mask > 0
                       ? Count(num_empty_mask, "empty mask", "empty masks")
                       : "",
                   num_no_valid_depth > 0
                       ? StrCat(num_no_valid_depth, " without valid depth")
                       : ""}),
        ")");
  }
  const int without_keypoints =
      num_keypoints_missing + num_keypoints_unreadable;
  if (without_keypoints > 0) {
    text +=
        StrCat("; ",
               without_keypoints,
               " fitted without keypoints (",
               JoinParts({num_keypoints_missing > 0
                              ? StrCat(Count(num_keypoints_missing,
                                             "keypoints file",
                                             "keypoints files"),
                                       " missing")
                              : "",
                          num_keypoints_unreadable > 0
                              ? StrCat(num_keypoints_unreadable, " unreadable")
                              : ""}),
               ")");
  }
  return text;
}

std::vector<FrameObservation> LoadFrameObservations(
    const Sequence& sequence,
    const Eigen::Isometry3d& cam_from_world,
    int max_points,
    const std::string& keypoints_dir,
    FrameLoadSummary* summary,
    double thin_part_width) {
  if (!keypoints_dir.empty()) {
    RequireDirectory(keypoints_dir, "keypoints folder");
  }
  const int num_frames = static_cast<int>(sequence.frames.size());
  std::vector<FrameObservation> frames(num_frames);
  std::vector<FrameLoadOutcome> outcomes(num_frames);
  ParallelFor(0, num_frames, [&](int64_t f) {
    const SequenceFrame& frame = sequence.frames[f];
    FrameLoadOutcome& outcome = outcomes[f];
    Image<uint8_t> mask;
    const BackProjectedDepth depth = LoadRgbdPoints(frame.depth_path,
                                                    frame.mask_path,
                                                    sequence.camera,
                                                    sequence.options.depth,
                                                    &mask,
                                                    EmptyFramePolicy::kKeep);
    if (depth.points.empty()) {
      outcome.empty_cause = depth.empty_cause;
      frames[f] =
          UnusableFrameObservation(frame.depth_path, depth.empty_reason);
      return;
    }
    const Image<uint8_t>* frame_mask =
        frame.mask_path.empty() ? nullptr : &mask;
    frames[f] = MakeFrameObservation(frame.depth_path,
                                     depth.points,
                                     depth.pixels,
                                     frame_mask,
                                     sequence.camera,
                                     cam_from_world,
                                     max_points,
                                     1 + frame.index,
                                     thin_part_width);
    if (keypoints_dir.empty()) return;
    const std::string path =
        OpenPoseKeypointsPath(keypoints_dir, frame.depth_path);
    if (!std::filesystem::is_regular_file(path)) {
      outcome.keypoints = FrameLoadOutcome::Keypoints::kMissing;
      return;
    }
    try {
      frames[f].keypoints = ReadOpenPoseKeypoints(path, frame_mask);
      frames[f].has_keypoints = true;
      outcome.keypoints = FrameLoadOutcome::Keypoints::kRead;
    } catch (const InputError& error) {
      outcome.keypoints = FrameLoadOutcome::Keypoints::kUnreadable;
      outcome.keypoints_error = error.what();
    }
  });

  FrameLoadSummary counts;
  counts.num_frames = num_frames;
  for (const FrameLoadOutcome& outcome : outcomes) {
    counts.num_empty_mask += outcome.empty_cause == EmptyFrameCause::kEmptyMask;
    counts.num_no_valid_depth +=
        outcome.empty_cause == EmptyFrameCause::kNoValidDepth;
    counts.num_keypoints_missing +=
        outcome.keypoints == FrameLoadOutcome::Keypoints::kMissing;
    counts.num_keypoints_unreadable +=
        outcome.keypoints == FrameLoadOutcome::Keypoints::kUnreadable;
  }
  PINA_INPUT_CHECK(counts.num_usable() > 0,
                   "no frame of ",
                   sequence.options.depth_dir,
                   " has person points: ",
                   counts.ToString(),
                   "; first: ",
                   frames.front().skip_reason);
  for (int f = 0; f < num_frames; ++f) {
    const int index = sequence.frames[f].index;
    if (!frames[f].usable()) {
      LOG(WARNING) << frames[f].skip_reason << ": frame " << index
                   << " skipped (no pose fitted, marked invalid)";
    } else if (outcomes[f].keypoints == FrameLoadOutcome::Keypoints::kMissing) {
      LOG(WARNING) << OpenPoseKeypointsPath(keypoints_dir,
                                            sequence.frames[f].depth_path)
                   << ": no such keypoints file; frame " << index
                   << " is fitted without keypoints";
    } else if (outcomes[f].keypoints ==
               FrameLoadOutcome::Keypoints::kUnreadable) {
      LOG(WARNING) << outcomes[f].keypoints_error << "; frame " << index
                   << " is fitted without keypoints";
    }
  }
  if (counts.num_skipped() > 0 || counts.num_keypoints_missing > 0 ||
      counts.num_keypoints_unreadable > 0) {
    LOG(WARNING) << "loaded " << counts.ToString();
  }
  if (summary != nullptr) *summary = counts;
  return frames;
}

std::string FitFrameSelection::ToString() const {
  const int num_frames = static_cast<int>(fitted.size());
  std::string text = StrCat(
      frames.size(), " of ", Count(num_frames, "frame", "frames"), " fitted");
  if (num_without_points + num_invalid_pose > 0) {
    text += StrCat(
        "; left out: ",
        JoinParts(
            {num_without_points > 0
                 ? StrCat(num_without_points, " without person points")
                 : "",
             num_invalid_pose > 0
                 ? StrCat(num_invalid_pose, " with an invalid initial pose")
                 : ""}));
  }
  return text;
}

void RequirePersonPoints(const Sequence& sequence,
                         const std::vector<PreparedFrame>& prepared) {
  for (const PreparedFrame& frame : prepared) {
    if (frame.usable()) return;
  }
  PINA_INPUT_CHECK(
      false,
      "no frame of ",
      sequence.options.depth_dir,
      " has person points: all ",
      Count(static_cast<int>(prepared.size()), "frame", "frames"),
      " skipped; first: ",
      prepared.empty() ? "none selected" : prepared[0].skip_reason);
}

FitFrameSelection SelectFramesToFit(
    const Sequence& sequence,
    const std::vector<bool>& valid_pose,
    const std::vector<PreparedFrame>& prepared) {
  const int num_frames = static_cast<int>(sequence.frames.size());
  CHECK_EQ(static_cast<int>(valid_pose.size()), num_frames);
  CHECK_EQ(static_cast<int>(prepared.size()), num_frames);
  FitFrameSelection selection;
  selection.fitted.assign(num_frames, false);
  for (int f = 0; f < num_frames; ++f) {
    const SequenceFrame& frame = sequence.frames[f];
    if (!prepared[f].usable()) {
      ++selection.num_without_points;
      LOG(WARNING) << prepared[f].skip_reason << ": frame " << frame.index
                   << " left out";
    } else if (!valid_pose[f]) {
      ++selection.num_invalid_pose;
      LOG(WARNING) << "frame " << frame.index << " (" << frame.depth_path
                   << ") is marked invalid in the initial poses: left out";
    } else {
      selection.fitted[f] = true;
      selection.frames.push_back(f);
    }
  }
  PINA_INPUT_CHECK(!selection.frames.empty(),
                   "no frame of ",
                   sequence.options.depth_dir,
                   selection.num_invalid_pose > 0
                       ? " has both person points and a valid initial pose: "
                       : " has person points: ",
                   selection.ToString());
  return selection;
}

namespace {

NpzArchive PosesWithValidity(const PoseSequence& sequence,
                             const std::vector<bool>& valid,
                             const std::string& error_name,
                             const std::vector<double>& errors) {
  const int num_frames = sequence.num_frames();
  CHECK_EQ(static_cast<int>(sequence.translations.size()), num_frames);
  CHECK_EQ(static_cast<int>(valid.size()), num_frames);
  CHECK_EQ(static_cast<int>(errors.size()), num_frames);
  NpzArchive arrays;
  NpyArray& poses = arrays["poses"];
  poses.shape = {num_frames, kNumPoseParameters};
  NpyArray& trans = arrays["trans"];
  trans.shape = {num_frames, 3};
  NpyArray& valid_array = arrays["valid"];
  valid_array.shape = {num_frames};
  valid_array.dtype = "|u1";
  NpyArray& error_array = arrays[error_name];
  error_array.shape = {num_frames};
  for (int f = 0; f < num_frames; ++f) {
    for (int k = 0; k < kNumPoseParameters; ++k) {
      poses.values.push_back(sequence.poses[f][k]);
    }
    for (int k = 0; k < 3; ++k) {
      trans.values.push_back(sequence.translations[f][k]);
    }
    valid_array.values.push_back(valid[f] ? 1 : 0);
    error_array.values.push_back(errors[f]);
  }
  NpyArray& betas = arrays["betas"];
  betas.shape = {sequence.betas.size()};
  betas.values.assign(sequence.betas.data(),
                      sequence.betas.data() + sequence.betas.size());
  return arrays;
}

}  // namespace

void WritePosesWithValidity(const std::string& path,
                            const PoseSequence& sequence,
                            const std::vector<bool>& valid,
                            const std::string& error_name,
                            const std::vector<double>& errors) {
  WriteNpz(path, PosesWithValidity(sequence, valid, error_name, errors));
}

void WriteInitPoses(const std::string& path,
                    const BodyFitResult& result,
                    bool personal_body) {
  NpzArchive arrays =
      PosesWithValidity(result.poses, result.valid, "fit_rms", result.fit_rms);
  NpyArray& marker = arrays["personal_body"];
  marker.shape = {1};
  marker.dtype = "|u1";
  marker.values = {personal_body ? 1.0 : 0.0};
  const int num_frames = result.poses.num_frames();
  CHECK_EQ(static_cast<int>(result.observed.size()), num_frames);
  NpyArray& observed = arrays["observed"];
  observed.shape = {num_frames, kNumJoints};
  observed.dtype = "|u1";
  for (int f = 0; f < num_frames; ++f) {
    for (int j = 0; j < kNumJoints; ++j) {
      observed.values.push_back(result.observed[f][j] ? 1 : 0);
    }
  }
  WriteNpz(path, arrays);
}

ClothingDetection DetectLooseClothing(
    const BodyModel& body,
    const BodyFitOptions& options,
    const std::vector<FrameObservation>& frames,
    const CameraIntrinsics& camera,
    const Eigen::Isometry3d& cam_from_world,
    const std::vector<FramePose>& first_starts,
    const Eigen::VectorXd& initial_betas,
    int num_frames,
    double outside_fraction) {
  std::vector<FrameObservation> first;
  for (const FrameObservation& frame : frames) {
    if (static_cast<int>(first.size()) >= num_frames) break;
    if (frame.usable()) first.push_back(frame);
  }
  ClothingDetection detection;
  detection.loose = options.clothing_aware;
  detection.first_starts = first_starts;
  if (first.empty()) return detection;
  BodyFitOptions plain = options;
  plain.clothing_aware = false;
  plain.verbose = false;
  const BodyFitResult fit = BodyFitter(body, camera, cam_from_world, plain)
                                .Fit(first, first_starts, initial_betas);
  double sum = 0;
  for (double fraction : fit.outside_fraction) sum += fraction;
  detection.outside_fraction = sum / fit.outside_fraction.size();
  detection.loose = detection.outside_fraction > outside_fraction;
  if (!detection.loose) detection.first_starts = fit.first_starts;
  LOG(INFO) << "clothing: " << 100 * detection.outside_fraction
            << "% of the points of the first " << first.size()
            << " frames lie beyond " << 1e3 * options.clothing_margin
            << " mm outside the body ("
            << (detection.loose ? "loose clothing: clothing-aware fitting"
                                : "naked or tight: every point treated alike")
            << ", threshold " << 100 * outside_fraction << "%, "
            << fit.total_seconds << " s)";
  return detection;
}

namespace {

// The personal body fitted to `result`'s valid frames, written to
// `personal_body_path`, and every frame refitted with it; `result` itself
// when no frame is valid.
BodyFitResult Personalize(const BodyModel& body,
                          const BodyFitOptions& options,
                          const std::vector<FrameObservation>& frames,
                          const CameraIntrinsics& camera,
                          const Eigen::Isometry3d& cam_from_world,
                          const BodyFitResult& result,
                          const std::string& personal_body_path,
                          BodyModel* fitted_body) {
  int num_valid = 0;
  for (bool valid : result.valid) num_valid += valid;
  if (personal_body_path.empty() || num_valid == 0) {
    if (fitted_body != nullptr) *fitted_body = body;
    return result;
  }
  const int num_frames = result.poses.num_frames();
  std::vector<FramePose> poses(num_frames);
  for (int f = 0; f < num_frames; ++f) {
    poses[f].pose = result.poses.poses[f];
    poses[f].translation = result.poses.translations[f];
  }
  PersonalShapeOptions personal_options;
  personal_options.clothing_aware = options.clothing_aware;
  const PersonalShape shape = FitPersonalShape(body,
                                               result.poses.betas,
                                               frames,
                                               poses,
                                               result.valid,
                                               camera,
                                               cam_from_world,
                                               personal_options);
  const BodyModel personal = PersonalizedBody(body, result.poses.betas, shape);
  WriteBodyModel(personal_body_path, personal);
  LOG(INFO) << "personal body (bone scales and offsets beyond the betas, "
            << shape.frames_used.size() << " frames, " << shape.seconds
            << " s): fit rms " << 1e3 * shape.rms_before << " -> "
            << 1e3 * shape.rms_after << " mm; wrote " << personal_body_path;
  // Every frame again with the subject's own body (its shape fixed).
  BodyFitOptions refine_options = options;
  refine_options.fit_shape = false;
  const BodyFitter personal_fitter(
      personal, camera, cam_from_world, refine_options);
  PoseSequence starts = result.poses;
  starts.betas = Eigen::VectorXd::Zero(result.poses.betas.size());
  BodyFitResult refined = personal_fitter.Refine(frames, starts);
  refined.num_recovered = result.num_recovered;
  refined.num_repaired += result.num_repaired;  // Both joint passes.
  refined.first_frame_seconds = result.first_frame_seconds;
  refined.total_seconds += result.total_seconds + shape.seconds;
  int refined_valid = 0;
  for (bool valid : refined.valid) refined_valid += valid;
  LOG(INFO) << "refitted with the personal body: " << refined_valid << " of "
            << num_frames << " frames valid (" << num_valid
            << " with the model's body)";
  if (fitted_body != nullptr) *fitted_body = personal;
  return refined;
}

// One pass over `frames`: the body fit and, with `personal_body_path`, the
// personal body (the header's FitSequence without the two passes).
BodyFitResult FitOnePass(const BodyModel& body,
                         const BodyFitOptions& options,
                         const std::vector<FrameObservation>& frames,
                         const CameraIntrinsics& camera,
                         const Eigen::Isometry3d& cam_from_world,
                         const std::vector<FramePose>& first_starts,
                         const Eigen::VectorXd& initial_betas,
                         const std::string& personal_body_path,
                         BodyModel* fitted_body) {
  const BodyFitter fitter(body, camera, cam_from_world, options);
  return Personalize(body,
                     options,
                     frames,
                     camera,
                     cam_from_world,
                     fitter.Fit(frames, first_starts, initial_betas),
                     personal_body_path,
                     fitted_body);
}

// Whether two tracks of the same frames stay together over frames [0, end):
// in every frame both fitted validly, every joint's rotation within
// `max_degrees` of the other's and the translation within `max_metres`.
// Tracks that start together stay in one basin: each frame starts from the
// previous ones.
bool SameTrack(const BodyFitResult& a,
               const BodyFitResult& b,
               int end,
               double max_degrees,
               double max_metres) {
  for (int f = 0; f < end; ++f) {
    if (!a.valid[f] || !b.valid[f]) continue;
    if ((a.poses.translations[f] - b.poses.translations[f]).norm() >
        max_metres) {
      return false;
    }
    for (int j = 0; j < kNumJoints; ++j) {
      const Eigen::Matrix3d ra =
          AxisAngleToRotation(a.poses.poses[f].data() + 3 * j);
      const Eigen::Matrix3d rb =
          AxisAngleToRotation(b.poses.poses[f].data() + 3 * j);
      if (Eigen::AngleAxisd(ra.transpose() * rb).angle() >
          max_degrees * kDegree) {
        return false;
      }
    }
  }
  return true;
}

// Orders two fits of the same frames: more valid frames first, then the
// lower mean fit error over the valid frames.
bool FitsBetter(const BodyFitResult& a, const BodyFitResult& b) {
  const auto summary = [](const BodyFitResult& result) {
    int num_valid = 0;
    double rms_sum = 0;
    for (size_t f = 0; f < result.valid.size(); ++f) {
      if (!result.valid[f]) continue;
      ++num_valid;
      rms_sum += result.fit_rms[f];
    }
    return std::make_pair(-num_valid,
                          num_valid > 0 ? rms_sum / num_valid : 0.0);
  };
  return summary(a) < summary(b);
}

}  // namespace

BodyFitResult FitSequence(const BodyModel& body,
                          const BodyFitOptions& options,
                          const std::vector<FrameObservation>& frames,
                          const CameraIntrinsics& camera,
                          const Eigen::Isometry3d& cam_from_world,
                          const std::vector<FramePose>& first_starts,
                          const Eigen::VectorXd& initial_betas,
                          bool user_start,
                          const std::string& personal_body_path,
                          BodyModel* fitted_body) {
  int num_usable = 0, first_end = 0, first_usable = -1;
  for (const FrameObservation& frame : frames) {
    if (!frame.usable()) continue;
    const int f = static_cast<int>(&frame - frames.data());
    if (first_usable < 0) first_usable = f;
    if (++num_usable == options.personal_first_frames) first_end = f + 1;
  }
  // The whole sequence on the model's body.
  const auto one_pass = [&] {
    return FitOnePass(body,
                      options,
                      frames,
                      camera,
                      cam_from_world,
                      first_starts,
                      initial_betas,
                      personal_body_path,
                      fitted_body);
  };
  if (personal_body_path.empty() || options.personal_first_frames <= 0 ||
      num_usable <= options.personal_first_frames) {
    return one_pass();
  }
  // Pass one: the first frames and their personal body (written to
  // personal_body_path, which pass two overwrites when it fits its own).
  BodyFitOptions single_pass = options;
  single_pass.personal_first_frames = 0;
  const std::vector<FrameObservation> first(frames.begin(),
                                            frames.begin() + first_end);
  BodyModel first_body;
  const BodyFitResult first_fit = FitOnePass(body,
                                             single_pass,
                                             first,
                                             camera,
                                             cam_from_world,
                                             first_starts,
                                             initial_betas,
                                             personal_body_path,
                                             &first_body);
  int first_valid = 0;
  for (bool valid : first_fit.valid) first_valid += valid;
  // With a valid frame pass one always made (and wrote) a personal body.
  if (first_valid == 0) {
    LOG(WARNING) << "pass one (the first " << first_end
                 << " frames) gave no personal body; fitting the sequence "
                    "in one pass";
    return one_pass();
  }
  // Pass two's start: a user's start (given with its shape) stands; else
  // pass one's first frame (already fitted on the first body), the automatic
  // start searched again, or both (BodyFitOptions::pass_two_start). Pass one's
  // frame is only used when valid.
  std::vector<FramePose> pass_one_start;
  if (first_fit.valid[first_usable]) {
    FramePose& pose = pass_one_start.emplace_back();
    pose.pose = first_fit.poses.poses[first_usable];
    pose.translation = first_fit.poses.translations[first_usable];
  }
  PassTwoStart start_choice = options.pass_two_start;
  if (pass_one_start.empty()) start_choice = PassTwoStart::kSearch;
  std::vector<FramePose> second_starts;
  std::string start_source = "the automatic start searched again";
  if (user_start) {
    second_starts = first_starts;
    start_source = "the given start";
  } else if (start_choice == PassTwoStart::kPassOne) {
    second_starts = pass_one_start;
    start_source = "pass one's first frame";
  } else if (start_choice == PassTwoStart::kBoth) {
    // Both starts are tracked below; second_starts is not used.
    start_source =
        "pass one's first frame and from the automatic start searched again";
  }
  LOG(INFO) << "pass one: a personal body from the first " << first_end
            << " frames (" << first_valid << " valid, "
            << first_fit.total_seconds << " s); pass two fits every frame on "
            << "it from " << start_source;
  BodyFitOptions second_pass = single_pass;
  if (!options.pass_two_personal_shape) {
    // The first body is the body of the poses (betas 0).
    second_pass.fit_shape = false;
  }
  const BodyFitter fitter(first_body, camera, cam_from_world, second_pass);
  BodyFitResult tracked;
  if (user_start || start_choice != PassTwoStart::kBoth) {
    tracked = fitter.Fit(frames, second_starts, Eigen::VectorXd());
  } else {
    // Both tracked (without the refinement and the joint pass, which only
    // the kept one gets): pass one's start and the search.
    BodyFitOptions track_only = second_pass;
    track_only.refine_in_parallel = false;
    track_only.joint_pass = false;
    const BodyFitter tracker(first_body, camera, cam_from_world, track_only);
    const BodyFitResult from_pass_one =
        tracker.Fit(frames, pass_one_start, Eigen::VectorXd());
    // The search's track over pass one's frames first: when it agrees with
    // the track from pass one's start there, the two are one track and the
    // rest is not tracked twice.
    const BodyFitResult searched_first =
        tracker.Fit(first, std::vector<FramePose>(), Eigen::VectorXd());
    BodyFitResult searched = searched_first;
    bool search_better = false;
    if (SameTrack(searched_first,
                  from_pass_one,
                  first_end,
                  options.pass_two_agreement_degrees,
                  options.pass_two_agreement_metres)) {
      LOG(INFO) << "pass two: the search's track agrees with the one from "
                   "pass one's first frame over the first "
                << first_end << " frames; kept the first";
    } else {
      // The same track as from the search, without searching again.
      searched =
          tracker.Fit(frames, searched_first.first_starts, Eigen::VectorXd());
      searched.total_seconds += searched_first.total_seconds;
      search_better = FitsBetter(searched, from_pass_one);
      LOG(INFO) << "pass two: the sequence tracked from the search fits "
                << (search_better ? "better" : "no better")
                << " than from pass one's first frame; kept the "
                << (search_better ? "search's" : "first");
    }
    const BodyFitResult& kept = search_better ? searched : from_pass_one;
    tracked =
        fitter.Refine(frames, kept.poses, second_pass.refine_outer_iterations);
    tracked.num_recovered = kept.num_recovered;
    tracked.turn_decisions = kept.turn_decisions;
    tracked.first_starts = kept.first_starts;
    tracked.first_frame_seconds = from_pass_one.first_frame_seconds;
    tracked.total_seconds +=
        from_pass_one.total_seconds + searched.total_seconds;
  }
  BodyFitResult result = Personalize(
      first_body,
      second_pass,
      frames,
      camera,
      cam_from_world,
      tracked,
      options.pass_two_personal_shape ? personal_body_path : std::string(),
      fitted_body);
  result.total_seconds += first_fit.total_seconds;
  return result;
}

std::string PersonalBodyOfPoses(const std::string& poses_path) {
  if (poses_path.empty()) return "";
  const NpzArchive arrays = ReadNpz(poses_path);
  const auto marker = arrays.find("personal_body");
  if (marker == arrays.end() || marker->second.values.empty() ||
      marker->second.values[0] == 0) {
    return "";
  }
  const std::string path = JoinPath(
      std::filesystem::path(poses_path).parent_path().string(), "body.npz");
  PINA_INPUT_CHECK(std::filesystem::exists(path),
                   poses_path,
                   ": its poses belong to the personal body ",
                   path,
                   ", which does not exist (pass --body_model)");
  return path;
}

std::string DescribeUnobservedJoints(
    const std::vector<std::array<bool, kNumJoints>>& observed,
    const std::vector<bool>& valid) {
  CHECK_EQ(observed.size(), valid.size());
  std::array<int, kNumJoints> seen{};
  int num_valid = 0;
  for (size_t f = 0; f < observed.size(); ++f) {
    if (!valid[f]) continue;
    ++num_valid;
    for (int j = 0; j < kNumJoints; ++j) seen[j] += observed[f][j];
  }
  if (num_valid == 0) return "";
  std::string never, rarely;
  for (int j = 0; j < kNumJoints; ++j) {
    if (seen[j] == 0) {
      never += std::string(never.empty() ? "" : ", ") + kJointNames[j];
    } else if (2 * seen[j] < num_valid) {
      rarely += std::string(rarely.empty() ? "" : ", ") + kJointNames[j] +
                " (" + std::to_string(seen[j]) + ")";
    }
  }
  std::string text;
  if (!never.empty()) {
    text = "never seen in the " + std::to_string(num_valid) +
           " valid frames (kept at the prior pose): " + never;
  }
  if (!rarely.empty()) {
    text += std::string(text.empty() ? "" : "; ") +
            "seen in fewer than half of them (frames): " + rarely;
  }
  return text;
}

std::vector<std::array<bool, kNumJoints>> ReadInitPosesObserved(
    const Sequence& sequence) {
  std::vector<std::array<bool, kNumJoints>> result;
  const std::string& path = sequence.options.init_poses_path;
  if (path.empty()) return result;
  const NpzArchive arrays = ReadNpz(path);
  const auto observed = arrays.find("observed");
  if (observed == arrays.end()) return result;
  const int num_frames = static_cast<int>(sequence.frames.size());
  const int rows =
      static_cast<int>(observed->second.values.size()) / kNumJoints;
  PINA_INPUT_CHECK(
      static_cast<int>(observed->second.values.size()) == rows * kNumJoints &&
          (rows == num_frames || rows == sequence.num_depth_images),
      path,
      ": 'observed' has ",
      observed->second.values.size(),
      " values, expected (",
      num_frames,
      " or ",
      sequence.num_depth_images,
      ") x ",
      kNumJoints);
  result.resize(num_frames);
  for (int f = 0; f < num_frames; ++f) {
    const int row = rows == num_frames ? f : sequence.frames[f].index;
    for (int j = 0; j < kNumJoints; ++j) {
      result[f][j] = observed->second.values[row * kNumJoints + j] != 0;
    }
  }
  return result;
}

std::vector<bool> ReadInitPosesValidity(const Sequence& sequence) {
  const int num_frames = static_cast<int>(sequence.frames.size());
  std::vector<bool> result(num_frames, true);
  const std::string& path = sequence.options.init_poses_path;
  if (path.empty()) return result;
  const NpzArchive arrays = ReadNpz(path);
  const auto valid = arrays.find("valid");
  if (valid == arrays.end()) return result;
  const std::vector<double>& values = valid->second.values;
  const int count = static_cast<int>(values.size());
  PINA_INPUT_CHECK(count == num_frames || count == sequence.num_depth_images,
                   path,
                   ": 'valid' has ",
                   count,
                   " entries, expected one per selected frame (",
                   num_frames,
                   ") or per depth image (",
                   sequence.num_depth_images,
                   ")");
  for (int f = 0; f < num_frames; ++f) {
    const int row = count == num_frames ? f : sequence.frames[f].index;
    result[f] = values[row] != 0;
  }
  return result;
}

}  // namespace pina
