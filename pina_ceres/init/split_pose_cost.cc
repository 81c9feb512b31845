#include "pina_ceres/init/split_pose_cost.h"

#include <glog/logging.h>

#include <algorithm>
#include <array>

#include "pina_ceres/body/skeleton.h"

namespace pina {

SplitPoseCost::SplitPoseCost(ceres::CostFunction* inner,
                             const std::vector<double*>& blocks,
                             const std::vector<uint32_t>& joints)
    : inner_(inner), inner_blocks_(blocks) {
  const std::vector<int32_t>& sizes = inner_->parameter_block_sizes();
  CHECK_EQ(sizes.size(), blocks.size());
  CHECK_EQ(joints.size(), blocks.size());
  CHECK_LE(blocks.size(), static_cast<size_t>(kMaxInnerBlocks));
  set_num_residuals(inner_->num_residuals());
  for (size_t k = 0; k < blocks.size(); ++k) {
    is_pose_.push_back(joints[k] != 0);
    if (joints[k] == 0) {
      split_.push_back(blocks[k]);
      sources_.push_back({static_cast<int>(k), -1});
      mutable_parameter_block_sizes()->push_back(sizes[k]);
      continue;
    }
    CHECK_EQ(sizes[k], kNumPoseParameters);
    CHECK_EQ(joints[k] & ~kAllJoints, 0u);
    for (int j = 0; j < kNumJoints; ++j) {
      if ((joints[k] >> j & 1u) == 0) continue;
      split_.push_back(blocks[k] + 3 * j);
      sources_.push_back({static_cast<int>(k), j});
      mutable_parameter_block_sizes()->push_back(3);
    }
  }
}

bool SplitPoseCost::Evaluate(double const* const* parameters,
                             double* residuals,
                             double** jacobians) const {
  // (The constructor checked the bound; the min lets the compiler see it.)
  const int num_inner =
      std::min(static_cast<int>(inner_blocks_.size()), kMaxInnerBlocks);
  const int num_split = static_cast<int>(split_.size());
  // Whole poses: the caller's values, then the split joints' evaluation
  // point (the others do not change the residual).
  std::array<std::array<double, kNumPoseParameters>, kMaxInnerBlocks> poses;
  std::array<const double*, kMaxInnerBlocks> inner_parameters{};
  for (int k = 0; k < num_inner; ++k) {
    if (!is_pose_[k]) continue;
    std::copy_n(inner_blocks_[k], kNumPoseParameters, poses[k].data());
    inner_parameters[k] = poses[k].data();
  }
  for (int s = 0; s < num_split; ++s) {
    const Source& source = sources_[s];
    if (source.joint < 0) {
      inner_parameters[source.inner_block] = parameters[s];
    } else {
      std::copy_n(parameters[s],
                  3,
                  poses[source.inner_block].data() + 3 * source.joint);
    }
  }
  if (jacobians == nullptr) {
    return inner_->Evaluate(inner_parameters.data(), residuals, nullptr);
  }
  // Inner Jacobians: a scratch matrix for each pose block any of whose
  // joints is wanted (on the stack for a body point's few residuals); the
  // other blocks' straight into the caller's arrays.
  const int m = num_residuals();
  constexpr int kStackRows = 3;
  std::array<std::array<double, kStackRows * kNumPoseParameters>,
             kMaxInnerBlocks>
      stack_jacobians;
  std::array<std::vector<double>, kMaxInnerBlocks> heap_jacobians;
  std::array<double*, kMaxInnerBlocks> inner_jacobians{};
  for (int s = 0; s < num_split; ++s) {
    if (jacobians[s] == nullptr) continue;
    const int k = sources_[s].inner_block;
    if (sources_[s].joint < 0) {
      inner_jacobians[k] = jacobians[s];
    } else if (inner_jacobians[k] == nullptr) {
      if (m <= kStackRows) {
        inner_jacobians[k] = stack_jacobians[k].data();
      } else {
        heap_jacobians[k].resize(static_cast<size_t>(m) * kNumPoseParameters);
        inner_jacobians[k] = heap_jacobians[k].data();
      }
    }
  }
  if (!inner_->Evaluate(
          inner_parameters.data(), residuals, inner_jacobians.data())) {
    return false;
  }
  for (int s = 0; s < num_split; ++s) {
    const Source& source = sources_[s];
    if (jacobians[s] == nullptr || source.joint < 0) continue;
    const double* whole = inner_jacobians[source.inner_block];
    for (int r = 0; r < m; ++r) {
      std::copy_n(whole + r * kNumPoseParameters + 3 * source.joint,
                  3,
                  jacobians[s] + 3 * r);
    }
  }
  return true;
}

}  // namespace pina
