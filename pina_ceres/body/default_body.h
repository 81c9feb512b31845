// The shipped default body: a procedurally generated, SMPL-compatible skinned
// body (same 24 joints, order and kinematic tree as SMPL) so that every tool
// runs without the licensed SMPL files. Built from a smooth union of tapered
// capsules and ellipsoids placed on a designed T-pose skeleton, extracted with
// marching tetrahedra, with designed skinning weights, a joint regressor and 10
// shape coefficients. The regressor reproduces the designed joints exactly and
// their designed motion under every shape coefficient to within about 1 mm, so
// shaped limbs rotate about the points they were built around. No coefficient
// folds the mesh (flips a triangle) at +-3.
#ifndef PINA_CERES_BODY_DEFAULT_BODY_H_
#define PINA_CERES_BODY_DEFAULT_BODY_H_

#include <array>

#include "pina_ceres/body/body_model.h"

namespace pina {

// Shape coefficients of the default body. Each is linear; beta = 1 is roughly
// one standard deviation of adult body variation:
//   0 height: uniform scale about the pelvis, +4% (about +7 cm of height).
//   1 leg_length: legs below the hips 3.5 cm longer (the knee moves half).
//   2 arm_length: arms beyond the shoulders 2.5 cm longer (the elbow moves
//     half).
//   3 torso_length: spine 3 cm longer (neck, head and arms move up rigidly).
//   4 shoulder_width: each shoulder 2 cm further out (the collar moves 30%,
//     the chest widens).
//   5 hip_width: each hip 1.5 cm further out; the legs move rigidly with the
//     hips, pelvis and crotch stretch smoothly about the midline and the outer
//     hips widen up to 20% more.
//   6 belly: torso girth +1.5 cm, more at the front of the belly.
//   7 arm_girth: upper arm radius +8 mm, forearm +5 mm.
//   8 leg_girth: thigh radius +12 mm, calf +7 mm (fading out towards the
//     crotch).
//   9 head_size: head scaled by +6% about the head joint.
inline constexpr int kNumDefaultBodyBetas = 10;
extern const std::array<const char*, kNumDefaultBodyBetas>
    kDefaultBodyBetaNames;

struct DefaultBodyOptions {
  // Lattice spacing of the iso-surface extraction; 2.8 cm gives about 9.8k
  // vertices.
  double voxel_size = 0.028;
  // Taubin smoothing iterations after extraction (removes marching-tetrahedra
  // facets).
  int smoothing_iterations = 6;
  // Smooth-union radius between body parts.
  double blend_radius = 0.03;
  // Adjacency smoothing iterations of the skinning weights (widens the joint
  // blend zones).
  int weight_smoothing_iterations = 10;
};

// The designed rest joints (zero pose, metres; y up, z forward, left = +x, like
// SMPL's neutral model). MakeDefaultBody()'s J_regressor reproduces them at
// betas = 0.
RestJoints DefaultBodyRestJoints();

// Builds the default body. posedirs stays empty: the default body has no pose
// blend shapes.
BodyModel MakeDefaultBody(const DefaultBodyOptions& options = {});

}  // namespace pina

#endif  // PINA_CERES_BODY_DEFAULT_BODY_H_
