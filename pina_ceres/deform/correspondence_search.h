// Correspondence search (SNARF, PINA Sec. 3.2): for each deformed point x_d,
// the canonical points x_c with
//   F(x_c) = sum_i w_i(x_c) B_i [x_c; 1] - x_d = 0,
// found by Broyden's method from one start per start bone j,
// x_c0 = B_j^-1 x_d. A deformed point can have several canonical preimages
// (body parts touching in posed space); PINA keeps the one with the minimum
// canonical SDF (SelectMinimumSdf).
//
// The candidates of a chunk of points iterate in lockstep, so each Broyden
// iteration makes one batched ForwardSkinning call for all still-active
// candidates of the chunk (what a network-backed field needs); chunks run in
// parallel. BlendedGridSkinning is recognised and evaluated inline, without
// the virtual batched call: points are taken in Morton order of x_d (so that
// neighbours share grid nodes in cache) in groups of 8 whose candidates
// iterate in lockstep (independent evaluations overlap their memory latency).
//
// Found roots can include spurious ones away from any body (LBS folds space
// in blend zones): PINA's minimum-SDF choice discards them, and
// CorrespondenceOptions::canonical_box drops those outside the canonical box.
#ifndef PINA_CERES_DEFORM_CORRESPONDENCE_SEARCH_H_
#define PINA_CERES_DEFORM_CORRESPONDENCE_SEARCH_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <vector>

#include "pina_ceres/body/skeleton.h"
#include "pina_ceres/deform/forward_skinning.h"

namespace pina {

enum class InitialJacobian {
  // Exact inverse of dF/dx_c at the start (SNARF training).
  kExact,
  // Inverse of the blended rotation sum_i w_i R_i at the start (SNARF
  // evaluation); no weight gradients needed.
  kBlendedRotation,
};

struct CorrespondenceOptions {
  // Default: the 9 training start bones; AllStartBones() for evaluation.
  std::vector<int> start_bones =
      std::vector<int>(kTrainingStartBones.begin(), kTrainingStartBones.end());
  int max_iterations = 50;
  // |F| below this: converged (a valid candidate).
  double converged_tolerance = 1e-5;
  // |F| above this: diverged, dropped at once.
  double divergence_threshold = 1.0;
  // Valid candidates of one point closer than this are one root; the one with
  // the smaller residual stays valid.
  double duplicate_distance = 1e-4;
  InitialJacobian initial_jacobian = InitialJacobian::kExact;
  // When not empty: an iterate outside this canonical box is dropped as
  // diverged at once. Recommended: the skinning grid's box (or the canonical
  // body box x 1.2). No body point lies outside it, the grid only extrapolates
  // there (spurious roots converge fast in its constant extension), and on the
  // walking default body it halves the iterations (5.3 -> 2.6 per candidate,
  // 1.5x faster) for the same true roots found.
  Eigen::AlignedBox3d canonical_box;  // Empty by default: no bound.
  // Points per lockstep chunk: chunk * starts candidates per batched call.
  int chunk_size = 128;
};

// All 24 bones, in order.
std::vector<int> AllStartBones();

enum class CandidateStatus : uint8_t {
  kConverged,     // |F| < converged_tolerance: valid.
  kNotConverged,  // Ran out of iterations with tolerance <= |F| <= threshold.
  kDiverged,      // |F| exceeded divergence_threshold.
  kDuplicate,     // Converged to a root another candidate of the point found.
};
const char* CandidateStatusName(CandidateStatus status);

// The candidates of N points from K starts; candidate k of point n is column
// (or entry) n * K + k. Structure of arrays, so `canonical` feeds a batched
// network pass directly.
struct Correspondences {
  int num_points = 0;
  std::vector<int> start_bones;         // K.
  Eigen::Matrix3Xd canonical;           // 3 x N K, the best iterate.
  Eigen::VectorXd residual_norm;        // N K, |F| at the best iterate.
  std::vector<CandidateStatus> status;  // N K.
  std::vector<uint8_t> iterations;      // N K, Broyden iterations run.

  int num_starts() const { return static_cast<int>(start_bones.size()); }
  int64_t index(int64_t point, int start) const {
    return point * num_starts() + start;
  }
  bool valid(int64_t point, int start) const {
    return status[index(point, start)] == CandidateStatus::kConverged;
  }
  int64_t num_valid() const;
  // Valid candidates of `point`.
  int num_valid(int64_t point) const;
};

// Searches the canonical preimages of `deformed` (3 x N) under `skinning`.
// Throws InputError for an empty or out-of-range start bone list or a
// non-positive tolerance, iteration count or chunk size.
Correspondences SearchCorrespondences(
    const ForwardSkinning& skinning,
    const Eigen::Matrix3Xd& deformed,
    const CorrespondenceOptions& options = {});

// Newton steps with the exact Jacobian of `skinning` on every converged or
// not-converged candidate (e.g. the roots of a grid search refined on the
// network's own field), then residuals, statuses and duplicates updated with
// `options`' tolerances. A duplicate takes the result of the nearest converged
// candidate of its point (refining it would only find that root again).
void RefineCorrespondences(const ForwardSkinning& skinning,
                           const Eigen::Matrix3Xd& deformed,
                           int newton_steps,
                           const CorrespondenceOptions& options,
                           Correspondences* correspondences);

// The per-point choice of PINA / X-Avatar: the valid candidate with the
// minimum canonical SDF.
struct CandidateSelection {
  std::vector<int> start;      // N: chosen k, or -1 when no candidate is valid.
  Eigen::Matrix3Xd canonical;  // 3 x N: the chosen x_c (zero where none).
  Eigen::VectorXd sdf;         // N: its SDF (+infinity where none).
};

// `sdf`: one value per candidate (N K, as Correspondences); invalid entries are
// ignored.
CandidateSelection SelectMinimumSdf(const Correspondences& correspondences,
                                    const Eigen::VectorXd& sdf);
// Calls `sdf_function` once with the valid candidates (3 x M) and selects.
using SdfFunction = std::function<void(const Eigen::Matrix3Xd& canonical,
                                       Eigen::VectorXd* sdf)>;
CandidateSelection SelectMinimumSdf(const Correspondences& correspondences,
                                    const SdfFunction& sdf_function);

}  // namespace pina

#endif  // PINA_CERES_DEFORM_CORRESPONDENCE_SEARCH_H_
