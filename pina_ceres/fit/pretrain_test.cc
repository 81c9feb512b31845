#include "pina_ceres/fit/pretrain.h"

#include <gtest/gtest.h>

#include "pina_ceres/body/default_body.h"

namespace pina {
namespace {

// A few hundred L-BFGS iterations on small networks and few samples: the errors
// against the proxy body must fall well below those of the initial sphere and
// random weights, and the extracted canonical mesh must be a body-sized closed
// surface.
TEST(Pretrain, ShapeAndSkinningApproachTheProxyBody) {
  const BodyModel body = MakeDefaultBody();
  Avatar initial;
  initial.shape_options.hidden_widths = {32, 32, 32};
  initial.shape_options.skip_layers = {};
  initial.shape_options.num_frequencies = 4;
  initial.skinning_options.hidden_widths = {32, 32, 32};
  PretrainOptions options;
  options.num_near_surface_points = 1500;
  options.num_uniform_points = 500;
  options.num_eikonal_points = 500;
  options.num_skinning_points = 1000;
  options.num_evaluation_points = 1000;
  options.max_iterations = 150;
  options.time_limit_seconds =
      1e6;  // The iteration count decides: deterministic.
  int calls = 0;
  const PretrainResult result = PretrainAvatar(
      body, initial, options, [&](const PretrainIteration&) { ++calls; });
  EXPECT_EQ(calls, static_cast<int>(result.iterations.size()));
  ASSERT_GT(result.iterations.size(), 100u) << result.solver_report;
  EXPECT_EQ(result.iterations.front().problem, "skinning");
  EXPECT_EQ(result.iterations.back().problem, "shape");
  EXPECT_LT(result.final_errors.near_surface_sdf_rms,
            0.25 * result.initial_errors.near_surface_sdf_rms)
      << result.solver_report;
  EXPECT_LT(result.final_errors.near_surface_sdf_rms, 0.05);
  EXPECT_LT(result.final_errors.skinning_l1,
            0.5 * result.initial_errors.skinning_l1);
  printf("sdf rms %g -> %g, skinning %g -> %g, %zu iterations\n",
         result.initial_errors.near_surface_sdf_rms,
         result.final_errors.near_surface_sdf_rms,
         result.initial_errors.skinning_l1,
         result.final_errors.skinning_l1,
         result.iterations.size());

  const TriangleMesh body_mesh =
      CanonicalBodyMesh(body, initial.betas, initial.canonical_pose);
  Eigen::Vector3d body_min, body_max;
  body_mesh.BoundingBox(&body_min, &body_max);
  const Eigen::Vector3d padding = Eigen::Vector3d::Constant(0.05);
  const TriangleMesh mesh = ExtractCanonicalMesh(
      result.avatar, body_min - padding, body_max + padding, 48);
  ASSERT_GT(mesh.faces.size(), 100u);
  Eigen::Vector3d mesh_min, mesh_max;
  mesh.BoundingBox(&mesh_min, &mesh_max);
  EXPECT_LT((mesh_min - body_min).cwiseAbs().maxCoeff(), 0.1);
  EXPECT_LT((mesh_max - body_max).cwiseAbs().maxCoeff(), 0.1);
}

}  // namespace
}  // namespace pina
