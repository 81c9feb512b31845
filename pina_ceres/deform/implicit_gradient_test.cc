// Tests of the implicit derivatives against central differences of roots
// re-solved to machine precision, on the analytic (C-infinity) Gaussian field
// around the default body's canonical joints; and of the posed normal.
#include "pina_ceres/deform/implicit_gradient.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/deform/forward_skinning.h"
#include "tests/test_util.h"

namespace pina {
namespace {

class ImplicitGradientTest : public testing::Test {
 protected:
  ImplicitGradientTest()
      : skeleton_(kSmplParents, DefaultBodyRestJoints()),
        field_(CanonicalJoints(skeleton_), 0.12) {
    std::mt19937 random(31);
    std::normal_distribution<double> normal;
    Vector24d logits;
    for (int i = 0; i < kNumJoints; ++i) logits[i] = 0.5 * normal(random);
    field_.set_logits(logits);
    std::uniform_real_distribution<double> angle(-0.4, 0.4);
    pose_ = DaPose();
    for (int p = 0; p < kNumPoseParameters; ++p) pose_[p] += angle(random);
    translation_ = Eigen::Vector3d(0.1, -0.2, 2.0);
    skeleton_.BonesAndJacobians(pose_, translation_, &bones_, &bone_jacobians_);

    // Canonical points near the joints whose LBS is well conditioned.
    std::normal_distribution<double> offset(0.0, 0.04);
    const Eigen::Matrix<double, 3, kNumJoints> joints =
        CanonicalJoints(skeleton_);
    const FieldSkinning skinning(field_, bones_);
    std::vector<Eigen::Vector3d> kept;
    for (int i = 0; kept.size() < 12; i = (i + 5) % kNumJoints) {
      const Eigen::Vector3d x =
          joints.col(i) +
          Eigen::Vector3d(offset(random), offset(random), offset(random));
      Eigen::Matrix3Xd y;
      Matrix9Xd jacobian;
      skinning.Deform(x, &y, &jacobian, nullptr);
      if (Eigen::Map<const Eigen::Matrix3d>(jacobian.data()).determinant() >
          0.3) {
        kept.push_back(x);
      }
    }
    canonical_.resize(3, kept.size());
    for (size_t k = 0; k < kept.size(); ++k) canonical_.col(k) = kept[k];
    deformed_ = skinning.Deform(canonical_);
  }

  // Joint positions in canonical space: G_j(canonical pose) moves joint j
  // rigidly with its bone.
  static Eigen::Matrix<double, 3, kNumJoints> CanonicalJoints(
      const CanonicalSkeleton& skeleton) {
    Eigen::Matrix<double, 3, kNumJoints> joints;
    for (int j = 0; j < kNumJoints; ++j) {
      const Eigen::Vector3d rest = skeleton.rest_joints().row(j).transpose();
      joints.col(j) = skeleton.canonical_transforms()[j].leftCols<3>() * rest +
                      skeleton.canonical_transforms()[j].col(3);
    }
    return joints;
  }

  // The root near `start` of LBS(x; field, bones) = x_d, by Newton to machine
  // precision.
  static Eigen::Vector3d SolveRoot(const SkinningField& field,
                                   const BoneTransforms<double>& bones,
                                   const Eigen::Vector3d& x_d,
                                   const Eigen::Vector3d& start) {
    const FieldSkinning skinning(field, bones);
    Eigen::Vector3d x = start;
    for (int step = 0; step < 30; ++step) {
      Eigen::Matrix3Xd y;
      Matrix9Xd jacobian;
      skinning.Deform(x, &y, &jacobian, nullptr);
      const Eigen::Vector3d f = y.col(0) - x_d;
      if (f.norm() < 1e-15) break;
      x -= Eigen::Map<const Eigen::Matrix3d>(jacobian.data()).inverse() * f;
    }
    return x;
  }

  BoneTransforms<double> BonesAt(const Eigen::VectorXd& variables) const {
    return skeleton_.Bones(PoseVector(variables.head<kNumPoseParameters>()),
                           Eigen::Vector3d(variables.tail<3>()));
  }
  Eigen::VectorXd PoseVariables() const {
    Eigen::VectorXd variables(kNumPoseVariables);
    variables << pose_, translation_;
    return variables;
  }

  static double RelativeError(const Eigen::MatrixXd& analytic,
                              const Eigen::MatrixXd& numeric) {
    return (analytic - numeric).norm() / numeric.norm();
  }

