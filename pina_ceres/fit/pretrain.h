// Stage 1 of PINA's protocol: pretraining the shape and skinning networks in
// canonical space on the proxy body (the body model in the canonical pose), so
// that the joint optimisation of stage 2 starts from a body-shaped SDF and
// body-like skinning weights.
//
// Terms, all in canonical space (cost_functions/canonical_terms.h, and
// SkinningKlTerm below):
//   sdf       f_sdf(x) - SDF_body(x) at near-surface samples (surface +
//             N(0, sigma)) and uniform samples in the padded body box;
//   eikonal   |grad f_sdf| - 1 at jittered surface points (off by default);
//   skinning  KL(w_body(x) || w(x)) at surface samples (body weights
//             interpolated), or |w(x) - w_body(x)|^2;
//   bones     the same with one-hot targets at points along the bones
//             (SNARF's bootstrap).
// The shape and skinning networks share no weights, so they are two separate
// problems, each solved in full batch with ceres::GradientProblemSolver
// (L-BFGS): one L-BFGS over both would mix curvature estimates of two
// unrelated, differently scaled problems. Being independent, they run at the
// same time on two threads.
//
// Defaults are chosen by measurement on the default body (BENCHMARKS.md,
// bench/pretrain_bench.cc): 2-core Xeon, 60 s, shape network 96 x 4 and
// skinning network 64 x 3 reach ~1.2 mm near-surface SDF RMS and ~0.015
// skinning L1.
#ifndef PINA_CERES_FIT_PRETRAIN_H_
#define PINA_CERES_FIT_PRETRAIN_H_

#include <ceres/gradient_problem_solver.h>
#include <ceres/types.h>

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "cost_functions/canonical_terms.h"  // CanonicalTerm.
#include "cost_functions/residual_term.h"
#include "pina_ceres/body/body_model.h"
#include "pina_ceres/field/skinning_network.h"
#include "pina_ceres/fit/avatar.h"
#include "pina_ceres/geometry/iso_surface.h"
#include "pina_ceres/geometry/triangle_mesh.h"

namespace pina {

// How the skinning network's weights w are compared with their targets t (the
// body's weights at surface points, one-hot weights at bone points).
enum class PretrainSkinningLoss {
  // |w - t|^2 (SkinningWeightTerm). Measured: points whose softmax saturated
  // on a wrong bone get almost no gradient (~ w (1 - w)) and stay wrong; with
  // 64 x 3, 1500 L-BFGS iterations left ~9% of the surface on a wrong bone
  // (skinning L1 ~0.2).
  kSquared,
  // KL(t || w) (SkinningKlTerm): gradient w - t on the scaled logits, which
  // never vanishes; same set-up: skinning L1 0.017-0.024.
  kKlDivergence,
};

// r_s = weight sqrt(2 KL(t_s || w(x_s))) for the skinning network's weights w
// (softmax of the scaled logits) and target distributions t_s (columns sum to
// 1); cost 1/2 r^2 = weight^2 KL, 0 at a perfect fit. Its gradient with
// respect to the scaled logits of sample s is weight^2 (w_s - t_s).
class SkinningKlTerm : public CanonicalTerm<SkinningKlTerm, SkinningNetwork> {
 public:
  SkinningKlTerm(const SkinningNetwork* network,
                 Eigen::Matrix3Xd points,
                 Eigen::MatrixXd target_weights,  // num_bones x N.
                 double weight);

  int residuals_per_sample() const override { return 1; }

 private:
  friend class FusedResidualTerm<SkinningKlTerm>;
  bool Run(double const* const* parameters, const SampleRange& range) const;

