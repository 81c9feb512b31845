// BodyFitter's judgement of a fitted frame: the fit error over the observed
// points, the evidence of the visible body, the joints seen, validity and the
// score that compares candidate poses.
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <vector>

#include "pina_ceres/geometry/mesh_distance.h"
#include "pina_ceres/init/body_fitter.h"
#include "pina_ceres/init/body_visibility.h"

namespace pina {
namespace {

TriangleMesh PosedBodyMesh(const BodyModel& body,
                           const BodyFitModel& model,
                           const FramePose& pose,
                           const BetasVector& betas) {
  BodyState state;
  ComputeBodyState(model,
                   pose.pose.data(),
                   pose.translation.data(),
                   betas.data(),
                   false,
                   &state);
  return BodyMesh(body, PosedVertices(model, state));
}

}  // namespace

double BodyFitter::FitRms(const FrameObservation& frame,
                          const FramePose& pose,
                          const BetasVector& betas,
                          double* near_fraction,
                          double* capped_rms,
                          double* outside_fraction) const {
  if (!frame.usable()) return std::numeric_limits<double>::infinity();
  const MeshDistanceField field =
      PosedDistanceField(PosedBodyMesh(body_, fit_model_, pose, betas));
  std::vector<double> squared;
  squared.reserve(frame.points.size());
  // Outside the body, clothing explains up to clothing_margin.
  const double outside_limit =
      options_.clothing_aware && options_.clothing_margin > 0
          ? options_.clothing_margin
          : std::numeric_limits<double>::infinity();
  const double near_distance =
      options_.clothing_margin > 0 ? options_.clothing_margin : 0.03;
  int near = 0;
  int outside = 0;
  double capped_sum = 0;
  for (const Eigen::Vector3d& p : frame.points) {
    const double signed_distance = field.SignedDistance(p);
    near += std::abs(signed_distance) <= near_distance;
    outside += signed_distance > near_distance;
    const double d = signed_distance < 0
                         ? -signed_distance
                         : std::min(signed_distance, outside_limit);
    squared.push_back(d * d);
    // Every point, each capped: a limb the body misses (raised arms) costs
    // the cap per point instead of being trimmed as flying pixels.
    const double capped = std::min(signed_distance < 0 ? 0.1 : near_distance,
                                   std::abs(signed_distance));
    capped_sum += capped * capped;
  }
  if (outside_fraction != nullptr) {
    *outside_fraction = static_cast<double>(outside) / frame.points.size();
  }
  if (capped_rms != nullptr) {
    *capped_rms = std::sqrt(capped_sum / frame.points.size());
  }
  const size_t count = std::max<size_t>(
      1,
      static_cast<size_t>(
          std::ceil(options_.fit_error_fraction * squared.size())));
  if (near_fraction != nullptr) {
    *near_fraction = static_cast<double>(near) / frame.points.size();
  }
  std::nth_element(
      squared.begin(), squared.begin() + (count - 1), squared.end());
  double sum = 0;
  for (size_t i = 0; i < count; ++i) sum += squared[i];
  return std::sqrt(sum / count);
}

double BodyFitter::RowCoverage(const FrameObservation& frame,
                               const TriangleMesh& mesh) const {
  const std::vector<int>& rows = frame.mask_row_pixels;
  if (rows.empty()) return 1;
  constexpr int kMinRowPixels = 3;
  std::vector<char> reached(rows.size(), 0);
  for (const Eigen::Vector3d& vertex : mesh.vertices) {
    const Eigen::Vector3d in_camera = cam_from_world_ * vertex;
    if (in_camera.z() <= 0) continue;
    const int row =
        static_cast<int>(std::lround(camera_.Project(in_camera).y()));
    // The rows next to a vertex's count too: the mesh's vertices lie a few
    // pixels apart at a distant camera.
    for (int r = std::max(0, row - 2);
         r <= std::min<int>(row + 2, static_cast<int>(rows.size()) - 1);
         ++r) {
      reached[r] = 1;
    }
  }
  int mask_rows = 0, covered = 0;
  for (size_t r = 0; r < rows.size(); ++r) {
    if (rows[r] < kMinRowPixels) continue;
    ++mask_rows;
    covered += reached[r];
  }
  return mask_rows > 0 ? static_cast<double>(covered) / mask_rows : 1.0;
}

FrameAssessment BodyFitter::Assess(const FrameObservation& frame,
                                   const FramePose& pose,
                                   const BetasVector& betas) const {
  FrameAssessment assessment;
  if (!frame.usable()) return assessment;
  double capped_rms = 0;
  assessment.fit_rms = FitRms(frame,
                              pose,
                              betas,
                              &assessment.near_fraction,
                              &capped_rms,
                              &assessment.outside_fraction);
  TriangleMesh mesh = PosedBodyMesh(body_, fit_model_, pose, betas);
  std::vector<int> seen;
  if (frame.whole_surface) {
    seen.resize(mesh.num_vertices());
    std::iota(seen.begin(), seen.end(), 0);
    assessment.evidence.visible = mesh.num_vertices();
    assessment.evidence.explained = mesh.num_vertices();
    assessment.valid = assessment.fit_rms <= options_.max_fit_rms;
    assessment.score = capped_rms;
  } else {
    mesh.ComputeVertexNormals();
    const MeshEvidence found = Evidence(mesh, frame);
    const VisibleVertices& visible = found.visible;
    const std::vector<VertexEvidence>& evidence = found.evidence;
    for (size_t i = 0; i < evidence.size(); ++i) {
      if (evidence[i] != VertexEvidence::kHidden) {
        seen.push_back(visible.vertices[i]);
      }
    }
    assessment.row_coverage = RowCoverage(frame, mesh);
    const BodyEvidence& counts = assessment.evidence = CountEvidence(evidence);
    assessment.valid =
        counts.visible >= options_.min_visible_vertices &&
        counts.in_front_fraction() <= options_.max_in_front_fraction &&
        counts.explained_fraction() >= options_.min_explained_fraction &&
        assessment.near_fraction >= options_.min_near_fraction &&
        assessment.row_coverage >= options_.min_row_coverage;
    // A tenth of the body in front costs 5 mm, half of it unexplained 1 cm.
    assessment.score = capped_rms + 0.05 * counts.in_front_fraction() +
                       0.02 * (1 - counts.explained_fraction());
  }
  const std::array<double, kNumJoints> seen_fraction = SeenFractions(seen);
  for (int j = 0; j < kNumJoints; ++j) {
    assessment.observed[j] =
        seen_fraction[j] >= options_.occluded_visible_fraction;
  }
  return assessment;
}

}  // namespace pina
