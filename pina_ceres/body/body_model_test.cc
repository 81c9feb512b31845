// Tests of the body model: Rodrigues, forward kinematics and skinning against
// hand-computed poses of a small synthetic body, autodiff pose Jacobians
// against central differences, .npz round trips and the errors for bad model
// files.
#include "pina_ceres/body/body_model.h"

#include <ceres/jet.h>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <fstream>
#include <random>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/io/npz.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

namespace pina {
namespace {

constexpr double kHalfPi = M_PI / 2.0;

// Test vertices of the chain body (after the 24 joint markers).
constexpr int kKneeVertex = 24;  // (2.5, 0, 0), skinned to the left knee only.
constexpr int kBlendedVertex =
    25;                          // (2.5, 0, 0), half left hip, half left knee.
constexpr int kHipVertex = 26;   // (1.5, 0, 0), skinned to the left hip only.
constexpr int kRootVertex = 27;  // (0, 0, 1), skinned to the pelvis only.

// A synthetic body whose vertex j (< 24) is the location of joint j (one-hot
// J_regressor), with the chain pelvis (0) -> left_hip (1) -> left_knee (4) ->
// left_ankle (7) on the x axis at x = 0, 1, 2, 3, everything shifted by
// `origin`.
BodyModel MakeChainModel(
    const Eigen::Vector3d& origin = Eigen::Vector3d::Zero()) {
  const int num_vertices = 28;
  BodyModel model;
  model.source = "chain";
  model.v_template.resize(num_vertices, 3);
  for (int j = 0; j < kNumJoints; ++j) {
    model.v_template.row(j) =
        Eigen::RowVector3d(-j, 0.5 * j, 5.0);  // Off the chain.
  }
  model.v_template.row(0) << 0, 0, 0;
  model.v_template.row(1) << 1, 0, 0;
  model.v_template.row(4) << 2, 0, 0;
  model.v_template.row(7) << 3, 0, 0;
  model.v_template.row(kKneeVertex) << 2.5, 0, 0;
  model.v_template.row(kBlendedVertex) << 2.5, 0, 0;
  model.v_template.row(kHipVertex) << 1.5, 0, 0;
  model.v_template.row(kRootVertex) << 0, 0, 1;
  model.v_template.rowwise() += origin.transpose();

  model.shapedirs = Eigen::MatrixXd::Zero(3 * num_vertices, 2);
  model.j_regressor = Eigen::MatrixXd::Zero(kNumJoints, num_vertices);
  for (int j = 0; j < kNumJoints; ++j) model.j_regressor(j, j) = 1.0;
  model.skinning_weights = Eigen::MatrixXd::Zero(num_vertices, kNumJoints);
  for (int j = 0; j < kNumJoints; ++j) model.skinning_weights(j, 0) = 1.0;
  model.skinning_weights(kKneeVertex, 4) = 1.0;
  model.skinning_weights(kBlendedVertex, 1) = 0.5;
  model.skinning_weights(kBlendedVertex, 4) = 0.5;
  model.skinning_weights(kHipVertex, 1) = 1.0;
  model.skinning_weights(kRootVertex, 0) = 1.0;
  model.faces.resize(1, 3);
  model.faces << kKneeVertex, kHipVertex, kRootVertex;
  model.Validate();
  return model;
}

// A random but valid body: blended weights over 3 joints, regressor mixing 3
// vertices.
BodyModel MakeRandomModel(int num_vertices,
                          int num_betas,
                          bool pose_blend_shapes,
                          int seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::uniform_int_distribution<int> vertex(0, num_vertices - 1);
  std::uniform_int_distribution<int> joint(0, kNumJoints - 1);
  BodyModel model;
  model.source = "random";
  model.v_template = Eigen::MatrixXd::Random(num_vertices, 3);
  model.shapedirs = 0.05 * Eigen::MatrixXd::Random(3 * num_vertices, num_betas);
  if (pose_blend_shapes) {
    model.posedirs =
        0.05 * Eigen::MatrixXd::Random(3 * num_vertices, kNumPoseFeatures);
  }
  model.j_regressor = Eigen::MatrixXd::Zero(kNumJoints, num_vertices);
  for (int j = 0; j < kNumJoints; ++j) {
    for (int k = 0; k < 3; ++k)
      model.j_regressor(j, vertex(rng)) += uniform(rng) + 0.1;
    model.j_regressor.row(j) /= model.j_regressor.row(j).sum();
  }
  model.skinning_weights = Eigen::MatrixXd::Zero(num_vertices, kNumJoints);
  for (int v = 0; v < num_vertices; ++v) {
    for (int k = 0; k < 3; ++k)
      model.skinning_weights(v, joint(rng)) += uniform(rng) + 0.1;
    model.skinning_weights.row(v) /= model.skinning_weights.row(v).sum();
  }
  model.faces.resize(num_vertices / 2, 3);
  for (int f = 0; f < model.faces.rows(); ++f) {
    model.faces.row(f) << vertex(rng), vertex(rng), vertex(rng);
  }
  model.Validate();
  return model;
}

void ExpectRowNear(const Eigen::MatrixXd& matrix,
                   int row,
                   const Eigen::Vector3d& expected,
                   double tolerance = 1e-12) {
  EXPECT_LT((matrix.row(row).transpose() - expected).norm(), tolerance)
      << "row " << row << " is " << matrix.row(row) << ", expected "
      << expected.transpose();
}

// ---------------------------------------------------------------------------------------
// Rodrigues

TEST(AxisAngleToRotation, MatchesEigenAndIsOrthonormal) {
  std::mt19937 rng(7);
  std::normal_distribution<double> normal(0.0, 1.5);
  for (int trial = 0; trial < 100; ++trial) {
    const Eigen::Vector3d axis_angle(normal(rng), normal(rng), normal(rng));
    const Eigen::Matrix3d rotation = AxisAngleToRotation(axis_angle.data());
    const Eigen::Matrix3d expected =
        Eigen::AngleAxisd(axis_angle.norm(), axis_angle.normalized())
            .toRotationMatrix();
    EXPECT_LT((rotation - expected).norm(), 1e-14) << axis_angle.transpose();
    EXPECT_LT(
        (rotation.transpose() * rotation - Eigen::Matrix3d::Identity()).norm(),
        1e-14);
    EXPECT_NEAR(rotation.determinant(), 1.0, 1e-14);
  }
  // 90 degrees about z maps x to y.
  const Eigen::Vector3d about_z(0, 0, kHalfPi);
  EXPECT_LT((AxisAngleToRotation(about_z.data()) * Eigen::Vector3d::UnitX() -
             Eigen::Vector3d::UnitY())
                .norm(),
            1e-15);
}

TEST(AxisAngleToRotation, SmallAndZeroAngles) {
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  EXPECT_EQ(AxisAngleToRotation(zero.data()), Eigen::Matrix3d::Identity());
  for (const double angle : {1e-12, 1e-9, 1e-8, 3e-8, 1e-6, 1e-4}) {
    const Eigen::Vector3d axis = Eigen::Vector3d(1, -2, 0.5).normalized();
    const Eigen::Vector3d axis_angle = angle * axis;
    const Eigen::Matrix3d expected =
        Eigen::AngleAxisd(angle, axis).toRotationMatrix();
    EXPECT_LT((AxisAngleToRotation(axis_angle.data()) - expected).norm(), 1e-16)
        << angle;
  }
}

TEST(AxisAngleToRotation, JetDerivativesAtZeroAreTheGenerators) {
  using Jet = ceres::Jet<double, 3>;
  const Jet axis_angle[3] = {Jet(0.0, 0), Jet(0.0, 1), Jet(0.0, 2)};
  const Eigen::Matrix<Jet, 3, 3> rotation = AxisAngleToRotation(axis_angle);
  for (int k = 0; k < 3; ++k) {
    Eigen::Matrix3d generator = Eigen::Matrix3d::Zero();  // [e_k]_x.
    const Eigen::Vector3d e = Eigen::Vector3d::Unit(k);
    generator << 0, -e.z(), e.y(), e.z(), 0, -e.x(), -e.y(), e.x(), 0;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) {
        EXPECT_EQ(rotation(r, c).a, r == c ? 1.0 : 0.0);
        EXPECT_TRUE(std::isfinite(rotation(r, c).v[k]));
        EXPECT_NEAR(rotation(r, c).v[k], generator(r, c), 1e-15) << r << c << k;
      }
    }
  }
}