  Eigen::MatrixXd target_;
  Eigen::VectorXd entropy_;  // H(t_s), so that r = 0 at a perfect fit.
};

// The Ceres line-search minimiser of one problem
// (ceres::GradientProblemSolver::Options).
struct PretrainSolverOptions {
  ceres::LineSearchDirectionType line_search_direction = ceres::LBFGS;
  ceres::LineSearchType line_search_type = ceres::WOLFE;
  ceres::NonlinearConjugateGradientType nonlinear_conjugate_gradient_type =
      ceres::POLAK_RIBIERE;
  int max_lbfgs_rank = 20;
  bool use_approximate_eigenvalue_bfgs_scaling = false;
};

// Copies `solver` into Ceres' options.
void ApplySolverOptions(const PretrainSolverOptions& solver,
                        ceres::GradientProblemSolver::Options* options);

// Defaults by measurement (BENCHMARKS.md "Stage-1 pretraining"; one thread
// per network, 45-60 s, shape network 96-128 x 4, skinning network 64 x 3).
struct PretrainOptions {
  // 4000 + 1000 SDF samples: 1.45 mm near-surface RMS where 8000 + 2000 gave
  // 1.85 mm (half the iterations) and 2000 + 500 1.6 mm (overfitting).
  int num_near_surface_points = 4000;
  double near_surface_sigma =
      0.01;  // Metres (IMPLEMENTATION_NOTES: N(0, 1 cm)).
  int num_uniform_points = 1000;
  double box_padding = 0.1;  // Metres around the canonical body's bounding box.
  // The Eikonal term is off: the SDF targets already pin the field down near
  // the surface and in the box, and the term's double-backward pass costs
  // ~3 SDF samples per point. Measured: 500 points, 2.1 mm instead of 1.45 mm;
  // 4000 points (weight 0.1), 4.4 mm instead of 2.3 mm. Stage 2 has its own.
  int num_eikonal_points = 0;
  double eikonal_sigma = 0.05;
  int num_skinning_points = 4000;
  // One-hot targets at the bone midpoints only, weight 1: the points next to
  // the joints, where the body's surface weights are blends of ~0.5, pull
  // against those weights. Measured (KL loss, 1500 iterations), skinning L1:
  // no bone term 0.017; 1 point per bone, weight 1: 0.019; 3 points, weight
  // 1: 0.024; weight 3: 0.037; weight 10 (SNARF's): 0.060.
  int bone_points_per_bone = 1;
  double sdf_weight = 1.0;
  double eikonal_weight = 0.1;
  double skinning_weight = 1.0;
  double bone_weight = 1.0;
  PretrainSkinningLoss skinning_loss = PretrainSkinningLoss::kKlDivergence;
  // Limits per problem, whichever comes first. The time limit covers the whole
  // call except the final evaluation: sampling and targets, then the solves.
  int max_iterations = 5000;
  double time_limit_seconds = 60.0;
  // With at least 2 threads (NumThreads()), the two problems are solved at the
  // same time, one thread each, each with the whole time limit. Otherwise one
  // after the other, the skinning problem (first) with
  // `skinning_time_fraction` of the time left. Concurrent is the default: in
  // development runs the small skinning network iterated several times slower
  // on 2 threads than on 1 (fork/join costs more than its products).
  bool concurrent_solves = true;
  double skinning_time_fraction = 0.25;
  // L-BFGS with the s'y / y'y initial Hessian scaling for the skinning network
  // and without (identity) for the shape network: BENCHMARKS.md, "Stage-1
  // pretraining" (60 s: skinning L1 0.018 scaled vs 0.027 unscaled, SDF RMS
  // neutral; nonlinear conjugate gradients miss both targets).
  PretrainSolverOptions skinning_solver{
      ceres::LBFGS,
      ceres::WOLFE,
      ceres::POLAK_RIBIERE,
      /*max_lbfgs_rank=*/20,
      /*use_approximate_eigenvalue_bfgs_scaling=*/true};
  PretrainSolverOptions shape_solver;
  // Shape network start: IGR's random geometric initialisation, or the
  // deterministic spherical quadrature (GeometricInit in field/mlp.h).
  bool spherical_quadrature_init = false;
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

// Work of one problem's solve (from Ceres' summary).
struct PretrainSolveStats {
  std::string problem;
  int iterations = 0;
  int cost_evaluations = 0;
  int gradient_evaluations = 0;
  double seconds = 0.0;
  double evaluation_seconds = 0.0;  // Cost and gradient evaluations.
  double initial_cost = 0.0;
  double final_cost = 0.0;
};

struct PretrainResult {
  Avatar avatar;
  PretrainErrors initial_errors;
  PretrainErrors final_errors;
  std::vector<PretrainIteration> iterations;
  std::string solver_report;  // Ceres' brief reports of both problems.
  std::vector<PretrainSolveStats> solves;  // Skinning, then shape.
};

// The network layout chosen by measurement (BENCHMARKS.md "Stage-1
// pretraining"; the defaults of pina_pretrain's flags and pina_fit's stage 1):
// shape network 4 x 96 with the
// input again at layer 2 and 6 encoding frequencies, skinning network 3 x 64;
// no weights, mean shape, default body.
Avatar DefaultAvatarLayout();

// The body in the avatar's canonical pose (translation 0), the proxy of
// canonical space.
TriangleMesh CanonicalBodyMesh(const BodyModel& body,
                               const Eigen::VectorXd& betas,
                               const PoseVector& canonical_pose);

// Pretrains `initial` (its options, body_model, betas and canonical pose;
// weights are initialised when empty: geometric init for the shape, small
// logits for the skinning) against `body`. `progress`, when set, is called
// after every iteration of either problem; with concurrent solves from two
// threads, one call at a time, the problems' iterations interleaved.
// Concurrent solves set NumThreads() and Eigen's thread count to 1 for their
// duration and put them back afterwards (NumThreads() then returns the value
// it returned before, even if that was OpenMP's default).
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
// The same on the samples of `grid` (every sample evaluated: the dense
// reference for MISE, geometry/mise.h).
TriangleMesh ExtractCanonicalMesh(const Avatar& avatar,
                                  const IsoSurfaceGrid& grid);

// The shape network's SDF at canonical points (3 x N), conditioned on `pose`,
// batched and multithreaded.
Eigen::VectorXd EvaluateAvatarSdf(const Avatar& avatar,
                                  const Eigen::Matrix3Xd& points,
                                  const PoseVector& pose);

}  // namespace pina

#endif  // PINA_CERES_FIT_PRETRAIN_H_
