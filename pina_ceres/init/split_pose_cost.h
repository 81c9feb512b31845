// SplitPoseCost: presents a cost function over whole-body pose blocks
// (kNumPoseParameters values, SMPL axis-angle) to Ceres as one over the
// pose's per-joint blocks (3 values each), keeping only the joints the
// residual depends on. Ceres' sparse normal equations multiply the Jacobian
// block by block, so a body point that moves with a chain of a few joints
// costs (chain + translation + betas)^2 instead of kFitParameters^2 per
// residual; in a many-frame joint fit that product dominates the solve.
//
// The split blocks live inside the caller's pose arrays (pose + 3 j), so the
// arrays keep their layout and an EvaluationCallback that reads them whole
// (BodyStateCache) still sees the evaluation point. Joints left out must not
// change the residual: the inner cost receives their values from the pose
// array itself.
#ifndef PINA_CERES_INIT_SPLIT_POSE_COST_H_
#define PINA_CERES_INIT_SPLIT_POSE_COST_H_

#include <ceres/cost_function.h>

#include <cstdint>
#include <memory>
#include <vector>

#include "pina_ceres/body/skeleton.h"

namespace pina {

// Bit j set: joint j. All joints of the skeleton.
inline constexpr uint32_t kAllJoints = (1u << kNumJoints) - 1;

class SplitPoseCost : public ceres::CostFunction {
 public:
  // `inner`'s parameter blocks (at most 4) are `blocks`; `joints[k]` != 0 marks
  // blocks[k] as a whole pose (kNumPoseParameters values) of which the joints
  // with their bit set are presented as blocks. Takes ownership of `inner`.
  SplitPoseCost(ceres::CostFunction* inner,
                const std::vector<double*>& blocks,
                const std::vector<uint32_t>& joints);

  // The blocks to give Problem::AddResidualBlock with this cost.
  const std::vector<double*>& parameter_blocks() const { return split_; }

  bool Evaluate(double const* const* parameters,
                double* residuals,
                double** jacobians) const override;

 private:
  static constexpr int kMaxInnerBlocks = 4;
  struct Source {
    int inner_block = 0;
    int joint = -1;  // -1: the whole inner block (not a pose).
  };
  std::unique_ptr<ceres::CostFunction> inner_;
  std::vector<double*> inner_blocks_;
  std::vector<bool> is_pose_;
  std::vector<double*> split_;
  std::vector<Source> sources_;  // Per split block.
};

}  // namespace pina

#endif  // PINA_CERES_INIT_SPLIT_POSE_COST_H_
