// Shape beyond the shape coefficients: a per-subject body fitted once per
// sequence after the pose fit (init/body_fitter.h), and the personalised
// BodyModel the rest of the pipeline uses as its proxy body.
//
// The betas of a body model only reach the proportions its shape space was
// built with. The personal shape adds, at the fitted betas,
//   * bone-length scales: one per bone (or per left/right pair of bones),
//     which move the rest joints and stretch the body parts along their bones
//     (init/personal_shape_residuals.h has the exact parametrisation), and
//   * a rest-space offset per vertex along its rest normal, kept smooth by
//     the mesh Laplacian and small by a magnitude term, for soft-tissue shape
//     (a belly, a bottom).
// It is fitted to the usable frames with their fitted poses held fixed (up to
// max_frames of them spread over the sequence): every observed point to the
// closest point of the posed personalised body, and the body's visible
// vertices to their nearest observed points, correspondences refreshed in an
// outer loop.
//
// Clothing: the observation may be of a clothed person, and the body must not
// grow into a skirt or a jacket. The data terms are asymmetric, as in pose
// initialisation's clothing-aware iterations: observed points inside the
// posed body (the body pokes out in front of the observation) pull with full
// weight; points outside the body pull with outside_weight under a Cauchy
// loss of outside_robust_scale and not at all beyond clothing_margin, so the
// noise-level gaps of a naked subject are closed and the pull of a garment
// fades. Only body points the camera sees may be pulled: vertices facing the
// camera and not behind the body's own rendered depth
// (init/body_visibility.h), and not hidden behind an observed surface in
// front of them along their camera ray (loose clothing, an occluder). The
// offsets are bounded (max_outward_offset): correspondences are refreshed
// every outer iteration, and without a bound a body part touching loose
// clothing (a hand against a skirt) creeps into it. Whole-surface
// observations (FrameObservation::whole_surface: scans) have no camera: every
// body vertex may be pulled.
//
// What depth cannot separate, the fit does not either: a tight waistband or
// hair within a centimetre or two of the body is taken for body (measured on
// personal_shape_test's skirt: the hips grow by up to 1.2 cm, the head by up
// to the 2 cm bound), and a belly is recovered only in part (a 2.5 cm bump:
// mean error 15 -> 7 mm), since observations outside the body pull weakly.
//
// The personalised body (PersonalizedBody) is a complete BodyModel whose
// template IS the subject at the fitted betas: use it with betas = 0 (a
// poses file written for the original body carries the original betas, which
// would then be applied twice). Its shape directions, pose blend shapes,
// skinning weights, faces and kinematic tree are the original ones; its joint
// regressor is corrected so that it regresses exactly the rest joints of the
// fit from the new template (RefitJointRegressor). It round-trips through
// WriteBodyModel / ReadBodyModel, so pina_fit can take it as --body_model.
#ifndef PINA_CERES_INIT_PERSONAL_SHAPE_H_
#define PINA_CERES_INIT_PERSONAL_SHAPE_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/geometry/camera.h"
#include "pina_ceres/init/body_fitter.h"
#include "pina_ceres/init/body_visibility.h"
#include "pina_ceres/init/frame_observation.h"

namespace pina {

struct PersonalShapeOptions {
  // Frames and samples.
  int max_frames = 12;  // Usable frames, spread evenly over the sequence.
  // Observed points per frame (the first ones: a frame's points are a random
  // draw, FrameObservation).
  int max_points = 1000;
  int max_visible_vertices = 800;  // Body-to-observation samples per frame.
  int visibility_render_width = 320;
  double occlusion_tolerance = 0.02;    // Metres behind the rendered depth.
  double max_neighbor_distance = 0.15;  // Body-to-observation search radius.
  // Visible vertices the observed surface hides (it lies more than
  // evidence.depth_tolerance in front along the camera ray) are not pulled.
  EvidenceOptions evidence;

  // Data terms: per frame the mean over its pairs, then the mean over the
  // frames (squared metres).
  double point_to_surface_weight = 1.0;
  double body_to_observation_weight = 0.5;
  double robust_scale = 0.02;  // Cauchy scale inside the body, metres.
  // Outside the body: residual times outside_weight, Cauchy scale
  // outside_robust_scale (of the weighted residual), left out beyond
  // clothing_margin (metres along the body's normal).
  double outside_weight = 0.4;
  double outside_robust_scale = 0.006;
  double clothing_margin = 0.03;
  // False (a naked or skin-tight subject, BodyFitOptions::clothing_aware):
  // points outside the body pull as those inside (weight 1, robust_scale, no
  // margin). The asymmetric weights would otherwise shrink the body: on the
  // naked walk the personal body's fit rms went from 5.5 to 7.0 mm with them.
  bool clothing_aware = true;