TEST(AxisAngleToRotation, JetDerivativesMatchCentralDifferences) {
  using Jet = ceres::Jet<double, 3>;
  for (const Eigen::Vector3d& point : {Eigen::Vector3d(0.3, -1.2, 0.7),
                                       Eigen::Vector3d(2.5, 0.1, -0.4),
                                       Eigen::Vector3d(1e-5, 2e-5, -1e-5)}) {
    const Jet axis_angle[3] = {
        Jet(point[0], 0), Jet(point[1], 1), Jet(point[2], 2)};
    const Eigen::Matrix<Jet, 3, 3> rotation = AxisAngleToRotation(axis_angle);
    const Eigen::MatrixXd numeric = NumericJacobian(
        [](const Eigen::VectorXd& x) {
          const Eigen::Matrix3d r = AxisAngleToRotation(x.data());
          return Eigen::VectorXd(
              Eigen::Map<const Eigen::VectorXd>(r.data(), 9));
        },
        point);
    for (int entry = 0; entry < 9; ++entry) {
      for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR(
            rotation(entry % 3, entry / 3).v[k], numeric(entry, k), 1e-8);
      }
    }
  }
}

// ---------------------------------------------------------------------------------------
// Forward kinematics and skinning

// Hip and knee each 90 degrees about z, pelvis 90 degrees about x, translation
// (10, 20, 30); the expected positions are worked out by hand in the comments.
PoseVector ChainPose() {
  PoseVector pose = PoseVector::Zero();
  pose[0] = kHalfPi;          // Pelvis about x: (x, y, z) -> (x, -z, y).
  pose[3 * 1 + 2] = kHalfPi;  // Left hip about z: (x, y, z) -> (-y, x, z).
  pose[3 * 4 + 2] = kHalfPi;  // Left knee about z.
  return pose;
}

