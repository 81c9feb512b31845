#include "pina_ceres/deform/network_skinning_field.h"

#include <glog/logging.h>

#include <algorithm>

#include "pina_ceres/util/error.h"

namespace pina {

NetworkSkinningField::NetworkSkinningField(const SkinningNetwork& network,
                                           const double* parameters)
    : network_(network), parameters_(parameters) {
  CHECK_EQ(network.num_bones(), kNumJoints)
      << "a SkinningField has one weight per SMPL joint";
  CHECK(parameters != nullptr);
}

void NetworkSkinningField::Evaluate(
    const Eigen::Ref<const Eigen::Matrix3Xd>& points,
    Eigen::MatrixXd* weights,
    Eigen::MatrixXd* gradients) const {
  CHECK(weights != nullptr);
  if (points.cols() == 0) {
    weights->resize(kNumJoints, 0);
    if (gradients != nullptr) gradients->resize(kNumWeightGradientRows, 0);
    return;
  }
  // The network takes dynamic matrices; a copy of 3 x N is negligible next to
  // the pass itself.
  const Eigen::MatrixXd x = points;
  // No workspace: nothing follows backwards, and the pass without one reuses
  // its buffers (mlp.h).
  if (gradients == nullptr) {
    network_.Weights(parameters_, x, weights, nullptr);
    return;
  }
  Eigen::MatrixXd jacobians;
  network_.WeightsAndJacobians(parameters_, x, weights, &jacobians, nullptr);
  NetworkJacobiansToFieldGradients(jacobians, gradients);
}

NetworkSkinningGridCache::NetworkSkinningGridCache(
    const Eigen::AlignedBox3d& box, const Eigen::Vector3i& dims)
    : box_(box), dims_(dims) {
  PINA_INPUT_CHECK(!box.isEmpty(), "skinning search grid: empty box");
  PINA_INPUT_CHECK((dims.array() >= 2).all(),
                   "skinning search grid: need >= 2 nodes per axis, got ",
                   dims.transpose());
}

std::shared_ptr<const SkinningWeightGrid> NetworkSkinningGridCache::Get(
    const SkinningNetwork& network, const double* parameters) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return GetLocked(network, parameters);
}

const std::shared_ptr<const SkinningWeightGrid>&
NetworkSkinningGridCache::GetLocked(const SkinningNetwork& network,
                                    const double* parameters) const {
  const int n = network.num_parameters();
  if (grid_ != nullptr && static_cast<int>(parameters_.size()) == n &&
      std::equal(parameters, parameters + n, parameters_.begin())) {
    return grid_;
  }
  const NetworkSkinningField field(network, parameters);
  grid_ = std::make_shared<const SkinningWeightGrid>(
      SkinningWeightGrid::Sample(field, box_, dims_));
  parameters_.assign(parameters, parameters + n);
  ++num_samplings_;
  blended_.clear();  // Blendings of the previous grid.
  return grid_;
}

std::shared_ptr<const BlendedGridSkinning> NetworkSkinningGridCache::Blended(
    const SkinningNetwork& network,
    const double* parameters,
    const BoneTransforms<double>& bones) const {
  // Held while blending too: concurrent callers of one frame wait for its
  // blending rather than each doing it (the blending itself is parallel).
  std::lock_guard<std::mutex> lock(mutex_);
  const std::shared_ptr<const SkinningWeightGrid>& grid =
      GetLocked(network, parameters);
  const auto same_bones =
      [&](const std::shared_ptr<const BlendedGridSkinning>& blended) {
        return blended->bones() == bones;
      };
  auto found = std::find_if(blended_.begin(), blended_.end(), same_bones);
  if (found == blended_.end()) {
    if (static_cast<int>(blended_.size()) == kMaxBlendedPoses) {
      blended_.pop_back();
    }
    blended_.push_back(
        std::make_shared<const BlendedGridSkinning>(*grid, bones));
    ++num_blendings_;
    found = blended_.end() - 1;
  }
  std::rotate(blended_.begin(), found, found + 1);  // Now the most recent.
  return blended_.front();
}

int NetworkSkinningGridCache::num_samplings() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return num_samplings_;
}

int NetworkSkinningGridCache::num_blendings() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return num_blendings_;
}

void NetworkJacobiansToFieldGradients(const Eigen::MatrixXd& jacobians,
                                      Eigen::MatrixXd* gradients) {
  CHECK_EQ(jacobians.rows(), kNumJoints);
  CHECK_EQ(jacobians.cols() % 3, 0);
  const Eigen::Index n = jacobians.cols() / 3;
  gradients->resize(kNumWeightGradientRows, n);
  for (Eigen::Index p = 0; p < n; ++p) {
    // The 24 x 3 block of point p, transposed, is the 3 x 24 matrix whose
    // column-major memory is the field's gradient column.
    Eigen::Map<Eigen::Matrix<double, 3, kNumJoints>>(gradients->col(p).data()) =
        jacobians.middleCols<3>(3 * p).transpose();
  }
}

}  // namespace pina
