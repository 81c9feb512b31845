// For benchmarks that search correspondences on a skinning network: the network
// fitted to the default body's weights, so that its roots are where the body's
// are (a freshly initialised network's field has few useful roots).
#ifndef PINA_CERES_BENCH_FITTED_SKINNING_H_
#define PINA_CERES_BENCH_FITTED_SKINNING_H_

#include <ceres/gradient_problem.h>
#include <ceres/gradient_problem_solver.h>

#include <Eigen/Core>
#include <vector>

#include "cost_functions/canonical_terms.h"
#include "pina_ceres/body/body_model.h"
#include "pina_ceres/field/skinning_network.h"
#include "pina_ceres/fit/pretrain.h"
#include "pina_ceres/fit/term_objective.h"
#include "pina_ceres/geometry/surface_sampling.h"

namespace pina {

// L-BFGS on SkinningWeightTerm at `num_samples` canonical (Da-pose) surface
// samples with the body's interpolated weights.
inline std::vector<double> FitSkinningNetworkToBody(
    const BodyModel& body,
    const SkinningNetwork& network,
    int num_samples = 2000,
    int iterations = 150) {
  const TriangleMesh mesh =
      CanonicalBodyMesh(body, Eigen::VectorXd(), DaPose());
  const SurfaceSamples samples = SampleSurface(mesh, num_samples, 1);
  Eigen::Matrix3Xd points(3, samples.size());
  Eigen::MatrixXd weights = Eigen::MatrixXd::Zero(kNumJoints, samples.size());
  for (int s = 0; s < samples.size(); ++s) {
    points.col(s) = samples.points[s];
    for (int corner = 0; corner < 3; ++corner) {
      weights.col(s) +=
          samples.barycentrics[s][corner] *
          body.skinning_weights.row(mesh.faces[samples.faces[s]][corner])
              .transpose();
    }
  }
  std::vector<double> parameters(network.num_parameters());
  network.Initialize(1, parameters.data());
  const SkinningWeightTerm term(&network, points, weights, 1.0);
  auto* objective = new TermObjective({network.num_parameters()});
  objective->AddTerm("skinning", &term, {0});
  const ceres::GradientProblem problem(objective);  // Owns the objective.
  ceres::GradientProblemSolver::Options options;
  options.max_num_iterations = iterations;
  options.logging_type = ceres::SILENT;
  ceres::GradientProblemSolver::Summary summary;
  ceres::Solve(options, problem, parameters.data(), &summary);
  return parameters;
}

}  // namespace pina

#endif  // PINA_CERES_BENCH_FITTED_SKINNING_H_
