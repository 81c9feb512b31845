// Uses the installed pina_ceres the way a Ceres user would: include its
// headers, link its libraries, and differentiate a posed body vertex with
// respect to the pose using Jets.
#include <ceres/jet.h>

#include <cmath>
#include <cstdio>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/default_body.h"
#include "pina_ceres/body/skeleton.h"

int main() {
  const pina::BodyModel body = pina::MakeDefaultBody();
  const pina::BodyPoser poser(body, Eigen::VectorXd());

  // d(vertex 0) / d(left hip rotation about z) at the Da-pose, through
  // ceres::Jet.
  using Jet = ceres::Jet<double, 1>;
  const pina::PoseVector da_pose = pina::DaPose();
  std::array<Jet, pina::kNumPoseParameters> pose;
  for (int i = 0; i < pina::kNumPoseParameters; ++i) pose[i] = Jet(da_pose[i]);
  pose[5].v[0] = 1.0;
  const std::array<Jet, 3> translation = {Jet(0.0), Jet(0.0), Jet(0.0)};
  pina::BoneTransforms<Jet> bone_transforms;
  pina::ComputeBoneTransforms(body.parents,
                              poser.rest_joints(),
                              pose.data(),
                              translation.data(),
                              &bone_transforms);
  const Eigen::Matrix<Jet, 3, 1> vertex =
      poser.PoseVertex(0, bone_transforms, pose.data());
  std::printf(
      "consumer: %d vertices, %d joints, vertex 0 at (%.3f, %.3f, %.3f)\n",
      static_cast<int>(body.v_template.rows()),
      pina::kNumJoints,
      vertex.x().a,
      vertex.y().a,
      vertex.z().a);
  const bool finite =
      std::isfinite(vertex.x().a) && std::isfinite(vertex.x().v[0]);
  return body.v_template.rows() > 1000 && finite ? 0 : 1;
}
