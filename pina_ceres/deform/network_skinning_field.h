// NetworkSkinningField: the skinning network (pina_ceres/field) at given
// weights as a SkinningField, so that the correspondence search, forward
// skinning and the implicit derivatives of deform/ run on the learned field.
#ifndef PINA_CERES_DEFORM_NETWORK_SKINNING_FIELD_H_
#define PINA_CERES_DEFORM_NETWORK_SKINNING_FIELD_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <memory>
#include <mutex>
#include <vector>

#include "pina_ceres/deform/forward_skinning.h"
#include "pina_ceres/deform/skinning_field.h"
#include "pina_ceres/field/skinning_network.h"

namespace pina {

class NetworkSkinningField : public SkinningField {
 public:
  // Keeps references to `network` (num_bones() must be 24) and to its
  // `parameters` (network.num_parameters() values); both must outlive the
  // field and the parameters must not change while it is in use. Cheap to
  // construct: make one per parameter vector.
  NetworkSkinningField(const SkinningNetwork& network,
                       const double* parameters);

  // Thread safe.
  void Evaluate(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                Eigen::MatrixXd* weights,
                Eigen::MatrixXd* gradients) const override;

  const SkinningNetwork& network() const { return network_; }
  const double* parameters() const { return parameters_; }

 private:
  const SkinningNetwork& network_;
  const double* parameters_;
};

// A voxel grid of the skinning network's weights (Fast-SNARF), resampled
// whenever the network's parameters change: the correspondence search runs on
// it (a trilinear lookup instead of a network pass per Broyden iteration) and
// the roots are then Newton-refined on the network itself, so the results are
// roots of the network's field with its exact derivatives. Shared by the terms
// of one avatar (DeformedAvatarModel::search_grid); thread safe.
//
// It also keeps the grid blended with the bones of the last few poses
// (Blended()): the terms of one frame share its pose, and blending the 65,536
// nodes cost as much as a frame's Broyden search (BENCHMARKS.md), so a frame
// is blended once per evaluation point instead of once per term and range.
class NetworkSkinningGridCache {
 public:
  // `box`: the canonical region searched (e.g. the canonical body box with a
  // margin; nothing outside it is found), non-empty; `dims` >= 2 per axis.
  explicit NetworkSkinningGridCache(
      const Eigen::AlignedBox3d& box,
      const Eigen::Vector3i& dims = SkinningWeightGrid::DefaultDims());

  // The grid of `network` at `parameters`: the cached one when the parameter
  // values are those of the last call, else freshly sampled.
  std::shared_ptr<const SkinningWeightGrid> Get(const SkinningNetwork& network,
                                                const double* parameters) const;

  // The grid of Get(network, parameters) blended with `bones`: the cached
  // blending when the grid is the same and the bones are equal to those of
  // one of the last kMaxBlendedPoses calls, else a fresh one (which replaces
  // the least recently used). Identical to BlendedGridSkinning(*Get(...),
  // bones).
  std::shared_ptr<const BlendedGridSkinning> Blended(
      const SkinningNetwork& network,
      const double* parameters,
      const BoneTransforms<double>& bones) const;

  // Poses whose blendings are kept: 4 MB each on the default grid. The terms
  // evaluate frame after frame, so the frame at hand is the last one blended.
  static constexpr int kMaxBlendedPoses = 4;

  const Eigen::AlignedBox3d& box() const { return box_; }
  const Eigen::Vector3i& dims() const { return dims_; }
  // Times the grid was (re)sampled.
  int num_samplings() const;
  // Times a grid was blended with bones (Blended() without a cached one).
  int num_blendings() const;

 private:
  // Get() with mutex_ held.
  const std::shared_ptr<const SkinningWeightGrid>& GetLocked(
      const SkinningNetwork& network, const double* parameters) const;

  Eigen::AlignedBox3d box_;
  Eigen::Vector3i dims_;
  mutable std::mutex mutex_;
  mutable std::vector<double> parameters_;
  mutable std::shared_ptr<const SkinningWeightGrid> grid_;
  mutable int num_samplings_ = 0;
  // Blendings of grid_, most recently used first.
  mutable std::vector<std::shared_ptr<const BlendedGridSkinning>> blended_;
  mutable int num_blendings_ = 0;
};

// The network's Jacobians (num_bones x 3N, dw/dx_c of point n in columns
// 3n .. 3n + 2) in SkinningField's gradient layout (72 x N, rows 3i .. 3i + 2
// of column n: grad w_i at point n).
void NetworkJacobiansToFieldGradients(const Eigen::MatrixXd& jacobians,
                                      Eigen::MatrixXd* gradients);

}  // namespace pina

#endif  // PINA_CERES_DEFORM_NETWORK_SKINNING_FIELD_H_
