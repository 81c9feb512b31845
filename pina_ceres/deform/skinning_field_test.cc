// Tests of the skinning fields (grid, analytic Gaussian, body-derived), the
// canonical bone transforms and forward skinning: exactness properties,
// analytic gradients against central differences, and agreement between the
// field-based and the pre-blended grid skinning.
#include "pina_ceres/deform/skinning_field.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/deform/body_skinning_field.h"
#include "pina_ceres/deform/canonical_skeleton.h"
#include "pina_ceres/deform/forward_skinning.h"
#include "tests/test_util.h"

namespace pina {
namespace {

using Matrix3x24 = Eigen::Matrix<double, 3, kNumJoints>;

Eigen::Matrix3Xd RandomPoints(const Eigen::AlignedBox3d& box,
                              int n,
                              uint32_t seed) {
  std::mt19937 random(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Eigen::Matrix3Xd points(3, n);
  for (int p = 0; p < n; ++p) {
    for (int a = 0; a < 3; ++a) {
      points(a, p) = box.min()[a] + unit(random) * box.sizes()[a];
    }
  }
  return points;
}

// Weights of one point as a function of the point (for NumericJacobian).
Eigen::VectorXd PointWeights(const SkinningField& field,
                             const Eigen::VectorXd& x) {
  Eigen::MatrixXd weights;
  field.Evaluate(Eigen::Vector3d(x), &weights, nullptr);
  return weights.col(0);
}

// Max over points of |analytic - numeric| / max(|numeric|, floor).
double WorstGradientError(const SkinningField& field,
                          const Eigen::Matrix3Xd& points,
                          double step,
                          double floor) {
  Eigen::MatrixXd weights, gradients;
  field.Evaluate(points, &weights, &gradients);
  double worst = 0.0;
  for (Eigen::Index p = 0; p < points.cols(); ++p) {
    const Eigen::MatrixXd numeric = NumericJacobian(
        [&](const Eigen::VectorXd& x) { return PointWeights(field, x); },
        Eigen::Vector3d(points.col(p)),
        step);
    const Matrix3x24 analytic = WeightGradientMap(gradients.col(p).data());
    worst = std::max(worst,
                     (analytic.transpose() - numeric).norm() /
                         std::max(numeric.norm(), floor));
  }
  return worst;
}

Eigen::Matrix<double, 3, kNumJoints> RandomCenters(uint32_t seed) {
  std::mt19937 random(seed);
  std::uniform_real_distribution<double> coordinate(-0.5, 0.5);
  Eigen::Matrix<double, 3, kNumJoints> centers;
  for (int i = 0; i < kNumJoints; ++i) {
    for (int a = 0; a < 3; ++a) centers(a, i) = coordinate(random);
  }
  return centers;
}

TEST(SkinningWeightGridTest, ReproducesAffineWeightsExactly) {
  // Trilinear interpolation is exact for affine functions, gradients included.
  const Eigen::AlignedBox3d box(Eigen::Vector3d(-1.0, -0.5, -0.2),
                                Eigen::Vector3d(1.0, 1.5, 0.3));
  std::mt19937 random(3);
  std::normal_distribution<double> normal;
  Eigen::Matrix<double, kNumJoints, 1> offset;
  Eigen::Matrix<double, kNumJoints, 3> slope;
  for (int i = 0; i < kNumJoints; ++i) {
    offset[i] = normal(random);
    for (int a = 0; a < 3; ++a) slope(i, a) = normal(random);
  }
  const SkinningWeightGrid grid = SkinningWeightGrid::Sample(
      [&](const Eigen::Matrix3Xd& points, Eigen::MatrixXd* weights) {
        *weights = (slope * points).colwise() + offset;
      },
      box,
      Eigen::Vector3i(7, 5, 4));
  const Eigen::Matrix3Xd points = RandomPoints(box, 200, 4);
  Eigen::MatrixXd weights, gradients;
  grid.Evaluate(points, &weights, &gradients);
  for (Eigen::Index p = 0; p < points.cols(); ++p) {
    const Eigen::VectorXd expected = slope * points.col(p) + offset;
    EXPECT_LT((weights.col(p) - expected).norm(), 1e-12);
    const Matrix3x24 g = WeightGradientMap(gradients.col(p).data());
    EXPECT_LT((g.transpose() - slope).norm(), 1e-11);
  }
}

TEST(SkinningWeightGridTest, GradientMatchesDifferencesAndClampsOutside) {
  const Eigen::AlignedBox3d box(Eigen::Vector3d(-0.5, -0.5, -0.5),
                                Eigen::Vector3d(0.5, 0.5, 0.5));
  const GaussianJointSkinningField smooth(RandomCenters(5), 0.3);
  const SkinningWeightGrid grid =
      SkinningWeightGrid::Sample(smooth, box, Eigen::Vector3i(9, 9, 9));
  // Points away from cell faces (the gradient jumps across them).
  Eigen::Matrix3Xd points = RandomPoints(box, 50, 6);
  const double spacing = 1.0 / 8.0;
  for (Eigen::Index p = 0; p < points.cols(); ++p) {
    for (int a = 0; a < 3; ++a) {
      const double cell = std::floor((points(a, p) + 0.5) / spacing);
      points(a, p) =
          -0.5 + spacing * (std::min(cell, 7.0) + 0.25 + 0.5 * ((p + a) % 2));
    }
  }
  EXPECT_LT(WorstGradientError(grid, points, 1e-6, 1e-3), 1e-6);

  // Outside: equal to the clamped point, no gradient along clamped axes.
  const Eigen::Vector3d inside(0.1, 0.5, -0.2);
  const Eigen::Vector3d outside(0.1, 1.7, -0.2);
  Eigen::MatrixXd weights_in, weights_out, gradients_out;
  grid.Evaluate(inside, &weights_in, nullptr);
  grid.Evaluate(outside, &weights_out, &gradients_out);
  EXPECT_LT((weights_in - weights_out).norm(), 1e-14);
  const Matrix3x24 g = WeightGradientMap(gradients_out.col(0).data());
  EXPECT_EQ(g.row(1).norm(), 0.0);
  EXPECT_GT(g.row(0).norm(), 0.0);
}

TEST(SkinningWeightGridTest, RejectsBadGeometry) {
  const Eigen::AlignedBox3d box(Eigen::Vector3d::Zero(),
                                Eigen::Vector3d::Ones());
  EXPECT_NE(InputErrorMessage([&] {
              SkinningWeightGrid grid(box, Eigen::Vector3i(1, 4, 4));
            }).find("at least 2 nodes"),
            std::string::npos);
  const Eigen::AlignedBox3d flat(Eigen::Vector3d::Zero(),
                                 Eigen::Vector3d(1.0, 0.0, 1.0));
  EXPECT_NE(InputErrorMessage([&] {
              SkinningWeightGrid grid(flat);
            }).find("positive size"),
            std::string::npos);
}

TEST(GaussianJointSkinningFieldTest, WeightsGradientsAndLogitVjp) {
  GaussianJointSkinningField field(RandomCenters(7), 0.25);
  std::mt19937 random(8);
  std::normal_distribution<double> normal;
  Eigen::Matrix<double, kNumJoints, 1> logits;
  for (int i = 0; i < kNumJoints; ++i) logits[i] = normal(random);
  field.set_logits(logits);
  const Eigen::AlignedBox3d box(Eigen::Vector3d::Constant(-0.6),
                                Eigen::Vector3d::Constant(0.6));
  const Eigen::Matrix3Xd points = RandomPoints(box, 20, 9);
  const Eigen::MatrixXd weights = field.Weights(points);
  EXPECT_LT((weights.colwise().sum().array() - 1.0).abs().maxCoeff(), 1e-12);
  EXPECT_GE(weights.minCoeff(), 0.0);
  EXPECT_LT(WorstGradientError(field, points, 1e-6, 1e-3), 1e-7);

  // LogitGradient: the VJP of sum_n g_n . w(x_n) w.r.t. the logits.
  Eigen::MatrixXd output_gradient(kNumJoints, points.cols());
  for (Eigen::Index p = 0; p < output_gradient.size(); ++p) {
    output_gradient.data()[p] = normal(random);
  }
  const auto loss = [&](const Eigen::VectorXd& l) {
    GaussianJointSkinningField copy = field;
    copy.set_logits(l);
    Eigen::VectorXd value(1);
    value[0] = (copy.Weights(points).array() * output_gradient.array()).sum();
    return value;
  };
  const Eigen::MatrixXd numeric =
      NumericJacobian(loss, Eigen::VectorXd(logits), 1e-6);
  const Eigen::VectorXd analytic = field.LogitGradient(points, output_gradient);
  EXPECT_LT((analytic - numeric.transpose()).norm(), 1e-7 * numeric.norm());
}

class DefaultBodyTest : public testing::Test {
 protected:
  static void SetUpTestSuite() {
    model_ = new BodyModel(MakeDefaultBody());
    poser_ = new BodyPoser(*model_, Eigen::VectorXd());
    skeleton_ = new CanonicalSkeleton(*poser_);
    field_ =
        new BodySkinningField(BodySkinningField::FromBody(*poser_, *skeleton_));
    canonical_ = new Eigen::MatrixXd(
        poser_->PoseVertices(DaPose(), Eigen::Vector3d::Zero()));
  }
  static void TearDownTestSuite() {
    delete canonical_;
    delete field_;
    delete skeleton_;
    delete poser_;
    delete model_;
  }
  static BodyModel* model_;
  static BodyPoser* poser_;
  static CanonicalSkeleton* skeleton_;
  static BodySkinningField* field_;
  static Eigen::MatrixXd* canonical_;  // V x 3 Da-pose vertices.
};
BodyModel* DefaultBodyTest::model_ = nullptr;
BodyPoser* DefaultBodyTest::poser_ = nullptr;
CanonicalSkeleton* DefaultBodyTest::skeleton_ = nullptr;
BodySkinningField* DefaultBodyTest::field_ = nullptr;
Eigen::MatrixXd* DefaultBodyTest::canonical_ = nullptr;

TEST_F(DefaultBodyTest, CanonicalBonesMapCanonicalToPosedVertices) {
  // Identity at the canonical pose.
  const BoneTransforms<double> rest =
      skeleton_->Bones(DaPose(), Eigen::Vector3d::Zero());
  for (int i = 0; i < kNumJoints; ++i) {
    EXPECT_LT((rest[i] - Eigen::Matrix<double, 3, 4>::Identity()).norm(),
              1e-12);
  }
  // B_i G_i(canonical) = G_i(pose): a point of the zero-pose body moved rigidly
  // with bone i into canonical space goes on to where bone i puts it in posed
  // space. (LBS is not composable, so blended vertices differ.)
  const PoseSequence motion = MakeProceduralMotion("walk", 8, 90.0);
  const PoseVector& pose = motion.poses[3];
  const Eigen::Vector3d translation = motion.translations[3];
  const BoneTransforms<double> bones = skeleton_->Bones(pose, translation);
  BoneTransforms<double> posed;
  ComputeBoneTransforms(model_->parents,
                        poser_->rest_joints(),
                        pose.data(),
                        translation.data(),
                        &posed);
  const Eigen::Vector3d x0(0.1, -0.3, 0.05);
  for (int i = 0; i < kNumJoints; ++i) {
    const Eigen::Vector3d x_c =
        skeleton_->canonical_transforms()[i].leftCols<3>() * x0 +
        skeleton_->canonical_transforms()[i].col(3);
    const Eigen::Vector3d x_d = bones[i].leftCols<3>() * x_c + bones[i].col(3);
    const Eigen::Vector3d expected =
        posed[i].leftCols<3>() * x0 + posed[i].col(3);
    EXPECT_LT((x_d - expected).norm(), 1e-12) << "bone " << i;
  }
}

TEST_F(DefaultBodyTest, BoneJacobiansMatchCentralDifferences) {
  const PoseSequence motion = MakeProceduralMotion("reach", 8);
  Eigen::VectorXd variables(kNumPoseVariables);
  variables << motion.poses[2], motion.translations[2];
  BoneTransforms<double> bones;
  BoneJacobians jacobians;
  skeleton_->BonesAndJacobians(
      motion.poses[2], motion.translations[2], &bones, &jacobians);
  for (int i : {0, 5, 18, 23}) {
    const auto bone = [&](const Eigen::VectorXd& v) {
      const BoneTransforms<double> b =
          skeleton_->Bones(PoseVector(v.head<kNumPoseParameters>()),
                           Eigen::Vector3d(v.tail<3>()));
      return Eigen::VectorXd(
          Eigen::Map<const Eigen::VectorXd>(b[i].data(), 12));
    };
    const Eigen::MatrixXd numeric = NumericJacobian(bone, variables, 1e-6);
    EXPECT_LT((jacobians[i] - numeric).norm(),
              1e-8 * std::max(1.0, numeric.norm()))
        << "bone " << i;
    EXPECT_LT((bones[i] -
               skeleton_->Bones(motion.poses[2], motion.translations[2])[i])
                  .norm(),
              1e-14);
  }
}

TEST_F(DefaultBodyTest, BodyFieldIsSmoothAndFollowsVertexWeights) {
  const Eigen::AlignedBox3d box = ScaledBoundingBox(*canonical_);
  const Eigen::Matrix3Xd random_points = RandomPoints(box, 300, 11);
  const Eigen::MatrixXd weights = field_->Weights(random_points);
  EXPECT_LT((weights.colwise().sum().array() - 1.0).abs().maxCoeff(), 1e-12);
  EXPECT_GE(weights.minCoeff(), 0.0);

  // Near the surface (vertices displaced by up to 3 cm) and in empty space.
  std::mt19937 random(12);
  std::normal_distribution<double> offset(0.0, 0.015);
  Eigen::Matrix3Xd near(3, 60);
  for (int p = 0; p < near.cols(); ++p) {
    near.col(p) =
        canonical_->row((p * 157) % canonical_->rows()).transpose() +
        Eigen::Vector3d(offset(random), offset(random), offset(random));
  }
  EXPECT_LT(WorstGradientError(*field_, near, 1e-6, 1e-2), 1e-5);
  EXPECT_LT(WorstGradientError(*field_, random_points.leftCols(60), 1e-6, 1e-2),
            1e-5);

  // At the vertices the blend stays close to the model's own weights: the same
  // dominant bone almost everywhere.
  Eigen::Matrix3Xd vertices = canonical_->transpose();
  const Eigen::MatrixXd at_vertices = field_->Weights(vertices);
  int same_dominant = 0;
  for (Eigen::Index v = 0; v < vertices.cols(); ++v) {
    int field_bone, model_bone;
    at_vertices.col(v).maxCoeff(&field_bone);
    model_->skinning_weights.row(v).maxCoeff(&model_bone);
    same_dominant += field_bone == model_bone ? 1 : 0;
  }
  EXPECT_GT(same_dominant, 0.9 * vertices.cols());
}

TEST_F(DefaultBodyTest, BlendedGridSkinningEqualsFieldSkinningOnTheGrid) {
  const SkinningWeightGrid grid = SkinningWeightGrid::Sample(
      *field_, ScaledBoundingBox(*canonical_), Eigen::Vector3i(24, 24, 8));
  const PoseSequence motion = MakeProceduralMotion("squat", 6);
  const BoneTransforms<double> bones =
      skeleton_->Bones(motion.poses[2], motion.translations[2]);
  const FieldSkinning by_field(grid, bones);
  const BlendedGridSkinning by_blend(grid, bones);
  const Eigen::Matrix3Xd points =
      RandomPoints(ScaledBoundingBox(*canonical_, 1.3), 500, 13);
  Eigen::Matrix3Xd y_field, y_blend;
  Matrix9Xd j_field, j_blend, r_field, r_blend;
  by_field.Deform(points, &y_field, &j_field, &r_field);
  by_blend.Deform(points, &y_blend, &j_blend, &r_blend);
  EXPECT_LT((y_field - y_blend).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((j_field - j_blend).cwiseAbs().maxCoeff(), 1e-5);
  EXPECT_LT((r_field - r_blend).cwiseAbs().maxCoeff(), 1e-6);
}

TEST_F(DefaultBodyTest, ForwardSkinningJacobianMatchesDifferences) {
  const PoseSequence motion = MakeProceduralMotion("twist", 6);
  const BoneTransforms<double> bones =
      skeleton_->Bones(motion.poses[1], motion.translations[1]);
  const FieldSkinning skinning(*field_, bones);
  Eigen::Matrix3Xd points(3, 20);
  for (int p = 0; p < points.cols(); ++p) {
    points.col(p) =
        canonical_->row((p * 431) % canonical_->rows()).transpose() +
        Eigen::Vector3d(0.01, -0.005, 0.008);
  }
  Eigen::Matrix3Xd deformed;
  Matrix9Xd jacobians, rotations;
  skinning.Deform(points, &deformed, &jacobians, &rotations);
  for (int p = 0; p < points.cols(); ++p) {
    const Eigen::MatrixXd numeric = NumericJacobian(
        [&](const Eigen::VectorXd& x) {
          return Eigen::VectorXd(skinning.Deform(Eigen::Vector3d(x)));
        },
        Eigen::Vector3d(points.col(p)),
        1e-6);
    const Eigen::Map<const Eigen::Matrix3d> analytic(jacobians.col(p).data());
    EXPECT_LT((analytic - numeric).norm(), 1e-6 * numeric.norm()) << p;
    // The blended rotation is the Jacobian without the weight-gradient term:
    // exactly a rotation where one bone dominates, close to one elsewhere.
    const Eigen::Map<const Eigen::Matrix3d> rotation(rotations.col(p).data());
    EXPECT_GT(rotation.determinant(), 0.0);
  }
}

}  // namespace
}  // namespace pina