TEST(BodyPoser, ChainPoseMatchesHandComputation) {
  const BodyModel model = MakeChainModel();
  const BodyPoser poser(model, Eigen::VectorXd());
  const Eigen::Vector3d translation(10, 20, 30);
  BoneTransforms<double> bones;
  const Eigen::MatrixXd posed =
      poser.PoseVertices(ChainPose(), translation, &bones);

  // Hip vertex (1.5, 0, 0): hip turns it to j1 + Rz (0.5, 0, 0) = (1, 0.5, 0);
  // the pelvis turns that to (1, 0, 0.5); plus translation.
  ExpectRowNear(posed, kHipVertex, Eigen::Vector3d(11, 20, 30.5));
  // Knee vertex (2.5, 0, 0): knee at j1 + Rz (1, 0, 0) = (1, 1, 0); the vertex
  // at knee + Rz Rz (0.5, 0, 0) = (0.5, 1, 0); pelvis: (0.5, 0, 1).
  ExpectRowNear(posed, kKneeVertex, Eigen::Vector3d(10.5, 20, 31));
  // Half hip, half knee: the hip alone moves (2.5, 0, 0) to (1, 1.5, 0) -> (1,
  // 0, 1.5), so the blend is the average of (10.5, 20, 31) and (11, 20, 31.5).
  ExpectRowNear(posed, kBlendedVertex, Eigen::Vector3d(10.75, 20, 31.25));
  // Root vertex (0, 0, 1): pelvis about x gives (0, -1, 0).
  ExpectRowNear(posed, kRootVertex, Eigen::Vector3d(10, 19, 30));
  // The joint markers of hip and knee are skinned to the pelvis, but the bone
  // transforms themselves carry the posed joints: G_4 j_4 = posed knee = (1, 1,
  // 0) -> (1, 0, 1).
  const Eigen::Vector3d knee = bones[4] * Eigen::Vector4d(2, 0, 0, 1);
  EXPECT_LT((knee - Eigen::Vector3d(11, 20, 31)).norm(), 1e-12);
  // The ankle follows the knee: knee + Rz Rz (1, 0, 0) = (0, 1, 0); pelvis: (0,
  // 0, 1).
  const Eigen::Vector3d ankle = bones[7] * Eigen::Vector4d(3, 0, 0, 1);
  EXPECT_LT((ankle - Eigen::Vector3d(10, 20, 31)).norm(), 1e-12);

  // Single-vertex templated path agrees with the batched one.
  const PoseVector pose = ChainPose();
  for (int v = 0; v < model.num_vertices(); ++v) {
    const Eigen::Vector3d x = poser.PoseVertex(v, bones, pose.data());
    EXPECT_LT((x - posed.row(v).transpose()).norm(), 1e-12) << v;
  }
}

