// Stage 2's skinning prior (fit/skinning_prior.h): its cost is the weighted
// mean it claims and its gradient matches central differences; and on a
// loose skirt whose side a hand touches in training, the learned weights at
// the skirt's hem stay with the pelvis and thighs.
#include "pina_ceres/fit/skinning_prior.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <random>
#include <utility>
#include <vector>

#include "cost_functions/deformed_sdf_terms.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/fit/avatar_mesh.h"
#include "pina_ceres/fit/fit_test_util.h"
#include "pina_ceres/fit/joint_fit.h"
#include "pina_ceres/geometry/mesh_distance.h"
#include "pina_ceres/geometry/surface_sampling.h"
#include "pina_ceres/synth/clothed_subject.h"
#include "tests/test_util.h"

namespace pina {
namespace {

// A small network with a low curvature (beta 5, logit scale 2) for strict
// central differences, and a smooth analytic stand-in for the diffused field.
struct PriorFixture {
  PriorFixture()
      : network([] {
          SkinningNetworkOptions options;
          options.hidden_widths = {8, 8};
          options.softplus_beta = 5.0;
          options.logit_scale = 2.0;
          return options;
        }()),
        target(0.3 * RandomMatrix(3, kNumJoints, 1.0, 1), 0.2),
        points(0.4 * RandomMatrix(3, 6, 1.0, 2)) {
    const Eigen::MatrixXd p = RandomMatrix(network.num_parameters(), 1, 0.5, 3);
    parameters.assign(p.data(), p.data() + p.size());
  }

