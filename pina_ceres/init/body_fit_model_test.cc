#include "pina_ceres/init/body_fit_model.h"

#include <gtest/gtest.h>

#include "pina_ceres/body/default_body.h"
#include "tests/test_util.h"

namespace pina {
namespace {

const BodyModel& Body() {
  static const BodyModel body = MakeDefaultBody();
  return body;
}

struct Parameters {
  PoseVector pose;
  Eigen::Vector3d translation;
  BetasVector betas;
};

Parameters RandomParameters(uint64_t seed) {
  Parameters p;
  p.pose = RandomMatrix(kNumPoseParameters, 1, 0.3, seed);
  p.translation = RandomMatrix(3, 1, 0.5, seed + 1);
  p.betas = RandomMatrix(kFitBetas, 1, 1.0, seed + 2);
  return p;
}

TEST(BodyFitModel, PosedVerticesAndJointsMatchTheBodyModel) {
  const BodyFitModel model(Body());
  const Parameters p = RandomParameters(3);
  BodyState state;
  ComputeBodyState(model,
                   p.pose.data(),
                   p.translation.data(),
                   p.betas.data(),
                   false,
                   &state);
  const BodyPoser poser(Body(), Eigen::VectorXd(p.betas));
  const Eigen::MatrixXd expected = poser.PoseVertices(p.pose, p.translation);
  const std::vector<Eigen::Vector3d> posed = PosedVertices(model, state);
  ASSERT_EQ(static_cast<int>(posed.size()), expected.rows());
  double worst = 0;
  for (size_t v = 0; v < posed.size(); ++v) {
    worst = std::max(worst, (posed[v] - expected.row(v).transpose()).norm());
  }
  EXPECT_LT(worst, 1e-9);

  // Posed joint j = G_j applied to rest joint j.
  BoneTransforms<double> bones;
  ComputeBoneTransforms(Body().parents,
                        poser.rest_joints(),
                        p.pose.data(),
                        p.translation.data(),
                        &bones);
  for (int j = 0; j < kNumJoints; ++j) {
    const Eigen::Vector3d joint =
        bones[j].leftCols<3>() * poser.rest_joints().row(j).transpose() +
        bones[j].col(3);
    EXPECT_LT((state.joint[j] - joint).norm(), 1e-9) << kJointNames[j];
  }
}

// Every body point kind's Jacobian (pose, translation and shape) against
// central differences of its position.
TEST(BodyPoint, JacobiansMatchCentralDifferences) {
  const BodyFitModel model(Body());
  const Parameters p = RandomParameters(7);
  Eigen::VectorXd x(kFitParameters);
  x << p.pose, p.translation, p.betas;
  const Eigen::Vector3i face = Body().faces.row(1234).transpose();
  const std::vector<BodyPoint> points = {
      BodyPoint::Vertex(model, 4321),
      BodyPoint::OnTriangle(model, face, Eigen::Vector3d(0.2, 0.5, 0.3)),
      BodyPoint::JointMix({{1, 0.5}, {2, 0.5}}),
      BodyPoint::JointMix({{20, 1.0}})};
  for (size_t i = 0; i < points.size(); ++i) {
    const auto position = [&](const Eigen::VectorXd& y) {
      BodyState state;
      ComputeBodyState(model,
                       y.data(),
                       y.data() + kFitTranslationOffset,
                       y.data() + kFitBetasOffset,
                       false,
                       &state);
      Eigen::Vector3d q;
      points[i].Evaluate(state, &q, nullptr);
      return Eigen::VectorXd(q);
    };
    BodyState state;
    ComputeBodyState(model,
                     x.data(),
                     x.data() + kFitTranslationOffset,
                     x.data() + kFitBetasOffset,
                     true,
                     &state);
    Eigen::Vector3d q;
    FitJacobian jacobian;
    points[i].Evaluate(state, &q, &jacobian);
    EXPECT_LT((q - position(x)).norm(), 1e-12);
    const Eigen::MatrixXd numeric = NumericJacobian(position, x, 1e-6);
    EXPECT_LT(RelativeError(jacobian, numeric), 1e-6) << "point " << i;
    // The shape columns are not trivially zero.
    EXPECT_GT(jacobian.rightCols<kFitBetas>().norm(), 1e-3) << "point " << i;
  }
}

TEST(BodyStateCache, RecomputesWhenTheBlocksChange) {
  const BodyFitModel model(Body());
  Parameters p = RandomParameters(11);
  BodyStateCache cache(model);
  const int index =
      cache.AddFrame(p.pose.data(), p.translation.data(), p.betas.data());
  EXPECT_TRUE(cache.state(index).Matches(
      p.pose.data(), p.translation.data(), p.betas.data()));
  EXPECT_FALSE(cache.state(index).has_derivatives);
  p.pose[10] += 0.1;
  EXPECT_FALSE(cache.state(index).Matches(
      p.pose.data(), p.translation.data(), p.betas.data()));
  cache.PrepareForEvaluation(/*evaluate_jacobians=*/true,
                             /*new_evaluation_point=*/true);
  EXPECT_TRUE(cache.state(index).Matches(
      p.pose.data(), p.translation.data(), p.betas.data()));
  EXPECT_TRUE(cache.state(index).has_derivatives);
  BodyState direct;
  ComputeBodyState(model,
                   p.pose.data(),
                   p.translation.data(),
                   p.betas.data(),
                   false,
                   &direct);
  EXPECT_LT((cache.state(index).joint[20] - direct.joint[20]).norm(), 1e-12);
}

}  // namespace
}  // namespace pina