  CanonicalSkeleton skeleton_;
  GaussianJointSkinningField field_;
  PoseVector pose_;
  Eigen::Vector3d translation_;
  BoneTransforms<double> bones_;
  BoneJacobians bone_jacobians_;
  Eigen::Matrix3Xd canonical_;  // Roots, 3 x N.
  Eigen::Matrix3Xd deformed_;   // Their deformed points.
};

TEST_F(ImplicitGradientTest, RootJacobianIsTheLbsJacobian) {
  const std::vector<RootLinearization> roots =
      LinearizeRoots(field_, bones_, canonical_);
  ASSERT_EQ(roots.size(), static_cast<size_t>(canonical_.cols()));
  const FieldSkinning skinning(field_, bones_);
  for (size_t p = 0; p < roots.size(); ++p) {
    const Eigen::MatrixXd numeric = NumericJacobian(
        [&](const Eigen::VectorXd& x) {
          return Eigen::VectorXd(skinning.Deform(Eigen::Vector3d(x)));
        },
        Eigen::Vector3d(canonical_.col(p)),
        1e-6);
    EXPECT_LT(RelativeError(roots[p].jacobian, numeric), 1e-8);
    EXPECT_FALSE(roots[p].singular);
    EXPECT_LT((roots[p].jacobian * roots[p].inverse_jacobian -
               Eigen::Matrix3d::Identity())
                  .norm(),
              1e-12);
    // Same as the single-root version.
    const RootLinearization single =
        LinearizeRoot(field_, bones_, canonical_.col(p));
    EXPECT_LT((single.jacobian - roots[p].jacobian).norm(), 1e-14);
  }
}

TEST_F(ImplicitGradientTest, PoseJacobianMatchesReSolvedRoots) {
  const std::vector<RootLinearization> roots =
      LinearizeRoots(field_, bones_, canonical_);
  double worst = 0.0;
  for (int p = 0; p < canonical_.cols(); ++p) {
    const PoseJacobian analytic = RootPoseJacobian(roots[p], bone_jacobians_);
    const Eigen::MatrixXd numeric = NumericJacobian(
        [&](const Eigen::VectorXd& variables) {
          return Eigen::VectorXd(SolveRoot(
              field_, BonesAt(variables), deformed_.col(p), canonical_.col(p)));
        },
        PoseVariables(),
        1e-5);
    worst = std::max(worst, RelativeError(analytic, numeric));
  }
  EXPECT_LT(worst, 1e-6);
}

TEST_F(ImplicitGradientTest, DeformedPointJacobianIsTheInverse) {
  const std::vector<RootLinearization> roots =
      LinearizeRoots(field_, bones_, canonical_);
  for (int p = 0; p < canonical_.cols(); ++p) {
    const Eigen::MatrixXd numeric = NumericJacobian(
        [&](const Eigen::VectorXd& x_d) {
          return Eigen::VectorXd(SolveRoot(
              field_, bones_, Eigen::Vector3d(x_d), canonical_.col(p)));
        },
        Eigen::Vector3d(deformed_.col(p)),
        1e-5);
    EXPECT_LT(RelativeError(roots[p].inverse_jacobian, numeric), 1e-6);
    const Eigen::Vector3d upstream(0.3, -1.0, 0.5);
    EXPECT_LT((DeformedPointGradient(roots[p], upstream) -
               numeric.transpose() * upstream)
                  .norm(),
              1e-6 * upstream.norm() * numeric.norm());
  }
}

TEST_F(ImplicitGradientTest, PoseVjpEqualsTransposedJacobians) {
  const std::vector<RootLinearization> roots =
      LinearizeRoots(field_, bones_, canonical_);
  std::mt19937 random(32);
  std::normal_distribution<double> normal;
  Eigen::Matrix3Xd upstream(3, canonical_.cols());
  for (Eigen::Index i = 0; i < upstream.size(); ++i)
    upstream.data()[i] = normal(random);
  PoseGradientVector expected = PoseGradientVector::Zero();
  for (int p = 0; p < canonical_.cols(); ++p) {
    expected += RootPoseJacobian(roots[p], bone_jacobians_).transpose() *
                upstream.col(p);
  }
  const PoseGradientVector vjp =
      RootPoseGradient(roots, upstream, bone_jacobians_);
  EXPECT_LT((vjp - expected).norm(), 1e-12 * expected.norm());
  // The translation block of d x_c* / d t is -J^-1 (sum_i w_i) = -J^-1.
  EXPECT_LT((RootPoseJacobian(roots[0], bone_jacobians_).rightCols<3>() +
             roots[0].inverse_jacobian)
                .norm(),
            1e-12);
}

TEST_F(ImplicitGradientTest, SkinningOutputGradientDrivesTheNetworkVjp) {
  // L(logits) = sum_n u_n . x_c*_n(logits): its gradient must equal the
  // field's own VJP applied to g at the fixed roots.
  const std::vector<RootLinearization> roots =
      LinearizeRoots(field_, bones_, canonical_);
  std::mt19937 random(33);
  std::normal_distribution<double> normal;
  Eigen::Matrix3Xd upstream(3, canonical_.cols());
  for (Eigen::Index i = 0; i < upstream.size(); ++i)
    upstream.data()[i] = normal(random);
  const Eigen::MatrixXd g = SkinningOutputGradients(roots, upstream);
  for (int p = 0; p < canonical_.cols(); ++p) {
    EXPECT_LT(
        (g.col(p) - SkinningOutputGradient(roots[p], upstream.col(p))).norm(),
        1e-15);
  }
  const Vector24d analytic = field_.LogitGradient(canonical_, g);
  const auto loss = [&](const Eigen::VectorXd& logits) {
    GaussianJointSkinningField field = field_;
    field.set_logits(logits);
    double value = 0.0;
    for (int p = 0; p < canonical_.cols(); ++p) {
      value += upstream.col(p).dot(
          SolveRoot(field, bones_, deformed_.col(p), canonical_.col(p)));
    }
    return Eigen::VectorXd::Constant(1, value);
  };
  const Eigen::MatrixXd numeric =
      NumericJacobian(loss, Eigen::VectorXd(field_.logits()), 1e-5);
  EXPECT_LT(RelativeError(analytic.transpose(), numeric), 1e-6);
}

TEST_F(ImplicitGradientTest, PosedNormalAndItsDerivatives) {
  const Eigen::Vector3d n_c = Eigen::Vector3d(0.3, -0.8, 0.5).normalized();
  const Vector24d weights = field_.Weights(canonical_.col(2)).col(0);
  const PosedNormal posed = PoseNormal(n_c, weights, bones_, &bone_jacobians_);
  EXPECT_NEAR(posed.normal.norm(), 1.0, 1e-15);
  // Direction: the blended rotation applied to n_c.
  Eigen::Matrix3d blended = Eigen::Matrix3d::Zero();
  for (int i = 0; i < kNumJoints; ++i)
    blended += weights[i] * bones_[i].leftCols<3>();
  EXPECT_LT((posed.normal - (blended * n_c).normalized()).norm(), 1e-15);

  const auto normal_of = [&](const Eigen::Vector3d& n,
                             const Vector24d& w,
                             const BoneTransforms<double>& b) {
    return Eigen::VectorXd(PoseNormal(n, w, b, nullptr).normal);
  };
  const Eigen::MatrixXd d_n = NumericJacobian(
      [&](const Eigen::VectorXd& n) { return normal_of(n, weights, bones_); },
      n_c,
      1e-6);
  EXPECT_LT(RelativeError(posed.d_canonical_normal, d_n), 1e-8);
  const Eigen::MatrixXd d_w = NumericJacobian(
      [&](const Eigen::VectorXd& w) { return normal_of(n_c, w, bones_); },
      Eigen::VectorXd(weights),
      1e-6);
  EXPECT_LT(RelativeError(posed.d_weights, d_w), 1e-8);
  const Eigen::MatrixXd d_pose = NumericJacobian(
      [&](const Eigen::VectorXd& v) {
        return normal_of(n_c, weights, BonesAt(v));
      },
      PoseVariables(),
      1e-6);
  EXPECT_LT(RelativeError(posed.d_pose, d_pose), 1e-7);

  // The VJP form agrees with the Jacobians.
  const Eigen::Vector3d upstream(-0.4, 0.9, 0.2);
  BoneGradients bone_gradients = ZeroBoneGradients();
  Vector24d weight_gradient;
  const Eigen::Vector3d d_canonical = AccumulateNormalGradients(
      n_c, weights, bones_, upstream, &bone_gradients, &weight_gradient);
  EXPECT_LT(
      (d_canonical - posed.d_canonical_normal.transpose() * upstream).norm(),
      1e-14);
  EXPECT_LT((weight_gradient - posed.d_weights.transpose() * upstream).norm(),
            1e-14);
  EXPECT_LT((PoseGradientFromBones(bone_gradients, bone_jacobians_) -
             posed.d_pose.transpose() * upstream)
                .norm(),
            1e-13);
}

}  // namespace
}  // namespace pina