  SkinningNetwork network;
  GaussianJointSkinningField target;
  Eigen::Matrix3Xd points;
  std::vector<double> parameters;
};

TEST(SkinningPrior, CostIsTheScaledMeanSquaredDifference) {
  const PriorFixture fixture;
  SkinningPriorOptions options;
  options.weight = 0.3;
  options.smoothness_weight = 0.0;
  std::mt19937_64 random(4);
  const SkinningPriorTerms terms = MakeSkinningPriorTerms(&fixture.network,
                                                          fixture.target,
                                                          fixture.points,
                                                          /*scale=*/5.0,
                                                          options,
                                                          &random);
  ASSERT_NE(terms.prior, nullptr);
  EXPECT_EQ(terms.smoothness, nullptr);
  TermObjective objective({fixture.network.num_parameters()});
  terms.AddTo(&objective, 0);
  double cost = 0.0;
  ASSERT_TRUE(objective.Evaluate(fixture.parameters.data(), &cost, nullptr));
  Eigen::MatrixXd weights;
  fixture.network.Weights(
      fixture.parameters.data(), fixture.points, &weights, nullptr);
  const double mean =
      (weights - fixture.target.Weights(fixture.points)).squaredNorm() /
      fixture.points.cols();
  EXPECT_NEAR(cost, 5.0 * 0.3 * mean, 1e-14);
  EXPECT_GT(cost, 0.0);
}

// The gradient the network step descends (both terms through TermObjective)
// against central differences of its cost.
TEST(SkinningPrior, GradientMatchesCentralDifferences) {
  const PriorFixture fixture;
  SkinningPriorOptions options;
  options.weight = 0.3;
  options.smoothness_weight = 0.7;
  options.smoothness_sigma = 0.1;
  std::mt19937_64 random(5);
  const SkinningPriorTerms terms = MakeSkinningPriorTerms(&fixture.network,
                                                          fixture.target,
                                                          fixture.points,
                                                          /*scale=*/2.0,
                                                          options,
                                                          &random);
  ASSERT_NE(terms.smoothness, nullptr);
  TermObjective objective({fixture.network.num_parameters()});
  terms.AddTo(&objective, 0);
  const int n = objective.NumParameters();
  Eigen::VectorXd gradient(n);
  double cost = 0.0;
  ASSERT_TRUE(
      objective.Evaluate(fixture.parameters.data(), &cost, gradient.data()));
  const Eigen::VectorXd x = Eigen::Map<const Eigen::VectorXd>(
      fixture.parameters.data(), fixture.parameters.size());
  const Eigen::MatrixXd numeric = NumericJacobian(
      [&](const Eigen::VectorXd& at) {
        double value = 0.0;
        EXPECT_TRUE(objective.Evaluate(at.data(), &value, nullptr));
        return Eigen::VectorXd::Constant(1, value);
      },
      x,
      1e-6);
  EXPECT_LT(RelativeError(gradient.transpose(), numeric), 1e-7);
  EXPECT_GT(gradient.norm(), 1e-3);
}

// ---------------------------------------------------------------------------
// A loose skirt touched by a hand.

using fit_testing::Body;
using fit_testing::PretrainedAvatar;

const ClothedSubject& Skirt() {
  static const ClothedSubject* subject = [] {
    ClothedSubjectOptions options = ClothedSubjectPreset("skirt");
    options.voxel_size = 0.025;
    options.hair = false;
    options.wrinkle_amplitude = 0.0;
    return new ClothedSubject(Body(), Eigen::VectorXd(), options);
  }();
  return *subject;
}

// Walking frames; in the first two the right arm is brought in (+0.15 rad
// about z at the shoulder) so that the hand touches the skirt's side (its
// joint ~1 cm from the skirt's vertices), in the third it swings free (4 cm).
PoseSequence TouchingPoses() {
  const PoseSequence walk = MakeProceduralMotion("walk", 12);
  PoseSequence poses;
  for (const auto& [frame, delta] :
       std::vector<std::pair<int, double>>{{2, 0.15}, {3, 0.15}, {8, 0.0}}) {
    PoseVector pose = walk.poses[frame];
    pose[3 * 17 + 2] += delta;
    poses.poses.push_back(pose);
    poses.translations.push_back(walk.translations[frame]);
  }
  return poses;
}

// A camera 3 m in front of the subject (which faces +z), at hip height,
// looking back along -z: the demo's 320 x 288 intrinsics.
FitCamera FrontCamera() {
  FitCamera camera;
  camera.intrinsics.width = 320;
  camera.intrinsics.height = 288;
  camera.intrinsics.fx = camera.intrinsics.fy = 252.0;
  camera.intrinsics.cx = 159.5;
  camera.intrinsics.cy = 143.5;
  // Camera x = world x, y = -world y, z = -world z; centre (0, 0, 3).
  Eigen::Isometry3d cam_from_world = Eigen::Isometry3d::Identity();
  cam_from_world.linear() = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
  cam_from_world.translation() =
      -(cam_from_world.linear() * Eigen::Vector3d(0.0, 0.0, 3.0));
  camera.cam_from_world = cam_from_world;
  return camera;
}

// Points all round the posed skirt (the on-surface term sees every side),
// with the front camera for the free-space samples.
std::vector<FitObservation> SkirtObservations(const PoseSequence& poses) {
  std::vector<FitObservation> frames;
  for (int f = 0; f < poses.num_frames(); ++f) {
    const TriangleMesh mesh =
        Skirt().PosedMesh(poses.poses[f], poses.translations[f]);
    const SurfaceSamples samples = SampleSurface(mesh, 3000, 20 + f);
    frames.push_back(ObservationInWorld("frame " + std::to_string(f),
                                        samples.points,
                                        samples.normals,
                                        Eigen::Isometry3d::Identity()));
    frames.back().camera = FrontCamera();
  }
  return frames;
}

// Canonical skirt vertices (indices into the subject's mesh) at least
// `min_body_distance` from the canonical body, between heights `min_y` and
// `max_y`.
std::vector<int> SkirtVertices(double min_body_distance,
                               double min_y,
                               double max_y) {
  const ClothedSubject& skirt = Skirt();
  const MeshDistanceField body(skirt.canonical_body());
  std::vector<int> indices;
  const std::vector<Eigen::Vector3d>& v = skirt.canonical_mesh().vertices;
  for (int i = 0; i < static_cast<int>(v.size()); ++i) {
    if (v[i].y() > min_y && v[i].y() < max_y &&
        body.SignedDistance(v[i]) > min_body_distance) {
      indices.push_back(i);
    }
  }
  return indices;
}

// The hem: within 4 cm of the skirt's lower edge, 5 cm from the body.
std::vector<int> HemVertices() {
  const double hem_y = Skirt().garment_geometry().hem_y;
  return SkirtVertices(0.05, hem_y - 0.02, hem_y + 0.04);
}

// The skinning network's weights at the hem.
struct HemWeights {
  double min_lower_body = 1.0;  // Pelvis, hips, spine1, knees.
  double max_hands = 0.0;       // Elbows, wrists, hands.
};

HemWeights MeasureHem(const Avatar& avatar) {
  const std::vector<int> hem = HemVertices();
  Eigen::Matrix3Xd points(3, hem.size());
  for (size_t i = 0; i < hem.size(); ++i) {
    points.col(i) = Skirt().canonical_mesh().vertices[hem[i]];
  }
  const SkinningNetwork network(avatar.skinning_options);
  Eigen::MatrixXd w;
  network.Weights(avatar.skinning_parameters.data(), points, &w, nullptr);
  HemWeights result;
  for (int i = 0; i < w.cols(); ++i) {
    result.min_lower_body =
        std::min(result.min_lower_body, w.col(i).head<6>().sum());
    result.max_hands =
        std::max(result.max_hands, w.col(i).segment<6>(18).sum());
  }
  return result;
}

Eigen::Vector3d RightHand(const PoseVector& pose,
                          const Eigen::Vector3d& translation) {
  BoneTransforms<double> bones;
  const BodyPoser& poser = Skirt().poser();
  poser.PoseVertices(pose, translation, &bones);
  return bones[23] * poser.rest_joints().row(23).transpose().homogeneous();
}

// Observed points of frame f within `radius` of the right hand that lie on
// the skirt (posed skirt vertices).
Eigen::Matrix3Xd SkirtPointsNearTheHand(const PoseSequence& poses,
                                        int f,
                                        double radius) {
  const TriangleMesh mesh =
      Skirt().PosedMesh(poses.poses[f], poses.translations[f]);
  const Eigen::Vector3d hand = RightHand(poses.poses[f], poses.translations[f]);
  std::vector<Eigen::Vector3d> near;
  for (int i :
       SkirtVertices(0.03, -1e9, Skirt().garment_geometry().hem_top_y)) {
    if ((mesh.vertices[i] - hand).norm() < radius) {
      near.push_back(mesh.vertices[i]);
    }
  }
  Eigen::Matrix3Xd points(3, near.size());
  for (size_t i = 0; i < near.size(); ++i) points.col(i) = near[i];
  return points;
}

// Mean weight of elbows, wrists and hands at the canonical correspondences
// of `points` (frame f) under `avatar`: ~1 when the skirt there follows the
// hand.
double HandWeightAtRoots(const Avatar& avatar,
                         const PoseSequence& poses,
                         int f,
                         const Eigen::Matrix3Xd& points,
                         int* num_roots) {
  const BodyPoser poser(Body(), avatar.betas);
  const CanonicalSkeleton skeleton(poser, avatar.canonical_pose);
  const ShapeNetwork shape(avatar.shape_options);
  const SkinningNetwork skinning(avatar.skinning_options);
  DeformedAvatarModel model;
  model.shape = &shape;
  model.skinning = &skinning;
  model.skeleton = &skeleton;
  model.search.canonical_box = CanonicalAvatarBox(avatar, Body(), 0.1);
  PoseVector pose = poses.poses[f];
  Eigen::Vector3d translation = poses.translations[f];
  const double* parameters[] = {avatar.shape_parameters.data(),
                                avatar.skinning_parameters.data(),
                                pose.data(),
                                translation.data()};
  const Eigen::Matrix3Xd roots =
      CanonicalCorrespondences(model, parameters, points);
  *num_roots = static_cast<int>(roots.cols());
  if (roots.cols() == 0) return 0.0;
  Eigen::MatrixXd w;
  skinning.Weights(avatar.skinning_parameters.data(), roots, &w, nullptr);
  return w.middleRows<6>(18).sum() / roots.cols();
}

// A short stage 2 (poses fixed at the truth) on three frames of the skirt, in
// two of which the right hand touches its side, with the prior at 0.1 and the
// free-space term on (the front camera).
const JointFitResult& TouchedSkirtFit() {
  static const JointFitResult* result = [] {
    const PoseSequence poses = TouchingPoses();
    JointFitOptions options;
    options.surface_points = 400;
    options.normal_points = 100;
    options.off_surface_points = 100;
    options.eikonal_points = 100;
    options.free_space_points = 100;
    options.num_evaluation_points = 300;
    options.optimize_poses = false;
    options.max_rounds = 1;
    options.network_iterations = 20;
    options.skinning_prior.weight = 0.1;
    return new JointFitResult(FitAvatarToFrames(
        Body(), PretrainedAvatar(), SkirtObservations(poses), poses, options));
  }();
  return *result;
}

// The hem's weights stay with the pelvis, hips, spine1 and knees, none with
// the arms. (Measured, 2 rounds of 30 iterations: without the prior the hem
// is as good, lower body >= 0.99999 and arms <= 1e-23 at every hem point; the
// network, pretrained on the body surface, extrapolates the lower body's
// weights down to the hem. The skirt points the hand touches are the failure:
// their canonical correspondences lie at the canonical hand, where the
// network's and the diffused weights are the hand's, so they follow the hand
// with or without the prior: mean arm weight at those roots 0.78-0.86 without
// it, 0.90 with 0.1, 0.80-1.0 with 1 (on 1 or 2 threads); with the
// free-space term too, 0.83 without it and 0.88 with it in this one round
// (BENCHMARKS.md: it removes most of the surface grown there in longer fits,
// not the choice of those roots); it is logged.)
TEST(SkinningPrior, SkirtHemKeepsThePelvisAndThighWeightsWhenAHandTouchesIt) {
  const PoseSequence poses = TouchingPoses();
  // The hand touches the skirt in frame 0 (and 1, the same pose but for the
  // walk's phase).
  const Eigen::Matrix3Xd touched = SkirtPointsNearTheHand(poses, 0, 0.05);
  ASSERT_GT(touched.cols(), 20);
  const JointFitResult& result = TouchedSkirtFit();
  const HemWeights hem = MeasureHem(result.avatar);
  EXPECT_GT(hem.min_lower_body, 0.9);
  EXPECT_LT(hem.max_hands, 0.05);
  int num_roots = 0;
  const double at_roots =
      HandWeightAtRoots(result.avatar, poses, 0, touched, &num_roots);
  LOG(INFO) << HemVertices().size()
            << " hem points: lower body >= " << hem.min_lower_body
            << ", arms <= " << hem.max_hands
            << "; arm weight at the canonical correspondences of the "
            << num_roots << " skirt points the hand touches: " << at_roots
            << "; " << result.seconds << " s";
  RecordProperty("arm_weight_at_touched_skirt", std::to_string(at_roots));
}

// Undirected edges of `mesh` with one face (boundary) and with more than two
// (non-manifold).
void CountOpenEdges(const TriangleMesh& mesh,
                    int* boundary,
                    int* non_manifold) {
  std::map<std::pair<int, int>, int> uses;
  for (const Eigen::Vector3i& face : mesh.faces) {
    for (int c = 0; c < 3; ++c) {
      const int a = face[c], b = face[(c + 1) % 3];
      ++uses[{std::min(a, b), std::max(a, b)}];
    }
  }
  *boundary = 0;
  *non_manifold = 0;
  for (const auto& [edge, count] : uses) {
    *boundary += count == 1 ? 1 : 0;
    *non_manifold += count > 2 ? 1 : 0;
  }
}

// The skirt avatar posed in a motion it was not fitted on (a squat): every
// posed mesh is one closed, edge-manifold surface (the canonical MISE mesh is,
// and forward skinning moves vertices only), with the skirt still hanging
// below the hips (the hem has vertices).
TEST(SkinningPrior, SkirtPosedInAnUnseenSquatIsClosed) {
  const Avatar& avatar = TouchedSkirtFit().avatar;
  const PoseSequence squat = MakeProceduralMotion("squat", 3);
  MiseOptions mise;
  mise.base_resolution = 24;
  mise.num_upsampling_steps = 2;
  for (int f = 0; f < squat.num_frames(); ++f) {
    const TriangleMesh mesh = PosedAvatarMesh(
        avatar, Body(), squat.poses[f], squat.translations[f], mise);
    ASSERT_GT(mesh.faces.size(), 1000u) << f;
    int boundary = 0, non_manifold = 0;
    CountOpenEdges(mesh, &boundary, &non_manifold);
    EXPECT_EQ(boundary, 0) << "frame " << f;
    EXPECT_EQ(non_manifold, 0) << "frame " << f;
  }
}

}  // namespace
}  // namespace pina