TEST(BodyPoser, RootRotatesAboutThePelvisJoint) {
  // Shifting the whole body shifts the result by the same amount (nothing
  // rotates about the origin).
  const Eigen::Vector3d origin(0.3, 1.0, -2.0);
  const BodyModel shifted = MakeChainModel(origin);
  const BodyModel centred = MakeChainModel();
  const Eigen::Vector3d translation(10, 20, 30);
  const Eigen::MatrixXd expected = BodyPoser(centred, Eigen::VectorXd())
                                       .PoseVertices(ChainPose(), translation)
                                       .rowwise() +
                                   origin.transpose();
  const Eigen::MatrixXd posed = BodyPoser(shifted, Eigen::VectorXd())
                                    .PoseVertices(ChainPose(), translation);
  EXPECT_LT((posed - expected).norm(), 1e-12);
  // Pelvis alone, 90 degrees about z: (1, 0, 0) from the pelvis becomes (0, 1,
  // 0).
  PoseVector pose = PoseVector::Zero();
  pose[2] = kHalfPi;
  const Eigen::MatrixXd turned =
      BodyPoser(shifted, Eigen::VectorXd())
          .PoseVertices(pose, Eigen::Vector3d::Zero());
  ExpectRowNear(turned, 1, origin + Eigen::Vector3d(0, 1, 0));
}

// The shipped body is left-right symmetric, so the mirrored pose puts every
// joint at the mirror image (x -> -x about the pelvis) of its partner's.
TEST(BodyPoser, MirroredPoseMirrorsTheDefaultBodysJoints) {
  const BodyModel body = MakeDefaultBody();
  const RestJoints rest = ComputeRestJoints(body, Eigen::VectorXd());
  PoseVector pose;
  for (int i = 0; i < kNumPoseParameters; ++i) {
    pose[i] = 0.4 * std::sin(1.7 * i + 0.3);
  }
  const PoseVector mirrored_pose = MirrorBodyPose(pose);
  const auto posed_joints = [&](const PoseVector& p) {
    BoneTransforms<double> bones;
    const Eigen::Vector3d translation = Eigen::Vector3d::Zero();
    ComputeBoneTransforms(
        body.parents, rest, p.data(), translation.data(), &bones);
    std::array<Eigen::Vector3d, kNumJoints> joints;
    for (int j = 0; j < kNumJoints; ++j) {
      joints[j] = bones[j] * rest.row(j).transpose().homogeneous();
    }
    return joints;
  };
  const auto joints = posed_joints(pose);
  const auto mirrored = posed_joints(mirrored_pose);
  const Eigen::Vector3d pelvis = joints[0];
  for (int j = 0; j < kNumJoints; ++j) {
    Eigen::Vector3d expected = joints[kMirroredJoints[j]] - pelvis;
    expected.x() = -expected.x();
    expected += pelvis;
    EXPECT_LT((mirrored[j] - expected).norm(), 1e-9) << kJointNames[j];
  }
}

