// BodySkinningField: smooth canonical skinning weights derived from a body
// model's per-vertex weights, as a test field and as the first pretraining
// target of the skinning network.
//
// w(x) = (sum_v phi(|x - v|) W_v + lambda b(x)) / (sum_v phi(|x - v|) + lambda)
//
// phi is Wendland's C2 kernel with compact support `radius` (so only nearby
// vertices count and the field is C2), W_v the vertex weights (rows sum to 1)
// and b(x) a background softmax over the bones' weighted vertex centroids that
// takes over far from the body, where no vertex is within `radius`. The
// weights are C2 everywhere, non-negative and sum to 1. (Nearest-vertex or
// k-nearest blends would jump where the neighbour set changes.)
#ifndef PINA_CERES_DEFORM_BODY_SKINNING_FIELD_H_
#define PINA_CERES_DEFORM_BODY_SKINNING_FIELD_H_

#include <Eigen/Core>
#include <vector>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/deform/canonical_skeleton.h"
#include "pina_ceres/deform/skinning_field.h"

namespace pina {

struct BodySkinningFieldOptions {
  // Kernel support. A few vertex spacings (2.8 cm for the default body) so the
  // blend is smooth, small enough not to mix body parts that are apart in the
  // canonical pose.
  double radius = 0.08;
  // lambda: the background's weight relative to the kernel sum (which is ~3-10
  // on the surface).
  double background_weight = 1e-3;
  // Width of the background softmax around the bone centroids.
  double background_sigma = 0.15;
  // Vertex weights below this are dropped (and the rest renormalised):
  // SMPL-like weights are sparse, and short lists make the field cheap.
  double min_vertex_weight = 1e-4;
};

class BodySkinningField : public SkinningField {
 public:
  // canonical_vertices: V x 3; vertex_weights: V x 24, rows sum to 1.
  BodySkinningField(const Eigen::MatrixXd& canonical_vertices,
                    const Eigen::MatrixXd& vertex_weights,
                    const BodySkinningFieldOptions& options = {});
  // The poser's body in `skeleton`'s canonical pose, with the model's weights.
  static BodySkinningField FromBody(
      const BodyPoser& poser,
      const CanonicalSkeleton& skeleton,
      const BodySkinningFieldOptions& options = {});

  void Evaluate(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                Eigen::MatrixXd* weights,
                Eigen::MatrixXd* gradients) const override;

  const BodySkinningFieldOptions& options() const { return options_; }
  // Weighted vertex centroid of each bone (the background's centres).
  const Eigen::Matrix<double, 3, kNumJoints>& bone_centroids() const {
    return bone_centroids_;
  }

 private:
  BodySkinningFieldOptions options_;
  Eigen::Matrix<double, 3, kNumJoints> bone_centroids_;
  Eigen::Matrix<double, kNumJoints, 1> background_logits_;
  // Uniform hash grid of cell size `radius` over the vertices' box.
  Eigen::Vector3d cell_origin_;
  Eigen::Vector3i cell_dims_;
  std::vector<int> cell_start_;  // num_cells + 1 offsets into the arrays below.
  Eigen::Matrix3Xd sorted_vertices_;  // Vertices in cell order.
  std::vector<int> weight_start_;     // Sparse weights of sorted vertex s:
  std::vector<int> weight_bone_;  //   [weight_start_[s], weight_start_[s + 1]).
  std::vector<double> weight_value_;
};

}  // namespace pina

#endif  // PINA_CERES_DEFORM_BODY_SKINNING_FIELD_H_
