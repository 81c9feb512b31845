// Stage 1 of PINA's protocol: pretraining the shape and skinning networks in
// canonical space on the proxy body (the body model in the canonical pose), so
// that the joint optimisation of stage 2 starts from a body-shaped SDF and
// body-like skinning weights.
//
// Terms (cost_functions/canonical_terms.h), all in canonical space:
//   sdf       f_sdf(x) - SDF_body(x) at near-surface samples (surface + N(0,
//   sigma)) and
//             uniform samples in the padded body box;
//   eikonal   |grad f_sdf| - 1 at jittered surface points;
//   skinning  w(x) - w_body(x) at surface samples (body weights interpolated);
//   bones     one-hot weights along the bones (SNARF's bootstrap), weight 10.
// The shape and skinning networks share no weights, so they are two separate
// problems, each solved in full batch with ceres::GradientProblemSolver
// (L-BFGS): one L-BFGS over both would mix curvature estimates of two
// unrelated, differently scaled problems.
#ifndef PINA_CERES_FIT_PRETRAIN_H_
#define PINA_CERES_FIT_PRETRAIN_H_

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/fit/avatar.h"
#include "pina_ceres/geometry/triangle_mesh.h"

namespace pina {

struct PretrainOptions {
  int num_near_surface_points = 8000;
  double near_surface_sigma =
      0.01;  // Metres (IMPLEMENTATION_NOTES: N(0, 1 cm)).
  int num_uniform_points = 2000;
  double box_padding = 0.1;  // Metres around the canonical body's bounding box.
  int num_eikonal_points = 4000;
  double eikonal_sigma = 0.05;
  int num_skinning_points = 4000;
  int bone_points_per_bone = 3;
  double sdf_weight = 1.0;
  double eikonal_weight = 0.1;
  double skinning_weight = 1.0;
  double bone_weight = 10.0;
  // L-BFGS limits per problem, whichever comes first; the time limit is shared,
  // the skinning problem (first) gets `skinning_time_fraction` of it.
  int max_iterations = 5000;
  double time_limit_seconds = 60.0;
  double skinning_time_fraction = 0.25;
  // Held-out points for the reported errors.
  int num_evaluation_points = 4000;
  uint64_t seed = 1;
};

// One row per L-BFGS iteration (for logs and the losses CSV).
struct PretrainIteration {
  std::string problem;  // "skinning" or "shape".
  int iteration = 0;
  double seconds = 0.0;
  double cost = 0.0;
  double gradient_norm = 0.0;
};

// Errors against the proxy body on held-out points.
struct PretrainErrors {
  double near_surface_sdf_rms =
      0.0;  // Metres, surface + N(0, near_surface_sigma).
  double skinning_l1 =
      0.0;  // Mean over surface points of sum_b |w_b - w_body,b|.
};

struct PretrainResult {
  Avatar avatar;
  PretrainErrors initial_errors;
  PretrainErrors final_errors;
  std::vector<PretrainIteration> iterations;
  std::string solver_report;  // Ceres' brief reports of both problems.
};

// The body in the avatar's canonical pose (translation 0), the proxy of
// canonical space.
TriangleMesh CanonicalBodyMesh(const BodyModel& body,
                               const Eigen::VectorXd& betas,
                               const PoseVector& canonical_pose);

// Pretrains `initial` (its options, body_model, betas and canonical pose;
// weights are initialised when empty: geometric init for the shape, small
// logits for the skinning) against `body`. `progress`, when set, is called
// after every iteration.
PretrainResult PretrainAvatar(
    const BodyModel& body,
    const Avatar& initial,
    const PretrainOptions& options,
    const std::function<void(const PretrainIteration&)>& progress = {});

// Errors of `avatar` against `body` on `num_points` held-out points.
PretrainErrors EvaluatePretraining(const BodyModel& body,
                                   const Avatar& avatar,
                                   int num_points,
                                   double near_surface_sigma,
                                   uint64_t seed);

// The zero level set of the avatar's shape network in canonical space (at the
// canonical pose's conditioning), on a grid of `resolution` samples along the
// longest side of the box [min_corner, max_corner], largest component kept.
TriangleMesh ExtractCanonicalMesh(const Avatar& avatar,
                                  const Eigen::Vector3d& min_corner,
                                  const Eigen::Vector3d& max_corner,
                                  int resolution);

// The shape network's SDF at canonical points (3 x N), conditioned on `pose`,
// batched and multithreaded.
Eigen::VectorXd EvaluateAvatarSdf(const Avatar& avatar,
                                  const Eigen::Matrix3Xd& points,
                                  const PoseVector& pose);

}  // namespace pina

#endif  // PINA_CERES_FIT_PRETRAIN_H_