TEST(BodyPoser, ZeroPoseReturnsTheShapedTemplate) {
  const BodyModel model = MakeRandomModel(50, 4, /*pose_blend_shapes=*/true, 1);
  const Eigen::VectorXd betas =
      Eigen::Vector3d(0.5, -1.0, 2.0);  // Shorter than 4 is fine.
  const BodyPoser poser(model, betas);
  const Eigen::MatrixXd shaped = ShapedVertices(model, betas);
  Eigen::MatrixXd expected = model.v_template;
  for (int v = 0; v < model.num_vertices(); ++v) {
    for (int axis = 0; axis < 3; ++axis) {
      for (int b = 0; b < 3; ++b)
        expected(v, axis) += model.shapedirs(3 * v + axis, b) * betas[b];
    }
  }
  EXPECT_LT((shaped - expected).norm(), 1e-13);
  EXPECT_GT((shaped - model.v_template).norm(), 0.1);
  EXPECT_LT((poser.shaped_vertices() - shaped).norm(), 1e-15);
  EXPECT_LT(
      (poser.PoseVertices(PoseVector::Zero(), Eigen::Vector3d::Zero()) - shaped)
          .norm(),
      1e-13);
  // Translation only moves every vertex by the same vector.
  const Eigen::Vector3d translation(0.1, -2, 3);
  EXPECT_LT((poser.PoseVertices(PoseVector::Zero(), translation) -
             (shaped.rowwise() + translation.transpose()))
                .norm(),
            1e-13);
  // Rest joints are the regressor applied to the shaped vertices.
  EXPECT_LT(
      (ComputeRestJoints(model, betas) - model.j_regressor * shaped).norm(),
      1e-13);
  EXPECT_LT((poser.rest_joints() - model.j_regressor * shaped).norm(), 1e-13);
  // More betas than the model has is a user error.
  EXPECT_THROW(ShapedVertices(model, Eigen::VectorXd::Ones(5)), InputError);
}

TEST(BodyPoser, PoseBlendShapesUseSmplFeatureOrder) {
  BodyModel model = MakeChainModel();
  model.posedirs =
      Eigen::MatrixXd::Zero(3 * model.num_vertices(), kNumPoseFeatures);
  // Feature 1 is (R_1 - I)(0, 1) of the left hip; feature 43 = 9 * (5 - 1) + 3
  // * 2 + 1 is (R_5 - I)(2, 1) of the right knee.
  model.posedirs(3 * kRootVertex + 0, 1) = 0.2;
  model.posedirs(3 * kRootVertex + 2, 43) = 0.3;
  model.Validate();
  PoseVector pose = PoseVector::Zero();
  pose[3 * 1 + 2] = kHalfPi;  // Hip about z: R(0, 1) = -1.
  pose[3 * 5 + 0] = kHalfPi;  // Right knee about x: R(2, 1) = +1.
  const PoseFeature<double> feature = ComputePoseFeature(pose.data());
  ASSERT_EQ(feature.size(), 207);
  EXPECT_NEAR(feature[0], -1.0, 1e-15);  // cos(90) - 1.
  EXPECT_NEAR(feature[1], -1.0, 1e-15);
  EXPECT_NEAR(feature[3], 1.0, 1e-15);  // R_1(1, 0).
  EXPECT_NEAR(feature[43], 1.0, 1e-15);
  EXPECT_NEAR(feature[9], 0.0, 1e-15);  // Joint 2 not rotated.

  const BodyPoser poser(model, Eigen::VectorXd());
  const Eigen::MatrixXd posed =
      poser.PoseVertices(pose, Eigen::Vector3d::Zero());
  // The root vertex (0, 0, 1) does not move with hip or knee; only the blend
  // shapes act.
  ExpectRowNear(posed, kRootVertex, Eigen::Vector3d(-0.2, 0, 1.3), 1e-15);
  BoneTransforms<double> bones;
  ComputeBoneTransforms(model.parents,
                        poser.rest_joints(),
                        pose.data(),
                        Eigen::Vector3d::Zero().eval().data(),
                        &bones);
  const Eigen::Vector3d single =
      poser.PoseVertex(kRootVertex, bones, pose.data());
  EXPECT_LT((single - Eigen::Vector3d(-0.2, 0, 1.3)).norm(), 1e-15);
}

