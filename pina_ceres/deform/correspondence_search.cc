// Broyden root finding for the canonical correspondences, lockstep-batched for
// generic skinning and per candidate for the pre-blended grid.
#include "pina_ceres/deform/correspondence_search.h"

#include <glog/logging.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <utility>

#include "pina_ceres/deform/canonical_skeleton.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/parallel.h"

namespace pina {

namespace {

// Below this |det| a start Jacobian counts as singular (the fallback is the
// blended rotation, then the identity).
constexpr double kSingularDeterminant = 1e-12;
// Broyden updates with a smaller |dx^T J^-1 df| relative to |dx|^2 are skipped.
constexpr double kMinUpdateDenominator = 1e-300;

struct BroydenState {
  Eigen::Vector3d x;
  Eigen::Vector3d f;
  Eigen::Matrix3d inverse_jacobian;
  Eigen::Vector3d best_x;
  double best_norm2 = 0.0;  // Squared: no square root per iteration.
  int iterations = 0;
  bool active = false;
  CandidateStatus status = CandidateStatus::kNotConverged;
};

// The options as the hot loop compares them.
struct Limits {
  explicit Limits(const CorrespondenceOptions& options)
      : converged2(options.converged_tolerance * options.converged_tolerance),
        diverged2(options.divergence_threshold * options.divergence_threshold),
        max_iterations(options.max_iterations),
        bounded(!options.canonical_box.isEmpty()),
        box(options.canonical_box) {}
  double converged2;
  double diverged2;
  int max_iterations;
  bool bounded;
  Eigen::AlignedBox3d box;
};

inline bool OutOfBounds(const Limits& limits, const Eigen::Vector3d& x) {
  return limits.bounded && !limits.box.contains(x);
}

Eigen::Matrix3d SafeInverse(const Eigen::Matrix3d& preferred,
                            const Eigen::Matrix3d* fallback) {
  if (std::abs(preferred.determinant()) > kSingularDeterminant) {
    return preferred.inverse();
  }
  if (fallback != nullptr &&
      std::abs(fallback->determinant()) > kSingularDeterminant) {
    return fallback->inverse();
  }
  return Eigen::Matrix3d::Identity();
}

// Convergence is judged on the best iterate, divergence on the current one.
inline void Classify(double norm2, const Limits& limits, BroydenState* state) {
  state->active = false;
  if (state->best_norm2 < limits.converged2) {
    state->status = CandidateStatus::kConverged;
  } else if (norm2 > limits.diverged2 || OutOfBounds(limits, state->x)) {
    state->status = CandidateStatus::kDiverged;
  } else {
    state->status = CandidateStatus::kNotConverged;
    state->active = state->iterations < limits.max_iterations;
  }
}

// x0 evaluated: residual f0 = LBS(x0) - x_d, start inverse Jacobian.
void Start(const Eigen::Vector3d& x0,
           const Eigen::Vector3d& f0,
           const Eigen::Matrix3d& inverse_jacobian,
           const Limits& limits,
           BroydenState* state) {
  state->x = x0;
  state->f = f0;
  state->inverse_jacobian = inverse_jacobian;
  state->best_x = x0;
  state->best_norm2 = f0.squaredNorm();
  state->iterations = 0;
  Classify(state->best_norm2, limits, state);
}

// The 3 x 3 arithmetic below is written out in scalars: Eigen's partial
// packets on 3-vectors caused store-forwarding stalls in this loop (a third
// of the search time went to Accept).

// The quasi-Newton step dx = -J^-1 F.
inline Eigen::Vector3d Step(const BroydenState& state) {
  const double* j = state.inverse_jacobian.data();  // Column-major.
  const double* f = state.f.data();
  return Eigen::Vector3d(-(j[0] * f[0] + j[3] * f[1] + j[6] * f[2]),
                         -(j[1] * f[0] + j[4] * f[1] + j[7] * f[2]),
                         -(j[2] * f[0] + j[5] * f[1] + j[8] * f[2]));
}

// Accepts x + dx with residual f_new: "good" Broyden update of J^-1 (SNARF),
//   J^-1 += (dx - J^-1 df) dx^T J^-1 / (dx^T J^-1 df),
// keeps the best iterate and reclassifies.
inline void Accept(const Eigen::Vector3d& step,
                   const Eigen::Vector3d& residual,
                   const Limits& limits,
                   BroydenState* state) {
  double* j = state->inverse_jacobian.data();
  const double* dx = step.data();
  const double* f_new = residual.data();
  double* f = state->f.data();
  const double df[3] = {f_new[0] - f[0], f_new[1] - f[1], f_new[2] - f[2]};
  const double u[3] = {j[0] * df[0] + j[3] * df[1] + j[6] * df[2],
                       j[1] * df[0] + j[4] * df[1] + j[7] * df[2],
                       j[2] * df[0] + j[5] * df[1] + j[8] * df[2]};
  const double denominator = dx[0] * u[0] + dx[1] * u[1] + dx[2] * u[2];
  if (std::abs(denominator) > kMinUpdateDenominator) {
    const double inverse = 1.0 / denominator;
    const double a[3] = {(dx[0] - u[0]) * inverse,
                         (dx[1] - u[1]) * inverse,
                         (dx[2] - u[2]) * inverse};
    for (int c = 0; c < 3; ++c) {
      const double v =
          dx[0] * j[3 * c] + dx[1] * j[3 * c + 1] + dx[2] * j[3 * c + 2];
      j[3 * c] += a[0] * v;
      j[3 * c + 1] += a[1] * v;
      j[3 * c + 2] += a[2] * v;
    }
  }
  double* x = state->x.data();
  x[0] += dx[0];
  x[1] += dx[1];
  x[2] += dx[2];
  f[0] = f_new[0];
  f[1] = f_new[1];
  f[2] = f_new[2];
  ++state->iterations;
  const double norm2 = f[0] * f[0] + f[1] * f[1] + f[2] * f[2];
  if (norm2 < state->best_norm2) {
    state->best_norm2 = norm2;
    state->best_x = state->x;
  }
  Classify(norm2, limits, state);
}

void Store(const BroydenState& state, int64_t column, Correspondences* result) {
  result->canonical.col(column) = state.best_x;
  result->residual_norm[column] = std::sqrt(state.best_norm2);
  result->status[column] = state.status;
  result->iterations[column] =
      static_cast<uint8_t>(std::min(state.iterations, 255));
}

// Marks converged candidates of `point` within duplicate_distance of a
// converged candidate with a smaller residual as duplicates.
void MarkDuplicates(int64_t point,
                    double duplicate_distance,
                    Correspondences* result) {
  const int k = result->num_starts();
  int order[kNumJoints];
  int count = 0;
  for (int s = 0; s < k; ++s) {
    const CandidateStatus status = result->status[result->index(point, s)];
    if (status == CandidateStatus::kConverged ||
        status == CandidateStatus::kDuplicate) {
      result->status[result->index(point, s)] = CandidateStatus::kConverged;
      order[count++] = s;
    }
  }
  std::sort(order, order + count, [&](int a, int b) {
    return result->residual_norm[result->index(point, a)] <
           result->residual_norm[result->index(point, b)];
  });
  const double d2 = duplicate_distance * duplicate_distance;
  for (int i = 0; i < count; ++i) {
    const int64_t ci = result->index(point, order[i]);
    for (int j = 0; j < i; ++j) {
      const int64_t cj = result->index(point, order[j]);
      if (result->status[cj] != CandidateStatus::kConverged) continue;
      if ((result->canonical.col(ci) - result->canonical.col(cj))
              .squaredNorm() < d2) {
        result->status[ci] = CandidateStatus::kDuplicate;
        break;
      }
    }
  }
}

void CheckOptions(const CorrespondenceOptions& options) {
  PINA_INPUT_CHECK(
      !options.start_bones.empty() && options.start_bones.size() <= kNumJoints,
      "correspondence search needs 1 to ",
      kNumJoints,
      " start bones, got ",
      options.start_bones.size());
  for (int bone : options.start_bones) {
    PINA_INPUT_CHECK(bone >= 0 && bone < kNumJoints,
                     "start bone ",
                     bone,
                     " is not in [0, ",
                     kNumJoints,
                     ")");
  }
  PINA_INPUT_CHECK(options.max_iterations > 0 && options.chunk_size > 0,
                   "correspondence search needs positive max_iterations and "
                   "chunk_size");
  PINA_INPUT_CHECK(
      options.converged_tolerance > 0.0 &&
          options.divergence_threshold > options.converged_tolerance &&
          options.duplicate_distance >= 0.0,
      "correspondence search needs 0 < converged_tolerance < "
      "divergence_threshold and duplicate_distance >= 0");
}

Correspondences MakeResult(int64_t num_points,
                           const CorrespondenceOptions& options) {
  Correspondences result;
  result.num_points = static_cast<int>(num_points);
  result.start_bones = options.start_bones;
  const int64_t num_candidates = num_points * result.num_starts();
  result.canonical.resize(3, num_candidates);
  result.residual_norm.resize(num_candidates);
  result.status.assign(num_candidates, CandidateStatus::kNotConverged);
  result.iterations.assign(num_candidates, 0);
  return result;
}

// Point indices in Morton (Z-curve) order of their deformed positions on a
// 1 cm lattice: neighbouring points read neighbouring grid nodes, which keeps
// the grid in cache (16% faster than random order, which is how training
// samples arrive).
std::vector<int64_t> SpatialOrder(const Eigen::Matrix3Xd& deformed) {
  const int64_t n = deformed.cols();
  std::vector<uint64_t> keys(n);
  if (n == 0) return {};
  const Eigen::Vector3d lo = deformed.rowwise().minCoeff();
  // 21 bits per axis; 1 cm cells cover 20 km.
  const auto spread = [](uint64_t v) {
    v &= 0x1fffff;
    v = (v | v << 32) & 0x1f00000000ffffULL;
    v = (v | v << 16) & 0x1f0000ff0000ffULL;
    v = (v | v << 8) & 0x100f00f00f00f00fULL;
    v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
    v = (v | v << 2) & 0x1249249249249249ULL;
    return v;
  };
  for (int64_t p = 0; p < n; ++p) {
    uint64_t code = 0;
    for (int a = 0; a < 3; ++a) {
      const double cell = std::min((deformed(a, p) - lo[a]) * 100.0, 2097151.0);
      code |= spread(static_cast<uint64_t>(cell)) << a;
    }
    keys[p] = code;
  }
  // Sorted as (key, index) pairs: no indirect load per comparison.
  std::vector<std::pair<uint64_t, int64_t>> keyed(n);
  for (int64_t p = 0; p < n; ++p) keyed[p] = {keys[p], p};
  std::sort(keyed.begin(), keyed.end());
  std::vector<int64_t> order(n);
  for (int64_t p = 0; p < n; ++p) order[p] = keyed[p].second;
  return order;
}

// The pre-blended grid, inline per candidate. The candidates of a small group
// of points still iterate in lockstep: their evaluations are independent, so
// the CPU overlaps their memory latency (one candidate at a time is a chain
// of dependent cache misses and ran 1.4x slower).
constexpr int kGridGroupPoints = 8;
// Groups per unit of work dealt to a thread (see SearchGrid).
constexpr int64_t kBlockGroups = 4;

void SearchGrid(
    const BlendedGridSkinning& skinning,
    const Eigen::Matrix3Xd& deformed,
    const std::array<Eigen::Matrix<double, 3, 4>, kNumJoints>& inverse_bones,
    const CorrespondenceOptions& options,
    Correspondences* result) {
  const int k = result->num_starts();
  const bool exact = options.initial_jacobian == InitialJacobian::kExact;
  const Limits limits(options);
  const int64_t num_points = deformed.cols();
  const int64_t num_groups =
      (num_points + kGridGroupPoints - 1) / kGridGroupPoints;
  const std::vector<int64_t> order = SpatialOrder(deformed);
  const auto search_group = [&](int64_t group) {
    const int64_t first = group * kGridGroupPoints;
    const int num_group_points = static_cast<int>(
        std::min<int64_t>(kGridGroupPoints, num_points - first));
    const int count = num_group_points * k;
    BroydenState states[kGridGroupPoints * kNumJoints];
    Eigen::Vector3d targets[kGridGroupPoints];
    int64_t points[kGridGroupPoints];
    for (int p = 0; p < num_group_points; ++p) {
      points[p] = order[first + p];
      targets[p] = deformed.col(points[p]);
    }
    Eigen::Vector3d y;
    Eigen::Matrix3d jacobian, rotation;
    // Starts in two passes as well (see below).
    Eigen::Vector3d steps[kGridGroupPoints * kNumJoints];
    Eigen::Vector3d proposals[kGridGroupPoints * kNumJoints];
    BlendedGridSkinning::Located located[kGridGroupPoints * kNumJoints];
    // Weight derivatives for the exact start Jacobians only.
    BlendedGridSkinning::StencilDerivatives
        derivatives[kGridGroupPoints * kNumJoints];
    for (int c = 0; c < count; ++c) {
      const Eigen::Matrix<double, 3, 4>& inverse =
          inverse_bones[options.start_bones[c % k]];
      proposals[c] = inverse.leftCols<3>() * targets[c / k] + inverse.col(3);
      skinning.Locate(
          proposals[c].data(), &located[c], exact ? &derivatives[c] : nullptr);
    }
    // The active candidates, in increasing order, compacted after every
    // iteration (a skip test per finished candidate mispredicts).
    int active[kGridGroupPoints * kNumJoints];
    int num_active = 0;
    for (int c = 0; c < count; ++c) {
      skinning.DeformLocated(located[c],
                             proposals[c].data(),
                             y.data(),
                             exact ? &jacobian : nullptr,
                             &rotation,
                             exact ? &derivatives[c] : nullptr);
      Start(proposals[c],
            y - targets[c / k],
            exact ? SafeInverse(jacobian, &rotation)
                  : SafeInverse(rotation, nullptr),
            limits,
            &states[c]);
      active[num_active] = c;
      num_active += states[c].active ? 1 : 0;
    }
    // Two passes per iteration: all steps first, prefetching the nodes each
    // will read, then the evaluations (their loads are then in flight or in
    // L1 instead of one dependent miss after another). The scratch arrays
    // are indexed by active slot, so they stay dense.
    while (num_active > 0) {
      for (int a = 0; a < num_active; ++a) {
        const BroydenState& state = states[active[a]];
        steps[a] = Step(state);
        proposals[a] = state.x + steps[a];
        skinning.Locate(proposals[a].data(), &located[a]);
      }
      int still_active = 0;
      for (int a = 0; a < num_active; ++a) {
        const int c = active[a];
        BroydenState& state = states[c];
        skinning.DeformLocated(
            located[a], proposals[a].data(), y.data(), nullptr, nullptr);
        Accept(steps[a], y - targets[c / k], limits, &state);
        active[still_active] = c;
        still_active += state.active ? 1 : 0;
      }
      num_active = still_active;
    }
    for (int c = 0; c < count; ++c) {
      Store(states[c], points[c / k] * k + c % k, result);
    }
    for (int p = 0; p < num_group_points; ++p) {
      MarkDuplicates(points[p], options.duplicate_distance, result);
    }
  };
  // Blocks of groups dealt round robin to the threads: ParallelFor's static
  // schedule would give each thread one contiguous stretch of the Morton
  // order, i.e. one region of the body, and regions differ in iterations
  // (bench GridBoxed: 35 % / 65 % of the evaluations on 2 threads; dealt in
  // blocks, 50 % / 50 %).
  // Item i of thread t (static: items [t m, (t + 1) m)) is block
  // (i - t m) T + t; blocks past the end are skipped.
  const int64_t num_threads = std::max(NumThreads(), 1);
  const int64_t num_blocks = (num_groups + kBlockGroups - 1) / kBlockGroups;
  const int64_t blocks_per_thread =
      (num_blocks + num_threads - 1) / num_threads;
  ParallelFor(0, blocks_per_thread * num_threads, [&](int64_t item) {
    const int64_t block =
        (item % blocks_per_thread) * num_threads + item / blocks_per_thread;
    const int64_t end = std::min((block + 1) * kBlockGroups, num_groups);
    for (int64_t group = block * kBlockGroups; group < end; ++group) {
      search_group(group);
    }
  });
}

// Lockstep over chunks: one batched Deform per iteration and chunk.
void SearchBatched(
    const ForwardSkinning& skinning,
    const Eigen::Matrix3Xd& deformed,
    const std::array<Eigen::Matrix<double, 3, 4>, kNumJoints>& inverse_bones,
    const CorrespondenceOptions& options,
    Correspondences* result) {
  const int k = result->num_starts();
  const Limits limits(options);
  const int64_t num_points = deformed.cols();
  const int64_t chunk_size = options.chunk_size;
  const int64_t num_chunks = (num_points + chunk_size - 1) / chunk_size;
  const bool exact = options.initial_jacobian == InitialJacobian::kExact;
  ParallelFor(0, num_chunks, [&](int64_t chunk) {
    const int64_t first_point = chunk * chunk_size;
    const int64_t chunk_points = std::min(chunk_size, num_points - first_point);
    const int64_t count = chunk_points * k;
    std::vector<BroydenState> states(count);
    Eigen::Matrix3Xd x(3, count), y;
    Matrix9Xd jacobians, rotations;
    for (int64_t c = 0; c < count; ++c) {
      const Eigen::Matrix<double, 3, 4>& inverse =
          inverse_bones[options.start_bones[c % k]];
      x.col(c) = inverse.leftCols<3>() * deformed.col(first_point + c / k) +
                 inverse.col(3);
    }
    skinning.Deform(x, &y, exact ? &jacobians : nullptr, &rotations);
    std::vector<int64_t> active;
    active.reserve(count);
    for (int64_t c = 0; c < count; ++c) {
      const Eigen::Map<const Eigen::Matrix3d> rotation(rotations.col(c).data());
      Eigen::Matrix3d inverse;
      if (exact) {
        const Eigen::Matrix3d jacobian =
            Eigen::Map<const Eigen::Matrix3d>(jacobians.col(c).data());
        const Eigen::Matrix3d rotation_copy = rotation;
        inverse = SafeInverse(jacobian, &rotation_copy);
      } else {
        inverse = SafeInverse(rotation, nullptr);
      }
      Start(x.col(c),
            y.col(c) - deformed.col(first_point + c / k),
            inverse,
            limits,
            &states[c]);
      if (states[c].active) active.push_back(c);
    }
    Eigen::Matrix3Xd steps, proposals;
    while (!active.empty()) {
      const int64_t num_active = static_cast<int64_t>(active.size());
      steps.resize(3, num_active);
      proposals.resize(3, num_active);
      for (int64_t a = 0; a < num_active; ++a) {
        const BroydenState& state = states[active[a]];
        steps.col(a) = Step(state);
        proposals.col(a) = state.x + steps.col(a);
      }
      skinning.Deform(proposals, &y, nullptr, nullptr);
      int64_t still_active = 0;
      for (int64_t a = 0; a < num_active; ++a) {
        const int64_t c = active[a];
        Accept(steps.col(a),
               y.col(a) - deformed.col(first_point + c / k),
               limits,
               &states[c]);
        if (states[c].active) active[still_active++] = c;
      }
      active.resize(still_active);
    }
    for (int64_t c = 0; c < count; ++c) {
      Store(states[c], first_point * k + c, result);
    }
    for (int64_t p = 0; p < chunk_points; ++p) {
      MarkDuplicates(first_point + p, options.duplicate_distance, result);
    }
  });
}

}  // namespace

std::vector<int> AllStartBones() {
  std::vector<int> bones(kNumJoints);
  std::iota(bones.begin(), bones.end(), 0);
  return bones;
}

const char* CandidateStatusName(CandidateStatus status) {
  switch (status) {
    case CandidateStatus::kConverged:
      return "converged";
    case CandidateStatus::kNotConverged:
      return "not_converged";
    case CandidateStatus::kDiverged:
      return "diverged";
    case CandidateStatus::kDuplicate:
      return "duplicate";
  }
  return "unknown";
}

int64_t Correspondences::num_valid() const {
  return std::count(status.begin(), status.end(), CandidateStatus::kConverged);
}

int Correspondences::num_valid(int64_t point) const {
  int count = 0;
  for (int s = 0; s < num_starts(); ++s) count += valid(point, s) ? 1 : 0;
  return count;
}

Correspondences SearchCorrespondences(const ForwardSkinning& skinning,
                                      const Eigen::Matrix3Xd& deformed,
                                      const CorrespondenceOptions& options) {
  CheckOptions(options);
  PINA_INPUT_CHECK(deformed.allFinite(),
                   "correspondence search: deformed points must be finite");
  Correspondences result = MakeResult(deformed.cols(), options);
  std::array<Eigen::Matrix<double, 3, 4>, kNumJoints> inverse_bones;
  for (int i = 0; i < kNumJoints; ++i) {
    inverse_bones[i] = InverseAffine(skinning.bones()[i]);
  }
  if (const auto* grid = dynamic_cast<const BlendedGridSkinning*>(&skinning)) {
    SearchGrid(*grid, deformed, inverse_bones, options, &result);
  } else {
    SearchBatched(skinning, deformed, inverse_bones, options, &result);
  }
  return result;
}

void RefineCorrespondences(const ForwardSkinning& skinning,
                           const Eigen::Matrix3Xd& deformed,
                           int newton_steps,
                           const CorrespondenceOptions& options,
                           Correspondences* correspondences) {
  CHECK(correspondences != nullptr);
  Correspondences& result = *correspondences;
  CHECK_EQ(result.num_points, deformed.cols());
  const int k = result.num_starts();
  std::vector<int64_t> selected;
  for (int64_t c = 0; c < static_cast<int64_t>(result.status.size()); ++c) {
    if (result.status[c] == CandidateStatus::kConverged ||
        result.status[c] == CandidateStatus::kNotConverged) {
      selected.push_back(c);
    }
  }
  // A duplicate is not refined (that would only find its root again): it
  // takes the refined result of the nearest converged candidate of its point.
  std::vector<std::pair<int64_t, int64_t>> duplicate_of;
  for (int64_t point = 0; point < result.num_points; ++point) {
    for (int s = 0; s < k; ++s) {
      const int64_t d = result.index(point, s);
      if (result.status[d] != CandidateStatus::kDuplicate) continue;
      int64_t nearest = -1;
      double nearest_distance = std::numeric_limits<double>::infinity();
      for (int r = 0; r < k; ++r) {
        const int64_t c = result.index(point, r);
        if (result.status[c] != CandidateStatus::kConverged) continue;
        const double distance =
            (result.canonical.col(c) - result.canonical.col(d)).norm();
        if (distance < nearest_distance) {
          nearest = c;
          nearest_distance = distance;
        }
      }
      CHECK_GE(nearest, 0) << "a duplicate without a converged candidate";
      duplicate_of.emplace_back(d, nearest);
    }
  }
  const int64_t num_selected = static_cast<int64_t>(selected.size());
  const int64_t chunk_size = std::max<int64_t>(options.chunk_size * k, 1);
  const int64_t num_chunks = (num_selected + chunk_size - 1) / chunk_size;
  ParallelFor(0, num_chunks, [&](int64_t chunk) {
    const int64_t begin = chunk * chunk_size;
    const int64_t count = std::min(chunk_size, num_selected - begin);
    Eigen::Matrix3Xd x(3, count), y, target(3, count);
    for (int64_t a = 0; a < count; ++a) {
      x.col(a) = result.canonical.col(selected[begin + a]);
      target.col(a) = deformed.col(selected[begin + a] / k);
    }
    Matrix9Xd jacobians;
    for (int step = 0; step < newton_steps; ++step) {
      skinning.Deform(x, &y, &jacobians, nullptr);
      for (int64_t a = 0; a < count; ++a) {
        const Eigen::Map<const Eigen::Matrix3d> jacobian(
            jacobians.col(a).data());
        if (std::abs(jacobian.determinant()) > kSingularDeterminant) {
          x.col(a) -= jacobian.inverse() * (y.col(a) - target.col(a));
        }
      }
    }
    skinning.Deform(x, &y, nullptr, nullptr);
    for (int64_t a = 0; a < count; ++a) {
      const int64_t c = selected[begin + a];
      const double norm = (y.col(a) - target.col(a)).norm();
      result.canonical.col(c) = x.col(a);
      result.residual_norm[c] = norm;
      result.status[c] = norm < options.converged_tolerance
                             ? CandidateStatus::kConverged
                         : norm > options.divergence_threshold
                             ? CandidateStatus::kDiverged
                             : CandidateStatus::kNotConverged;
    }
  });
  for (const auto& [duplicate, original] : duplicate_of) {
    result.canonical.col(duplicate) = result.canonical.col(original);
    result.residual_norm[duplicate] = result.residual_norm[original];
    result.status[duplicate] = result.status[original];
  }
  ParallelFor(0, result.num_points, [&](int64_t point) {
    MarkDuplicates(point, options.duplicate_distance, &result);
  });
}

CandidateSelection SelectMinimumSdf(const Correspondences& correspondences,
                                    const Eigen::VectorXd& sdf) {
  const int64_t num_candidates =
      static_cast<int64_t>(correspondences.status.size());
  PINA_INPUT_CHECK(sdf.size() == num_candidates,
                   "SelectMinimumSdf expects ",
                   num_candidates,
                   " SDF values (one per candidate), got ",
                   sdf.size());
  const int k = correspondences.num_starts();
  CandidateSelection selection;
  const int n = correspondences.num_points;
  selection.start.assign(n, -1);
  selection.canonical = Eigen::Matrix3Xd::Zero(3, n);
  selection.sdf =
      Eigen::VectorXd::Constant(n, std::numeric_limits<double>::infinity());
  for (int p = 0; p < n; ++p) {
    for (int s = 0; s < k; ++s) {
      if (!correspondences.valid(p, s)) continue;
      const int64_t c = correspondences.index(p, s);
      if (selection.start[p] < 0 || sdf[c] < selection.sdf[p]) {
        selection.start[p] = s;
        selection.sdf[p] = sdf[c];
        selection.canonical.col(p) = correspondences.canonical.col(c);
      }
    }
  }
  return selection;
}

CandidateSelection SelectMinimumSdf(const Correspondences& correspondences,
                                    const SdfFunction& sdf_function) {
  std::vector<int64_t> valid;
  for (int64_t c = 0; c < static_cast<int64_t>(correspondences.status.size());
       ++c) {
    if (correspondences.status[c] == CandidateStatus::kConverged) {
      valid.push_back(c);
    }
  }
  Eigen::Matrix3Xd points(3, valid.size());
  for (size_t v = 0; v < valid.size(); ++v) {
    points.col(v) = correspondences.canonical.col(valid[v]);
  }
  Eigen::VectorXd valid_sdf;
  if (!valid.empty()) sdf_function(points, &valid_sdf);
  PINA_INPUT_CHECK(valid_sdf.size() == static_cast<Eigen::Index>(valid.size()),
                   "SDF function returned ",
                   valid_sdf.size(),
                   " values for ",
                   valid.size(),
                   " points");
  Eigen::VectorXd sdf = Eigen::VectorXd::Constant(
      static_cast<Eigen::Index>(correspondences.status.size()),
      std::numeric_limits<double>::infinity());
  for (size_t v = 0; v < valid.size(); ++v) sdf[valid[v]] = valid_sdf[v];
  return SelectMinimumSdf(correspondences, sdf);
}

}  // namespace pina
