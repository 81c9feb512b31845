// BodyFitter's search for a start: the automatic start (yaws, placements and
// the pose library, short fits in parallel, the facing bias) and the recovery
// of a frame that tracking lost.
#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>
#include <utility>
#include <vector>

#include "pina_ceres/init/body_fitter.h"
#include "pina_ceres/init/pose_library.h"
#include "pina_ceres/util/math.h"
#include "pina_ceres/util/parallel.h"

namespace pina {

double BodyFitter::FacingBias(const FramePose& pose) const {
  const Eigen::Isometry3d world_from_cam = cam_from_world_.inverse();
  const Eigen::Vector3d up = WorldUp();
  Eigen::Vector3d forward =
      AxisAngleToRotation(pose.pose.data()) * Eigen::Vector3d::UnitZ();
  Eigen::Vector3d to_camera = world_from_cam.translation() - pose.translation;
  forward -= forward.dot(up) * up;
  to_camera -= to_camera.dot(up) * up;
  if (forward.norm() < 1e-9 || to_camera.norm() < 1e-9) return 1.0;
  const double cosine = forward.normalized().dot(to_camera.normalized());
  return 1 + options_.facing_bias * 0.5 * (1 - cosine);
}

FramePose BodyFitter::AutomaticStart(const FrameObservation& frame,
                                     const PoseVector& body_pose,
                                     const BetasVector& betas) const {
  return AutomaticStartCandidates(frame, body_pose, betas).front().first;
}

std::vector<Eigen::Vector3d> BodyFitter::StartPlacements(
    const FrameObservation& frame,
    const FramePose& oriented,
    const BetasVector& betas) const {
  CHECK(frame.usable());
  const Eigen::Isometry3d world_from_cam = cam_from_world_.inverse();
  const Eigen::Vector3d up = WorldUp();
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  double cloud_top = -std::numeric_limits<double>::infinity();
  double cloud_bottom = std::numeric_limits<double>::infinity();
  for (const Eigen::Vector3d& p : frame.points) {
    centroid += p;
    cloud_top = std::max(cloud_top, p.dot(up));
    cloud_bottom = std::min(cloud_bottom, p.dot(up));
  }
  centroid /= frame.points.size();
  // The visible surface lies in front of the body's axis.
  const Eigen::Vector3d view =
      frame.whole_surface
          ? Eigen::Vector3d::Zero()
          : Eigen::Vector3d(
                (centroid - world_from_cam.translation()).normalized());

  BodyState state;
  const Eigen::Vector3d no_translation = Eigen::Vector3d::Zero();
  ComputeBodyState(fit_model_,
                   oriented.pose.data(),
                   no_translation.data(),
                   betas.data(),
                   false,
                   &state);
  double body_top = -std::numeric_limits<double>::infinity();
  double body_bottom = std::numeric_limits<double>::infinity();
  for (const Eigen::Vector3d& v : PosedVertices(fit_model_, state)) {
    body_top = std::max(body_top, v.dot(up));
    body_bottom = std::min(body_bottom, v.dot(up));
  }
  const Eigen::Vector3d centred = centroid + 0.08 * view - state.joint[0];
  std::vector<Eigen::Vector3d> placements = {centred};
  const double body_height = body_top - body_bottom;
  if (cloud_top - cloud_bottom < 0.8 * body_height) {
    // Legs out of view, or a standing pose for a crouch: the head at the
    // cloud's top.
    placements.push_back(centred +
                         (cloud_top - (body_top + centred.dot(up))) * up);
  } else {
    // The whole body in view: the feet on the cloud's bottom (a squat's
    // pelvis is far below the cloud's centroid).
    const double drop = cloud_bottom - (body_bottom + centred.dot(up));
    if (std::abs(drop) > 0.03) placements.push_back(centred + drop * up);
  }
  return placements;
}

std::vector<std::pair<FramePose, double>> BodyFitter::ShortFits(
    const FrameObservation& frame,
    const std::vector<FramePose>& starts,
    const std::vector<std::string>& labels,
    const BetasVector& betas,
    int first_margin_iteration,
    bool fit_shape) const {
  CHECK_EQ(starts.size(), labels.size());
  std::vector<std::pair<FramePose, double>> fitted(starts.size());
  ParallelFor(0, static_cast<int64_t>(starts.size()), [&](int64_t c) {
    FramePose candidate = starts[c];
    BetasVector candidate_betas = betas;
    FitFrame(frame,
             {},
             options_.search_outer_iterations,
             options_.search_inner_iterations,
             first_margin_iteration,
             fit_shape,
             1,
             &candidate,
             &candidate_betas);
    const double score = Assess(frame, candidate, candidate_betas).score;
    if (options_.verbose) {
      VLOG(1) << frame.name << ": start " << labels[c] << " (translation "
              << starts[c].translation.transpose() << "), score " << 1e3 * score
              << " mm";
    }
    fitted[c] = {candidate, score};
  });
  return fitted;
}

std::vector<std::pair<FramePose, double>> BodyFitter::AutomaticStartCandidates(
    const FrameObservation& frame,
    const PoseVector& body_pose,
    const BetasVector& betas,
    bool with_library) const {
  CHECK(frame.usable());
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : frame.points) centroid += p;
  centroid /= frame.points.size();
  const Eigen::Isometry3d world_from_cam = cam_from_world_.inverse();
  const Eigen::Vector3d up = WorldUp();
  Eigen::Vector3d forward =
      frame.whole_surface
          ? -(world_from_cam.linear() * Eigen::Vector3d::UnitZ())
          : Eigen::Vector3d(world_from_cam.translation() - centroid);
  forward -= forward.dot(up) * up;
  if (forward.norm() < 1e-6) forward = up.unitOrthogonal();
  forward.normalize();
  Eigen::Matrix3d facing;  // Body axes (left, up, forward) in the world.
  facing.col(0) = up.cross(forward);
  facing.col(1) = up;
  facing.col(2) = forward;
  const auto oriented = [&](const PoseVector& pose, double yaw) {
    const Eigen::AngleAxisd orientation(
        Eigen::AngleAxisd(yaw, up).toRotationMatrix() * facing);
    FramePose start;
    start.pose = pose;
    start.pose.head<3>() = orientation.angle() * orientation.axis();
    return start;
  };
  // Short fits of `starts` in parallel, scored with the facing bias (a mesh
  // has no camera to face).
  const auto fit = [&](const std::vector<FramePose>& starts,
                       const std::vector<std::string>& labels) {
    std::vector<std::pair<FramePose, double>> fitted =
        ShortFits(frame,
                  starts,
                  labels,
                  betas,
                  options_.search_outer_iterations,
                  options_.search_fit_shape);
    if (!frame.whole_surface) {
      for (auto& [candidate, score] : fitted) score *= FacingBias(candidate);
    }
    return fitted;
  };