TEST(BodyPoser, PosedMeshHasModelFaces) {
  const BodyModel model = MakeChainModel();
  const BodyPoser poser(model, Eigen::VectorXd());
  const TriangleMesh mesh =
      poser.PosedMesh(ChainPose(), Eigen::Vector3d(10, 20, 30));
  ASSERT_EQ(mesh.num_vertices(), model.num_vertices());
  ASSERT_EQ(mesh.num_faces(), 1);
  EXPECT_EQ(mesh.faces[0],
            Eigen::Vector3i(kKneeVertex, kHipVertex, kRootVertex));
  EXPECT_LT((mesh.vertices[kKneeVertex] - Eigen::Vector3d(10.5, 20, 31)).norm(),
            1e-12);
}

// Posed vertices as a function of the 72 pose and 3 translation parameters.
Eigen::VectorXd PosedVector(const BodyPoser& poser,
                            const Eigen::VectorXd& parameters) {
  const PoseVector pose = parameters.head<kNumPoseParameters>();
  const Eigen::MatrixXd posed = poser.PoseVertices(pose, parameters.tail<3>());
  const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>
      row_major = posed;
  return Eigen::Map<const Eigen::VectorXd>(row_major.data(), row_major.size());
}

TEST(BodyPoser, JetPoseJacobianMatchesCentralDifferences) {
  constexpr int kNumParameters = kNumPoseParameters + 3;
  using Jet = ceres::Jet<double, kNumParameters>;
  const BodyModel model = MakeRandomModel(30, 3, /*pose_blend_shapes=*/true, 2);
  const BodyPoser poser(model, Eigen::Vector3d(0.3, 0.2, -0.5));
  std::mt19937 rng(3);
  std::normal_distribution<double> normal(0.0, 0.6);
  for (int trial = 0; trial < 4; ++trial) {
    Eigen::VectorXd parameters = Eigen::VectorXd::Zero(kNumParameters);
    if (trial > 0) {  // Trial 0: the zero pose.
      for (int i = 0; i < kNumParameters; ++i) parameters[i] = normal(rng);
    }
    std::vector<Jet> jets(kNumParameters);
    for (int i = 0; i < kNumParameters; ++i) jets[i] = Jet(parameters[i], i);
    BoneTransforms<Jet> bones;
    ComputeBoneTransforms(model.parents,
                          poser.rest_joints(),
                          jets.data(),
                          jets.data() + kNumPoseParameters,
                          &bones);
    const PoseFeature<Jet> feature = ComputePoseFeature(jets.data());
    Eigen::MatrixXd autodiff(3 * model.num_vertices(), kNumParameters);
    Eigen::VectorXd values(3 * model.num_vertices());
    for (int v = 0; v < model.num_vertices(); ++v) {
      const Eigen::Matrix<Jet, 3, 1> x = poser.PoseVertex(v, bones, feature);
      for (int axis = 0; axis < 3; ++axis) {
        values[3 * v + axis] = x[axis].a;
        autodiff.row(3 * v + axis) = x[axis].v.transpose();
      }
    }
    const Eigen::VectorXd expected_values = PosedVector(poser, parameters);
    EXPECT_LT((values - expected_values).cwiseAbs().maxCoeff(), 1e-12);
    const Eigen::MatrixXd numeric = NumericJacobian(
        [&](const Eigen::VectorXd& x) { return PosedVector(poser, x); },
        parameters);
    const Eigen::MatrixXd error =
        (autodiff - numeric)
            .cwiseAbs()
            .cwiseQuotient((numeric.cwiseAbs().array() + 1.0).matrix());
    EXPECT_LT(error.maxCoeff(), 1e-6) << "trial " << trial;
    EXPECT_GT(autodiff.cwiseAbs().maxCoeff(), 0.1);  // Not trivially zero.
  }
}

