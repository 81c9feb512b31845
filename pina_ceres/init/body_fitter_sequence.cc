// BodyFitter's passes over a sequence: tracking forward from the first
// frame's start (with the front/back hypotheses and recoveries), the backward
// pass, the refinement against the neighbours, the joint pass and the result.
#include <glog/logging.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "pina_ceres/init/body_fitter.h"
#include "pina_ceres/util/math.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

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

BodyFitResult BodyFitter::Fit(const std::vector<FrameObservation>& frames,
                              const FramePose* first_pose,
                              const Eigen::VectorXd& initial_betas) const {
  std::vector<FramePose> first_starts;
  if (first_pose != nullptr) first_starts.push_back(*first_pose);
  return Fit(frames, first_starts, initial_betas);
}

BodyFitResult BodyFitter::Fit(const std::vector<FrameObservation>& frames,
                              const std::vector<FramePose>& given_starts,
                              const Eigen::VectorXd& initial_betas) const {
  CHECK(!frames.empty());
  CHECK_LE(given_starts.size(), 2u);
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
              << "%, rows covered "
              << static_cast<int>(std::round(100 * assessed[f].row_coverage))
              << "%" << (assessed[f].valid ? "" : " (invalid)") << ", "
              << seconds << " s";
  };

  // First usable frame: the user's start, or the automatic start; a
  // runner-up facing the other way that scores nearly as well is tracked
  // over the first frames too and the better hypothesis kept.
  const int f0 = usable[0];
  std::vector<FramePose> first_starts = given_starts;
  if (first_starts.empty()) {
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
  result.first_starts = first_starts;
  // A tracking hypothesis: the poses and assessments of the frames tracked so
  // far (indexed by frame), the last valid usable index and the sums the
  // poor-track test and the front/back decisions use.
  struct Hypothesis {
    std::vector<FramePose> poses;
    std::vector<FrameAssessment> assessed;
    BetasVector betas;
    int last_good = -1;
    double rms_sum = 0;
    double score_sum = 0;
  };
  struct Tracked {
    std::pair<FramePose, FrameAssessment> fit;
    bool recovered = false;
    // Set when a recovery turned the body by more than 90 degrees (and the
    // caller weighs turns): the best fit that keeps the tracked orientation.
    std::optional<std::pair<FramePose, FrameAssessment>> kept;
  };
  // Tracks usable frame u of hypothesis `h` (frames before u tracked) from
  // `first` (u = 0), the previous valid frame or the extrapolation of the
  // last two; recovers a poor track when `recover`, with the alternative to a
  // turning recovery when `weigh_turns`. Does not change `h` but its betas.
  const auto track_frame = [&](const FramePose& first,
                               int u,
                               bool recover,
                               bool weigh_turns,
                               Hypothesis* h) {
    const int f = usable[u];
    FramePose predicted = first;
    const FramePose* previous = nullptr;  // Set when `predicted` differs.
    if (u > 0) {
      const int from = usable[h->last_good >= 0 ? h->last_good : u - 1];
      predicted = h->poses[from];
      if (h->last_good == u - 1 && u >= 2 && h->assessed[usable[u - 2]].valid) {
        previous = &h->poses[from];
        predicted = Extrapolate(h->poses[usable[u - 1]],
                                h->poses[usable[u - 2]],
                                h->assessed[usable[u - 1]].observed);
      }
    }
    Tracked tracked;
    tracked.fit = Track(frames[f], predicted, false, &h->betas);
    if (u == 0 && options_.fit_shape) {
      tracked.fit = Track(frames[f], tracked.fit.first, true, &h->betas);
    }
    const double reinit_rms =
        u == 0 ? std::numeric_limits<double>::infinity()
               : std::max(options_.reinit_min_rms,
                          options_.reinit_factor * h->rms_sum / u);
    const auto poor = [&] {
      return u > 0 && (!tracked.fit.second.valid ||
                       tracked.fit.second.fit_rms > reinit_rms);
    };
    if (poor() && previous != nullptr) {
      // At a turning point of the motion (the bottom of a squat) the
      // extrapolation overshoots twice the step: the previous pose itself.
      BetasVector scratch = h->betas;
      const std::pair<FramePose, FrameAssessment> again =
          Track(frames[f], *previous, false, &scratch);
      if (again.second.score < tracked.fit.second.score) tracked.fit = again;
    }
    if (recover && poor()) {
      if (options_.verbose) {
        LOG(INFO) << frames[f].name << ": tracking poor (fit rms "
                  << 1e3 * tracked.fit.second.fit_rms << " mm, limit "
                  << 1e3 * reinit_rms << " mm"
                  << (tracked.fit.second.valid ? "" : ", invalid")
                  << "), recovering";
      }
      const FramePose lost = tracked.fit.first;
      tracked.recovered = Recover(frames[f],
                                  lost,
                                  h->betas,
                                  true,
                                  &tracked.fit,
                                  weigh_turns ? &tracked.kept : nullptr);
    }
    return tracked;
  };
  const auto commit = [&](int u,
                          const std::pair<FramePose, FrameAssessment>& fit,
                          Hypothesis* h) {
    const int f = usable[u];
    h->poses[f] = fit.first;
    h->assessed[f] = fit.second;
    h->rms_sum += fit.second.fit_rms;
    h->score_sum += fit.second.score;
    if (fit.second.valid) h->last_good = u;
  };
  // Tracks usable frames [0, end) forward from `first` into poses and
  // assessed; returns the summed score.
  bool final_pass = false;  // The last forward pass times its first frame.
  const auto forward = [&](const FramePose& first,
                           int end,
                           BetasVector* track_betas) {
    Hypothesis h{poses, assessed, *track_betas};
    for (int u = 0; u < end; ++u) {
      const auto frame_start = std::chrono::steady_clock::now();
      const int window_end =
          std::min(end, u + options_.recovery_front_back_frames);
      const Tracked tracked =
          track_frame(first, u, true, window_end > u + 1, &h);
      if (tracked.recovered) ++result.num_recovered;
      bool turn = true;
      if (tracked.kept.has_value()) {
        // The recovery turned the body: track both orientations over the
        // next frames, without recoveries (which would let either escape
        // to the other), and keep the one that fits them better: a side
        // view cannot tell front from back, and a body does not turn half
        // a circle in one frame. Only the recovered frame keeps the
        // decision; the next frames are tracked from it as usual.
        Hypothesis turned = h, kept = h;
        commit(u, tracked.fit, &turned);
        commit(u, *tracked.kept, &kept);
        for (int v = u + 1; v < window_end; ++v) {
          for (Hypothesis* other : {&turned, &kept}) {
            commit(v, track_frame(first, v, false, false, other).fit, other);
          }
        }
        const double turned_score =
            (turned.score_sum - h.score_sum) / (window_end - u);
        const double kept_score =
            (kept.score_sum - h.score_sum) / (window_end - u);
        turn = turned_score < kept_score;
        if (options_.verbose) {
          LOG(INFO) << frames[usable[u]].name
                    << ": the recovery turns the body; frames " << u + 1 << "-"
                    << window_end << " score " << 1e3 * turned_score
                    << " mm turned, " << 1e3 * kept_score
                    << " mm keeping the orientation"
                    << (turn ? " (turned)" : " (orientation kept)");
        }
        if (final_pass) {
          result.turn_decisions.push_back(
              {usable[u], turn, turned_score, kept_score});
        }
      }
      commit(u, turn ? tracked.fit : *tracked.kept, &h);
      poses[usable[u]] = h.poses[usable[u]];
      assessed[usable[u]] = h.assessed[usable[u]];
      progress(u, "tracking", Seconds(frame_start));
      if (final_pass && u == 0) result.first_frame_seconds = Seconds(start);
    }
    *track_betas = h.betas;
    return h.score_sum;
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
  final_pass = true;
  forward(first_starts[0], num_usable, &betas);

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
                                 const PoseSequence& starts,
                                 int outer_iterations) const {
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
            outer_iterations >= 0 ? outer_iterations
                                  : std::max(1, options_.outer_iterations),
            start,
            &poses,
            &assessed,
            &betas,
            &result);
  return result;
}

