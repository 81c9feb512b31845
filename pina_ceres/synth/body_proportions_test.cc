#include "pina_ceres/synth/body_proportions.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <iostream>
#include <utility>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/util/error.h"

namespace pina {
namespace {

const BodyModel& Body() {
  static const BodyModel body = MakeDefaultBody();
  return body;
}

BodyProportions Scales(double legs, double arms, double torso, double head) {
  BodyProportions proportions;
  proportions.leg_scale = legs;
  proportions.arm_scale = arms;
  proportions.torso_scale = torso;
  proportions.head_scale = head;
  return proportions;
}

double Distance(const RestJoints& joints, int a, int b) {
  return (joints.row(a) - joints.row(b)).norm();
}

TEST(BodyProportions, RegressorFindsTheScaledJoints) {
  const BodyProportions proportions = Scales(1.1, 0.92, 1.08, 1.1);
  const BodyModel scaled = ScaleBodyProportions(Body(), proportions);
  // For the mean shape and for random shapes (the shape directions are
  // mapped too), the scaled model's own regressor puts every joint within a
  // few millimetres of where the chains were scaled to.
  for (uint64_t seed : {0, 3}) {
    const Eigen::VectorXd betas =
        seed == 0 ? Eigen::VectorXd() : RandomBetas(10, 2.5, seed);
    const RestJoints expected = ScaledRestJoints(Body(), proportions, betas);
    const RestJoints regressed = ComputeRestJoints(scaled, betas);
    double max_error = 0;
    for (int j = 0; j < kNumJoints; ++j) {
      max_error =
          std::max(max_error, (regressed.row(j) - expected.row(j)).norm());
    }
    EXPECT_LT(max_error, 0.004) << "seed " << seed;
    std::cout << "seed " << seed << ": regressor error up to "
              << 1000 * max_error << " mm\n";
    // And the joints did move: the feet stay on the floor, so the longer legs
    // lift the pelvis by several centimetres.
    const RestJoints original = ComputeRestJoints(Body(), betas);
    EXPECT_GT(expected(kPelvis, 1) - original(kPelvis, 1), 0.05);
    EXPECT_LT((expected.row(kLeftAnkle) - original.row(kLeftAnkle)).norm(),
              0.01);
  }
}

TEST(BodyProportions, ChainsChangeLengthByTheirFactor) {
  const BodyProportions proportions = Scales(1.1, 0.92, 1.08, 1.0);
  const BodyModel scaled = ScaleBodyProportions(Body(), proportions);
  for (uint64_t seed : {0, 5}) {
    SCOPED_TRACE(seed);
    const Eigen::VectorXd betas =
        seed == 0 ? Eigen::VectorXd() : RandomBetas(10, 2.5, seed);
    const RestJoints before = ComputeRestJoints(Body(), betas);
    const RestJoints after = ComputeRestJoints(scaled, betas);
    // Each bone's new length is its factor times the old one, to within 3 mm
    // (the regressor's error, see above).
    const auto expect_scaled = [&](int a, int b, double factor) {
      EXPECT_NEAR(Distance(after, a, b), factor * Distance(before, a, b), 0.003)
          << a << "-" << b;
    };
    // Thighs and shins, upper and lower arms.
    for (const auto& [a, b] : {std::pair{kLeftHip, kLeftKnee},
                               {kLeftKnee, kLeftAnkle},
                               {kRightHip, kRightKnee},
                               {kRightKnee, kRightAnkle}}) {
      expect_scaled(a, b, 1.1);
    }
    for (const auto& [a, b] : {std::pair{kLeftShoulder, kLeftElbow},
                               {kLeftElbow, kLeftWrist},
                               {kRightShoulder, kRightElbow},
                               {kRightElbow, kRightWrist}}) {
      expect_scaled(a, b, 0.92);
    }
    // Pelvis to neck along the spine.
    expect_scaled(kPelvis, kNeck, 1.08);
    // Feet, hands, the neck and the shoulder width keep their size.
    expect_scaled(kLeftAnkle, kLeftFoot, 1.0);
    expect_scaled(kLeftWrist, kLeftHand, 1.0);
    expect_scaled(kNeck, kHead, 1.0);
    expect_scaled(kLeftShoulder, kRightShoulder, 1.0);
  }
}

TEST(BodyProportions, SurfaceStaysAttachedSmoothAndOnTheFloor) {
  const BodyModel scaled =
      ScaleBodyProportions(Body(), Scales(1.15, 0.9, 0.92, 1.1));
  EXPECT_EQ(scaled.faces, Body().faces);
  EXPECT_EQ(scaled.skinning_weights, Body().skinning_weights);
  EXPECT_EQ(scaled.j_regressor, Body().j_regressor);
  // The soles stay on the floor; the legs are longer, so the head is higher.
  EXPECT_NEAR(scaled.v_template.col(1).minCoeff(),
              Body().v_template.col(1).minCoeff(),
              1e-12);
  EXPECT_GT(scaled.v_template.col(1).maxCoeff(),
            Body().v_template.col(1).maxCoeff() + 0.04);
  // No triangle flips or stretches much more than the largest factor: the
  // surface moved smoothly with its bones (a torn joint would stretch the
  // triangles across it).
  double min_cosine = 1, max_stretch = 0;
  for (int f = 0; f < Body().faces.rows(); ++f) {
    const auto normal_and_edge = [&](const Eigen::MatrixXd& v) {
      const Eigen::Vector3d a = v.row(Body().faces(f, 0));
      const Eigen::Vector3d b = v.row(Body().faces(f, 1));
      const Eigen::Vector3d c = v.row(Body().faces(f, 2));
      return std::pair<Eigen::Vector3d, double>(
          (b - a).cross(c - a).normalized(),
          std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()}));
    };
    const auto [n0, e0] = normal_and_edge(Body().v_template);
    const auto [n1, e1] = normal_and_edge(scaled.v_template);
    min_cosine = std::min(min_cosine, n0.dot(n1));
    max_stretch = std::max(max_stretch, e1 / e0);
  }
  EXPECT_GT(min_cosine, 0.5);
  EXPECT_LT(max_stretch, 1.3);
}