  // The given body pose at every yaw and its placements.
  const int yaws = std::max(1, options_.num_yaw_candidates);
  std::vector<FramePose> starts;
  std::vector<std::string> labels;
  for (int k = 0; k < yaws; ++k) {
    const double yaw = 2.0 * M_PI * k / yaws;
    FramePose start = oriented(body_pose, yaw);
    const std::vector<Eigen::Vector3d> placements =
        StartPlacements(frame, start, betas);
    for (size_t p = 0; p < placements.size(); ++p) {
      start.translation = placements[p];
      starts.push_back(start);
      labels.push_back("yaw " + std::to_string(k * 360 / yaws) +
                       " deg, placement " + std::to_string(p));
    }
  }
  std::vector<std::pair<FramePose, double>> candidates = fit(starts, labels);
  if (with_library && options_.use_pose_library) {
    // The library's poses (a person may start in a squat or with raised
    // arms) for the best candidate and the best one facing the other way
    // (the anchors): at the anchor's grid yaw and placements for the pose's
    // extent, and at the anchor's fitted orientation (the yaw grid is 45
    // degrees coarse, and a library pose started that far off is not pulled
    // round) and fitted translation, re-placed too: 2 x 8 x up to 5 more short
    // fits rather than every yaw.
    std::vector<int> order(candidates.size());
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
      return candidates[a].second < candidates[b].second;
    });
    const auto rotation = [&](int c) {
      return AxisAngleToRotation(candidates[c].first.pose.data());
    };
    std::vector<int> anchors = {order[0]};
    for (int c : order) {
      if (Eigen::AngleAxisd(rotation(order[0]).transpose() * rotation(c))
              .angle() > 120 * kDegree) {
        anchors.push_back(c);
        break;
      }
    }
    std::vector<FramePose> library_starts;
    std::vector<std::string> library_labels;
    // At the anchors' grid yaws.
    for (const int anchor : anchors) {
      for (const LibraryPose& library : PoseLibrary()) {
        if (library.pose == body_pose) continue;
        FramePose start = starts[anchor];
        start.pose.tail<kNumBodyPoseParameters>() =
            library.pose.tail<kNumBodyPoseParameters>();
        const std::vector<Eigen::Vector3d> placements =
            StartPlacements(frame, start, betas);
        for (size_t p = 0; p < placements.size(); ++p) {
          start.translation = placements[p];
          library_starts.push_back(start);
          library_labels.push_back(library.name + " at " + labels[anchor] +
                                   "'s yaw, placement " + std::to_string(p));
        }
      }
    }
    // At the anchors' fitted orientations and translations.
    for (const int anchor : anchors) {
      for (const LibraryPose& library : PoseLibrary()) {
        if (library.pose == body_pose) continue;
        FramePose start = candidates[anchor].first;
        start.pose.tail<kNumBodyPoseParameters>() =
            library.pose.tail<kNumBodyPoseParameters>();
        const std::string label =
            library.name + " at the fit of " + labels[anchor];
        library_starts.push_back(start);
        library_labels.push_back(label);
        const Eigen::Vector3d fitted = start.translation;
        const std::vector<Eigen::Vector3d> placements =
            StartPlacements(frame, start, betas);
        for (size_t p = 0; p < placements.size(); ++p) {
          if ((placements[p] - fitted).norm() <= 0.03) continue;
          start.translation = placements[p];
          library_starts.push_back(start);
          library_labels.push_back(label + ", placement " + std::to_string(p));
        }
      }
    }
    const std::vector<std::pair<FramePose, double>> library_candidates =
        fit(library_starts, library_labels);
    candidates.insert(
        candidates.end(), library_candidates.begin(), library_candidates.end());
  }
  std::stable_sort(
      candidates.begin(), candidates.end(), [](const auto& a, const auto& b) {
        return a.second < b.second;
      });
  return candidates;
}

