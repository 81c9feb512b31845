// Diffused skinning: the body model's skinning weights extended from its
// canonical surface into the canonical volume around it, as a voxel grid
// (SkinningWeightGrid, trilinear). Used as the prior of the skinning network
// for canonical points off the body (clothing), where nothing else says which
// bones should move them (FITE, SelfRecon and InstantAvatar use such a field
// in place of learned weights).
//
// The field is the harmonic extension of the surface weights: on the grid
// nodes of the canonical body's box grown by `margin`,
//   w = w_body(closest point)   at nodes inside the body or within half a
//                               cell of its surface (Dirichlet; barycentric
//                               blend of the closest triangle's vertex
//                               weights),
//   (L + h^2 / l^2) u = 0       at every other node,
// then w = u / sum_bones(u) at every node, where L is the 7-point graph
// Laplacian of the lattice of spacing h (the box faces are reflecting: zero
// normal derivative) and l the decay length. Each bone's weight is solved
// with the same matrix. Without screening (l = infinity) this is the discrete
// Laplace equation: smooth, in [0, 1] and summing to 1 at every node (the
// maximum principle), a blend of the body parts around a point weighted by
// how much of its surroundings they fill; but the harmonic measure decays
// slowly (~1/r), so that a large part far away still counts: the hem of a
// skirt beside the hips got 4-5 % of the hands' weights (the arms are out in
// the Da-pose). Screening makes the influence of a part decay as exp(-d / l)
// with its distance d: the parts within a few l of a point skin it. Either
// way the field changes smoothly between the legs, from one thigh to the
// other through the pelvis, rather than jumping where the closest point
// changes sides.
//
// Solver: Jacobi-preconditioned conjugate gradients on all 24 bones at once
// (matrix-free, multithreaded), coarse to fine: the box is solved on
// `num_levels` lattices whose spacing halves down to `cell_size`, each level
// starting from the trilinear interpolation of the coarser solution (the
// coarsest from the closest points' weights), so that the fine level only
// removes the interpolation's error.
#ifndef PINA_CERES_DEFORM_DIFFUSED_SKINNING_H_
#define PINA_CERES_DEFORM_DIFFUSED_SKINNING_H_

#include <Eigen/Core>
#include <array>
#include <vector>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/deform/canonical_skeleton.h"
#include "pina_ceres/deform/skinning_field.h"
#include "pina_ceres/geometry/triangle_mesh.h"

namespace pina {

struct DiffusedSkinningOptions {
  // Metres around the canonical body's bounding box (a skirt's hem is up to
  // ~12 cm from the canonical body, the correspondence search looks 10 cm out).
  double margin = 0.2;
  // l above, metres; 0 for the unscreened Laplace equation. 10 cm: the hem
  // of a skirt 7 cm outside the thighs gets their and the pelvis' weights
  // (diffused_skinning_test).
  double decay_length = 0.1;
  // Node spacing of the finest lattice, metres (the box is grown to a whole
  // number of coarsest cells).
  double cell_size = 0.025;
  // Lattices from coarse to fine (spacing cell_size * 2^(num_levels - 1)
  // down to cell_size), >= 1.
  int num_levels = 3;
  // Conjugate gradients per level until ||residual|| <= tolerance ||rhs||
  // (Frobenius norms over all bones) or max_iterations.
  double tolerance = 1e-6;
  int max_iterations = 2000;
  // Clothing far from the body hangs from further up the skeleton (a skirt
  // from the hips, not from each thigh): after the solve, a node at distance
  // d outside the body moves the fraction b = parent_blend x smoothstep(
  // parent_blend_start, parent_blend_end, d) of every bone's weight to the
  // bone's parent (the root keeps its own), w <- (1 - b) w + b P w. Between
  // the legs the thighs' weights then pass to the pelvis, so the two sides of
  // a skirt no longer follow one thigh each. 0: off.
  double parent_blend = 0.0;
  double parent_blend_start = 0.02;
  double parent_blend_end = 0.10;
  // The kinematic tree parent_blend follows (parents[0] = -1, parents[i] <
  // i). DiffuseBodySkinningWeights sets the poser's model's.
  std::array<int, kNumJoints> parents = kSmplParents;
};

// What the solve did, for logs and tests.
struct DiffusedSkinningStats {
  Eigen::Vector3i dims = Eigen::Vector3i::Zero();  // Finest lattice.
  int num_fixed_nodes = 0;                         // Finest lattice.
  std::vector<int> iterations;                     // Per level, coarse first.
  double relative_residual = 0.0;                  // Finest level, at the end.
  double seconds = 0.0;
};

// The harmonic extension of `vertex_weights` (V x 24, rows sum to 1) on the
// closed canonical mesh `canonical_body` (V vertices). InputError for
// mismatched sizes, an empty mesh or options out of range.
SkinningWeightGrid DiffuseSkinningWeights(
    const TriangleMesh& canonical_body,
    const Eigen::MatrixXd& vertex_weights,
    const DiffusedSkinningOptions& options = {},
    DiffusedSkinningStats* stats = nullptr);

// The same for the poser's body in `skeleton`'s canonical pose with the
// model's weights and kinematic tree (options.parents is overridden).
SkinningWeightGrid DiffuseBodySkinningWeights(
    const BodyPoser& poser,
    const CanonicalSkeleton& skeleton,
    const DiffusedSkinningOptions& options = {},
    DiffusedSkinningStats* stats = nullptr);

}  // namespace pina

#endif  // PINA_CERES_DEFORM_DIFFUSED_SKINNING_H_