void BodyFitter::RefitAgainstNeighbors(
    const std::vector<FrameObservation>& frames,
    const std::vector<int>& usable,
    int u,
    const FramePose& start,
    const std::vector<FramePose>& around,
    const std::vector<FrameAssessment>& around_assessed,
    const BetasVector& betas,
    int outer_iterations,
    FramePose* pose,
    FrameAssessment* assessment) const {
  const int num_usable = static_cast<int>(usable.size());
  std::vector<const FramePose*> neighbors;
  if (u > 0 && around_assessed[usable[u - 1]].valid) {
    neighbors.push_back(&around[usable[u - 1]]);
  }
  if (u + 1 < num_usable && around_assessed[usable[u + 1]].valid) {
    neighbors.push_back(&around[usable[u + 1]]);
  }
  *pose = start;
  BetasVector frame_betas = betas;
  FitFrame(frames[usable[u]],
           neighbors,
           outer_iterations,
           options_.inner_iterations,
           0,
           false,
           1,
           pose,
           &frame_betas);
  *assessment = Assess(frames[usable[u]], *pose, betas);
}

int BodyFitter::RepairFrames(const std::vector<FrameObservation>& frames,
                             const std::vector<int>& usable,
                             const std::vector<FramePose>& before,
                             const std::vector<bool>& was_valid,
                             const BetasVector& betas,
                             int outer_iterations,
                             std::vector<FramePose>* poses,
                             std::vector<FrameAssessment>* assessed) const {
  CHECK_EQ(frames.size(), before.size());
  CHECK_EQ(frames.size(), was_valid.size());
  CHECK_EQ(frames.size(), poses->size());
  CHECK_EQ(frames.size(), assessed->size());
  std::vector<int> broken;
  for (int u = 0; u < static_cast<int>(usable.size()); ++u) {
    const int f = usable[u];
    if (was_valid[f] && !(*assessed)[f].valid) broken.push_back(u);
  }
  if (broken.empty()) return 0;
  // Neighbours as the joint pass left them; the repaired frames are
  // independent of each other.
  const std::vector<FramePose> after = *poses;
  const std::vector<FrameAssessment> after_assessed = *assessed;
  std::vector<char> replaced(broken.size(), 0);
  ParallelFor(0, static_cast<int64_t>(broken.size()), [&](int64_t i) {
    const int f = usable[broken[i]];
    FramePose pose;
    FrameAssessment repaired;
    RefitAgainstNeighbors(frames,
                          usable,
                          broken[i],
                          before[f],
                          after,
                          after_assessed,
                          betas,
                          outer_iterations,
                          &pose,
                          &repaired);
    if (options_.verbose) {
      LOG(INFO) << frames[f].name << ": invalid after the joint pass (score "
                << 1e3 * after_assessed[f].score
                << " mm), refitted from before it: " << 1e3 * repaired.score
                << " mm" << (repaired.valid ? "" : " (still invalid)");
    }
    // Validity first: the repair exists to make the frame valid again, and a
    // valid pose at a higher score beats an invalid one.
    if (repaired.valid || repaired.score < after_assessed[f].score) {
      (*poses)[f] = pose;
      (*assessed)[f] = repaired;
      replaced[i] = 1;
    }
  });
  return static_cast<int>(std::count(replaced.begin(), replaced.end(), 1));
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
      FramePose pose;
      FrameAssessment refined;
      RefitAgainstNeighbors(frames,
                            usable,
                            u,
                            tracked[f],
                            tracked,
                            tracked_assessed,
                            betas,
                            refine_outer_iterations,
                            &pose,
                            &refined);
      if (refined.score < tracked_assessed[f].score + 1e-3) {
        poses[f] = pose;
        assessed[f] = refined;
      }
    });
  }

  // Joint pass: all valid frames and the shared shape.
  std::vector<bool> use(num_frames, false);
  for (int f : usable) use[f] = assessed[f].valid;
  std::vector<FramePose> before_joint_pass;
  if (options_.joint_pass) {
    before_joint_pass = poses;
    FitJointly(frames, use, &poses, &betas);
  }
  ParallelFor(0, num_usable, [&](int64_t u) {
    assessed[usable[u]] = Assess(frames[usable[u]], poses[usable[u]], betas);
  });
  if (options_.joint_pass) {
    result.num_repaired = RepairFrames(frames,
                                       usable,
                                       before_joint_pass,
                                       use,
                                       betas,
                                       std::max(1, refine_outer_iterations),
                                       &poses,
                                       &assessed);
  }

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
