// Body variation for synthetic subjects beyond a model's own shape space:
// random shape coefficients, and bodies whose legs, arms, torso or head are
// longer or shorter than any shape coefficient makes them (other bone
// lengths), as test cases for pose initialisation.
//
// ScaleBodyProportions returns a new BodyModel (any SMPL-layout model with the
// SMPL kinematic tree) whose kinematic chains are scaled:
//   legs:  hip -> knee -> ankle (thigh and shin; the feet keep their size),
//   arms:  shoulder -> elbow -> wrist (upper and lower arm; hands kept),
//   torso: pelvis -> spine1 -> spine2 -> spine3 -> neck, stretched along the
//          spine (the hips and collars, children of the stretched bones, move
//          with the stretch along the spine, not sideways),
//   head:  the head bone scaled in all directions about the head joint.
// Each scaled bone i gets the linear map M_i = I + (s - 1) a_i a_i^T (a_i: the
// unit direction from joint i to its chain child in the template; the head:
// s I), every other bone M_i = I. Joints are placed down the tree,
//   j'_root = j_root,  j'_k = j'_parent + M_parent (j_k - j_parent),
// and every vertex moves with the bones it is skinned to,
//   v' = sum_i w_vi (j'_i + M_i (v - j_i)),
// which is linear blend skinning with stretch transforms: at a joint the
// parent's and the child's maps agree, so the surface stays attached and as
// smooth as its skinning weights, and the limbs keep their girth. The map is
// linear in the vertices (the joints are regressed from them), so it is applied
// to the template and to every shape direction alike: the scaled model with
// shape coefficients b is exactly the scaled shaped body. Pose blend shapes
// (offsets in the rest pose) get the per-vertex linear part sum_i w_vi M_i.
// Skinning weights, faces and J_regressor are kept: the regressor is a local
// average around each joint, so it regresses the scaled joints to within a
// few millimetres (body_proportions_test measures it).
#ifndef PINA_CERES_SYNTH_BODY_PROPORTIONS_H_
#define PINA_CERES_SYNTH_BODY_PROPORTIONS_H_

#include <Eigen/Core>
#include <cstdint>

#include "pina_ceres/body/body_model.h"

namespace pina {

struct BodyProportions {
  double leg_scale = 1.0;
  double arm_scale = 1.0;
  double torso_scale = 1.0;
  double head_scale = 1.0;
  // Shift the scaled body vertically so that its lowest rest vertex (the
  // soles) stays at the original height: longer legs stand on the same floor.
  bool keep_floor = true;

  bool IsIdentity() const {
    return leg_scale == 1.0 && arm_scale == 1.0 && torso_scale == 1.0 &&
           head_scale == 1.0;
  }
};

// The body with scaled chains (see above). Throws InputError for a scale
// outside [0.5, 2] or a model without the SMPL kinematic tree. The result's
// `source` names the scales.
BodyModel ScaleBodyProportions(const BodyModel& body,
                               const BodyProportions& proportions);

// The rest joints the scaled model is built around, for the shape
// coefficients `betas` of `body` (the original model): the chain placement
// above applied to ComputeRestJoints(body, betas), plus the floor shift. The
// scaled model's own regressed joints, ComputeRestJoints(scaled, betas), match
// them to within a few millimetres.
RestJoints ScaledRestJoints(const BodyModel& body,
                            const BodyProportions& proportions,
                            const Eigen::VectorXd& betas);

// `num_betas` shape coefficients drawn independently and uniformly from
// [-amplitude, amplitude], deterministic for a seed on every platform: the
// 53 high bits of each std::mt19937_64 output (whose sequence the C++ standard
// fixes) make a double u in [0, 1), and beta = amplitude (2u - 1).
Eigen::VectorXd RandomBetas(int num_betas, double amplitude, uint64_t seed);

}  // namespace pina

#endif  // PINA_CERES_SYNTH_BODY_PROPORTIONS_H_