bool BodyFitter::Recover(
    const FrameObservation& frame,
    const FramePose& tracked,
    const BetasVector& betas,
    bool with_automatic_start,
    std::pair<FramePose, FrameAssessment>* current,
    std::optional<std::pair<FramePose, FrameAssessment>>* kept) const {
  // Starts at the tracked placement: the natural pose and the library.
  // Each also placed for its own extent (StartPlacements: a squat's pelvis
  // is lower than a standing pose's) when that moves it by more than 3 cm.
  std::vector<FramePose> starts;
  std::vector<std::string> labels;
  const auto add = [&](const PoseVector& body_pose, const std::string& label) {
    FramePose start = tracked;
    start.pose.tail<kNumBodyPoseParameters>() =
        body_pose.tail<kNumBodyPoseParameters>();
    starts.push_back(start);
    labels.push_back(label);
    for (const Eigen::Vector3d& placement :
         StartPlacements(frame, start, betas)) {
      if ((placement - tracked.translation).norm() <= 0.03) continue;
      start.translation = placement;
      starts.push_back(start);
      labels.push_back(label + ", re-placed");
    }
  };
  add(NaturalPose(), "the natural pose");
  if (options_.use_pose_library) {
    for (const LibraryPose& library : PoseLibrary()) {
      if (library.name != "natural") {
        add(library.pose, "library pose " + library.name);
      }
    }
  }
  std::vector<std::pair<FramePose, double>> candidates =
      ShortFits(frame, starts, labels, betas, 1, false);
  // And the automatic start (all orientations, and the library).
  if (with_automatic_start) {
    // Its candidates were scored with their own shapes and the facing
    // bias; rescored like the others.
    const FramePose automatic =
        AutomaticStartCandidates(frame, NaturalPose(), betas, true)
            .front()
            .first;
    candidates.push_back({automatic, Assess(frame, automatic, betas).score});
    labels.push_back("the automatic start");
  }
  const auto best = std::min_element(
      candidates.begin(), candidates.end(), [](const auto& a, const auto& b) {
        return a.second < b.second;
      });
  for (size_t s = 0; s < candidates.size(); ++s) {
    VLOG(1) << frame.name << ": recovery candidate " << labels[s] << ", score "
            << 1e3 * candidates[s].second << " mm";
  }
  BetasVector scratch = betas;
  std::pair<FramePose, FrameAssessment> recovered =
      Track(frame, best->first, false, &scratch);
  if (options_.verbose) {
    LOG(INFO) << frame.name << ": recovery from "
              << labels[best - candidates.begin()] << ": score "
              << 1e3 * current->second.score << " -> "
              << 1e3 * recovered.second.score << " mm";
  }
  // A turn of more than 90 degrees away from the tracked orientation (the
  // front/back confusion of a side view, where the automatic start's bias
  // towards facing the camera is wrong) must fit clearly better: the
  // sequence decides, not one frame.
  const auto turned = [&](const FramePose& pose) {
    return Eigen::AngleAxisd(
               AxisAngleToRotation(tracked.pose.data()).transpose() *
               AxisAngleToRotation(pose.pose.data()))
               .angle() > 90 * kDegree;
  };
  const bool turns = turned(recovered.first);
  const double required = turns ? 1 + options_.facing_bias : 1.0;
  if (recovered.second.score * required >= current->second.score) {
    return false;
  }
  if (turns && kept != nullptr) {
    // The alternative the caller weighs over the next frames: the best
    // candidate that keeps the tracked orientation, fully fitted, or the
    // tracked pose when it fits better (or no candidate keeps it).
    *kept = *current;
    std::pair<FramePose, FrameAssessment>& best = **kept;
    const auto best_kept = std::min_element(
        candidates.begin(),
        candidates.end(),
        [&](const auto& a, const auto& b) {
          const bool a_turns = turned(a.first), b_turns = turned(b.first);
          if (a_turns != b_turns) return b_turns;
          return a.second < b.second;
        });
    // And the recovered pose's front/back mirror image (left and right
    // swapped, then turned half a circle about the vertical through the
    // pelvis): the same side view with the limbs it fitted in the same
    // places, facing the other way — the confusion of a side view when the
    // track was lost lagging behind a turn.
    FramePose mirrored = recovered.first;
    mirrored.pose = MirrorBodyPose(recovered.first.pose);
    const Eigen::AngleAxisd mirrored_root(
        Eigen::AngleAxisd(M_PI, WorldUp()).toRotationMatrix() *
        AxisAngleToRotation(recovered.first.pose.data()));
    mirrored.pose.head<3>() = mirrored_root.angle() * mirrored_root.axis();
    std::vector<FramePose> kept_starts = {mirrored};
    if (!turned(best_kept->first)) kept_starts.push_back(best_kept->first);
    for (const FramePose& kept_start : kept_starts) {
      if (turned(kept_start)) continue;
      BetasVector kept_betas = betas;
      std::pair<FramePose, FrameAssessment> fitted =
          Track(frame, kept_start, false, &kept_betas);
      if (!turned(fitted.first) && fitted.second.score < best.second.score) {
        best = std::move(fitted);
      }
    }
  }
  *current = recovered;
  return true;
}

}  // namespace pina