TEST(BodyProportions, IdentityKeepsTheModelAndBadScalesAreInputErrors) {
  const BodyModel same = ScaleBodyProportions(Body(), BodyProportions());
  EXPECT_LT((same.v_template - Body().v_template).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((same.shapedirs - Body().shapedirs).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_TRUE(BodyProportions().IsIdentity());
  EXPECT_FALSE(Scales(1, 1, 1, 1.1).IsIdentity());
  EXPECT_THROW(ScaleBodyProportions(Body(), Scales(0.3, 1, 1, 1)), InputError);
  EXPECT_THROW(ScaleBodyProportions(Body(), Scales(1, 1, 2.5, 1)), InputError);
}

TEST(BodyProportions, PosedLegsOfTheScaledBodyAreLonger) {
  // Through the kinematic chain: in a walking pose the hip-to-ankle distance
  // of the scaled body is 1.1 times the original's.
  const BodyModel scaled =
      ScaleBodyProportions(Body(), Scales(1.1, 1.0, 1.0, 1.0));
  const PoseSequence walk = MakeProceduralMotion("walk", 8);
  const auto hip_to_ankle = [&](const BodyModel& model) {
    const BodyPoser poser(model, Eigen::VectorXd());
    BoneTransforms<double> bones;
    poser.PoseVertices(walk.poses[2], walk.translations[2], &bones);
    const auto posed = [&](int j) {
      return Eigen::Vector3d(bones[j].leftCols<3>() *
                                 poser.rest_joints().row(j).transpose() +
                             bones[j].col(3));
    };
    return (posed(kLeftAnkle) - posed(kLeftHip)).norm();
  };
  EXPECT_NEAR(hip_to_ankle(scaled) / hip_to_ankle(Body()), 1.1, 0.01);
}

// RandomBetas(3, 1.0, 1).
constexpr double kFirstDraws[3] = {
    -0.73224671197493474, -0.72718592726760556, -0.097570192310923787};

TEST(BodyProportions, RandomBetasAreUniformAndDeterministic) {
  const Eigen::VectorXd a = RandomBetas(10, 2.5, 42);
  EXPECT_EQ(a, RandomBetas(10, 2.5, 42));
  EXPECT_NE(a, RandomBetas(10, 2.5, 43));
  EXPECT_LE(a.cwiseAbs().maxCoeff(), 2.5);
  // The mapping is fixed: std::mt19937_64's sequence is fixed by the
  // standard and the conversion is ours (these values must never change,
  // with any standard library).
  const Eigen::VectorXd first = RandomBetas(3, 1.0, 1);
  EXPECT_DOUBLE_EQ(first[0], kFirstDraws[0]);
  EXPECT_DOUBLE_EQ(first[1], kFirstDraws[1]);
  EXPECT_DOUBLE_EQ(first[2], kFirstDraws[2]);
  // Uniform on [-a, a]: mean 0, variance a^2 / 3.
  const Eigen::VectorXd many = RandomBetas(20000, 2.0, 7);
  EXPECT_NEAR(many.mean(), 0.0, 0.05);
  EXPECT_NEAR(many.squaredNorm() / many.size(), 4.0 / 3.0, 0.05);
  EXPECT_GE(many.minCoeff(), -2.0);
  EXPECT_LT(many.maxCoeff(), 2.0);
  EXPECT_LT(many.minCoeff(), -1.99);
  EXPECT_GT(many.maxCoeff(), 1.99);
  EXPECT_EQ(RandomBetas(0, 1.0, 1).size(), 0);
  EXPECT_THROW(RandomBetas(3, -1.0, 1), InputError);
}

}  // namespace
}  // namespace pina