// ---------------------------------------------------------------------------------------
// Files

void ExpectSameModel(const BodyModel& a, const BodyModel& b) {
  EXPECT_EQ(a.v_template, b.v_template);  // Bit-exact.
  EXPECT_EQ(a.shapedirs, b.shapedirs);
  EXPECT_EQ(a.posedirs.size(), b.posedirs.size());
  if (a.posedirs.size() > 0) {
    EXPECT_EQ(a.posedirs, b.posedirs);
  }
  EXPECT_EQ(a.j_regressor, b.j_regressor);
  EXPECT_EQ(a.skinning_weights, b.skinning_weights);
  EXPECT_EQ(a.parents, b.parents);
  EXPECT_EQ(a.faces, b.faces);
}

TEST(BodyModelFile, RoundTripIsBitExact) {
  const std::string dir = MakeTestDir();
  for (const bool pose_blend_shapes : {true, false}) {
    const BodyModel model = MakeRandomModel(40, 5, pose_blend_shapes, 4);
    const std::string path = JoinPath(dir, "body.npz");
    WriteBodyModel(path, model);
    const BodyModel read = ReadBodyModel(path);
    EXPECT_EQ(read.source, path);
    ExpectSameModel(model, read);
    EXPECT_EQ(LoadBodyModelOrDefault(path).v_template, model.v_template);
  }
}

TEST(BodyModelFile, ReadsSmplDtypes) {
  // float32 arrays, uint32 faces and kintree_table with the root stored as
  // 4294967295.
  const std::string dir = MakeTestDir();
  const std::string path = JoinPath(dir, "smpl_like.npz");
  const BodyModel model = MakeRandomModel(30, 2, true, 5);
  WriteBodyModel(path, model);
  NpzArchive arrays = ReadNpz(path);
  for (const char* name :
       {"v_template", "shapedirs", "posedirs", "J_regressor", "weights"}) {
    arrays.at(name).dtype = "<f4";
  }
  arrays.at("f").dtype = "<u4";
  NpyArray& kintree = arrays.at("kintree_table");
  kintree.dtype = "<u4";
  ASSERT_EQ(kintree.values[0], -1.0);
  kintree.values[0] = 4294967295.0;
  arrays["bs_style"].dtype = "|u1";  // Unrelated extra array.
  arrays["bs_style"].shape = {3};
  arrays["bs_style"].values = {108, 98, 115};
  WriteNpz(path, arrays);

  const BodyModel read = ReadBodyModel(path);
  EXPECT_EQ(read.parents, kSmplParents);
  EXPECT_EQ(read.faces, model.faces);
  EXPECT_EQ(read.v_template, model.v_template.cast<float>().cast<double>());
  EXPECT_EQ(read.posedirs, model.posedirs.cast<float>().cast<double>());
  EXPECT_LT(
      (read.skinning_weights - model.skinning_weights).cwiseAbs().maxCoeff(),
      1e-7);
}

TEST(BodyModelFile, DefaultBodyRoundTrip) {
  DefaultBodyOptions options;
  options.voxel_size =
      0.05;  // Coarse: keeps the test fast; the layout is the same.
  const BodyModel model = MakeDefaultBody(options);
  model.Validate();
  EXPECT_EQ(model.parents, kSmplParents);
  const std::string path = JoinPath(MakeTestDir(), "default.npz");
  WriteBodyModel(path, model);
  ExpectSameModel(model, ReadBodyModel(path));
}

class BadBodyModelFile : public testing::Test {
 protected:
  void SetUp() override {
    dir_ = MakeTestDir();
    path_ = JoinPath(dir_, "body.npz");
    WriteBodyModel(path_, MakeRandomModel(30, 3, true, 6));
    arrays_ = ReadNpz(path_);
  }

  // Writes the (modified) arrays and returns the message ReadBodyModel throws.
  std::string ReadError() {
    WriteNpz(path_, arrays_);
    return InputErrorMessage([&] { ReadBodyModel(path_); });
  }