  // Regularisers.
  double bone_scale_prior_weight = 1e-4;  // Sum of (s - 1)^2.
  // Mean over the vertices of (L h)^2 (uniform Laplacian) and of h^2, h the
  // offsets' heights along the rest normals.
  double offset_smoothness_weight = 200.0;
  double offset_magnitude_weight = 0.15;
  // Bounds of the offsets along the outward rest normal (metres; see the
  // top of the file).
  double max_outward_offset = 0.02;
  double max_inward_offset = 0.04;
  double min_bone_scale = 0.7;
  double max_bone_scale = 1.4;
  bool symmetric_bone_scales = true;  // Left and right bones share a scale.
  bool fit_bone_scales = true;
  bool fit_offsets = true;

  // Schedule: correspondence refreshes, Levenberg-Marquardt iterations each.
  // Growth beyond clothing_margin (a limb longer by more than the margin)
  // needs several refreshes; whole-surface observations need more (8 x 3 for
  // legs 8 cm longer in personal_shape_test, against 6 x 2 for depth).
  int outer_iterations = 6;
  int inner_iterations = 2;
  // The fit error: RMS over this fraction of the closest observed points.
  double fit_error_fraction = 0.9;
  int num_threads = 0;  // Ceres threads; 0: NumThreads().
  bool verbose = false;
};

struct PersonalShape {
  // Per joint (SMPL order) the length scale of its bone (parent -> joint) at
  // the fitted betas; joint 0 (the root, no bone) is 1.
  Eigen::VectorXd bone_scales;
  // (V, 3): rest-space offset of every vertex, added after the bone scaling
  // (FitPersonalShape fits them along the rest normals of the shaped body;
  // PersonalRestVertices takes any).
  Eigen::MatrixXd vertex_offsets;
  // Fit error (metres; FitRms-like: signed distance of the observed points to
  // the posed body, distances outside the body capped at clothing_margin) over
  // the frames used, of the betas-only body and of the personalised one.
  double rms_before = 0;
  double rms_after = 0;
  std::vector<int> frames_used;
  double seconds = 0;
};

// The identity personal shape of `body` (scales 1, offsets 0).
PersonalShape IdentityPersonalShape(const BodyModel& body);

// Fits the personal shape. `frames`, `poses` and `use` have one entry per
// frame; frames with use[f] false or without points are skipped. `betas`: the
// shape coefficients of the pose fit. With no usable frame the identity shape
// is returned (and a warning logged).
PersonalShape FitPersonalShape(const BodyModel& body,
                               const Eigen::VectorXd& betas,
                               const std::vector<FrameObservation>& frames,
                               const std::vector<FramePose>& poses,
                               const std::vector<bool>& use,
                               const CameraIntrinsics& camera,
                               const Eigen::Isometry3d& cam_from_world,
                               const PersonalShapeOptions& options = {});

// The personalised rest joints and vertices (V, 3) of `shape` at `betas`.
RestJoints PersonalRestJoints(const BodyModel& body,
                              const Eigen::VectorXd& betas,
                              const PersonalShape& shape);
Eigen::MatrixXd PersonalRestVertices(const BodyModel& body,
                                     const Eigen::VectorXd& betas,
                                     const PersonalShape& shape);

// The personalised body: `body` with v_template = PersonalRestVertices (so
// betas = 0 is the subject; shapedirs apply on top of it) and the joint
// regressor refitted to regress PersonalRestJoints from it; every other array
// is kept.
BodyModel PersonalizedBody(const BodyModel& body,
                           const Eigen::VectorXd& betas,
                           const PersonalShape& shape);

// The smallest change to each row of `j_regressor` (24, V) — on the row's own
// support, weighted by its entries, keeping the row's sum — after which it
// regresses `joints` from `vertices` (V, 3) exactly. A row whose support
// cannot (fewer than 4 affinely independent vertices) moves to the 32
// vertices nearest its target joint.
Eigen::MatrixXd RefitJointRegressor(const Eigen::MatrixXd& j_regressor,
                                    const Eigen::MatrixXd& vertices,
                                    const RestJoints& joints);

}  // namespace pina

#endif  // PINA_CERES_INIT_PERSONAL_SHAPE_H_