  void ExpectReadErrorContains(const std::vector<std::string>& parts) {
    const std::string message = ReadError();
    EXPECT_NE(message.find(path_ + ": "), std::string::npos) << message;
    for (const std::string& part : parts) {
      EXPECT_NE(message.find(part), std::string::npos)
          << "'" << part << "' not in: " << message;
    }
  }

  std::string dir_, path_;
  NpzArchive arrays_;
};

TEST_F(BadBodyModelFile, MissingArray) {
  arrays_.erase("J_regressor");
  ExpectReadErrorContains({"missing array 'J_regressor'", "(24, V)"});
}

TEST_F(BadBodyModelFile, WrongShapes) {
  NpyArray& weights = arrays_.at("weights");
  weights.shape = {30, 23};
  weights.values.resize(30 * 23);
  ExpectReadErrorContains(
      {"array 'weights' has shape (30, 23)", "(V, 24) = (30, 24)"});
  SetUp();
  arrays_.at("shapedirs").shape = {30, 9};
  ExpectReadErrorContains(
      {"array 'shapedirs' has shape (30, 9)", "(V, 3, B) = (30, 3, -1)"});
  SetUp();
  arrays_.at("posedirs").shape = {90, 207};
  ExpectReadErrorContains({"array 'posedirs'", "(V, 3, 207)"});
  SetUp();
  arrays_.at("J_regressor").shape = {30, 24};  // Transposed.
  ExpectReadErrorContains(
      {"array 'J_regressor' has shape (30, 24)", "(24, V) = (24, 30)"});
}

TEST_F(BadBodyModelFile, NonFiniteValues) {
  arrays_.at("v_template").values[7] = std::nan("");
  ExpectReadErrorContains({"'v_template'", "non-finite", "row 2, column 1"});
  SetUp();
  arrays_.at("shapedirs").values[5] = INFINITY;
  ExpectReadErrorContains({"'shapedirs'", "non-finite"});
}

TEST_F(BadBodyModelFile, WeightsNotSummingToOne) {
  for (int j = 0; j < kNumJoints; ++j)
    arrays_.at("weights").values[3 * kNumJoints + j] *= 0.5;
  ExpectReadErrorContains({"'weights'", "vertex 3", "sum to 0.5"});
}

TEST_F(BadBodyModelFile, BadTreeAndFaces) {
  arrays_.at("kintree_table").values[3] = 5;  // Joint 3's parent after it.
  ExpectReadErrorContains({"kintree_table", "joint 3 (spine1) has parent 5"});
  SetUp();
  arrays_.at("kintree_table").values[kNumJoints + 2] =
      1;  // Joint 1 listed twice.
  ExpectReadErrorContains({"kintree_table", "once each"});
  SetUp();
  arrays_.at("f").values[4] = 30;
  ExpectReadErrorContains({"array 'f'", "face 1", "index 30"});
  SetUp();
  arrays_.at("f").dtype =
      "<f8";  // Face indices as floats are accepted if integral.
  arrays_.at("f").values[2] = 1.5;
  ExpectReadErrorContains({"array 'f'", "non-integer"});
}

TEST_F(BadBodyModelFile, TruncatedAndMissingFiles) {
  const std::string bytes = ReadFileToString(path_);
  for (const size_t length :
       {size_t{0}, size_t{100}, bytes.size() / 2, bytes.size() - 1}) {
    {
      std::ofstream stream(path_, std::ios::binary | std::ios::trunc);
      stream.write(bytes.data(), static_cast<std::streamsize>(length));
    }
    const std::string message =
        InputErrorMessage([&] { ReadBodyModel(path_); });
    EXPECT_NE(message.find(path_), std::string::npos) << message;
  }
  const std::string missing = JoinPath(dir_, "missing.npz");
  EXPECT_NE(
      InputErrorMessage([&] { LoadBodyModelOrDefault(missing); }).find(missing),
      std::string::npos);
}

}  // namespace
}  // namespace pina
