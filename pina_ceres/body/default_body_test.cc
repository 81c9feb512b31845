// Tests of the procedurally generated default body.
#include "pina_ceres/body/default_body.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <map>
#include <utility>

namespace pina {
namespace {

// Built once: MakeDefaultBody takes a fraction of a second but many tests use
// it.
const BodyModel& Body() {
  static const BodyModel* const model = new BodyModel(MakeDefaultBody());
  return *model;
}

Eigen::Vector3d Vertex(const Eigen::MatrixXd& vertices, int v) {
  return vertices.row(v).transpose();
}

Eigen::MatrixXd Shaped(const BodyModel& model, const Eigen::VectorXd& betas) {
  const Eigen::VectorXd flat = model.shapedirs * betas;
  Eigen::MatrixXd vertices = model.v_template;
  for (int v = 0; v < model.num_vertices(); ++v) {
    vertices.row(v) += flat.segment<3>(3 * v).transpose();
  }
  return vertices;
}

Eigen::VectorXd Beta(int index, double value) {
  Eigen::VectorXd betas = Eigen::VectorXd::Zero(kNumDefaultBodyBetas);
  betas[index] = value;
  return betas;
}

// Every directed edge once and its reverse once: closed, manifold, consistently
// oriented.
void ExpectClosedManifold(const Eigen::MatrixXi& faces, int num_vertices) {
  std::map<std::pair<int, int>, int> directed;
  std::vector<int> used(num_vertices, 0);
  for (int f = 0; f < faces.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      ++directed[{faces(f, c), faces(f, (c + 1) % 3)}];
      used[faces(f, c)] = 1;
    }
  }
  int num_bad = 0;
  for (const auto& [edge, count] : directed) {
    const auto reverse = directed.find({edge.second, edge.first});
    if (count != 1 || reverse == directed.end() || reverse->second != 1)
      ++num_bad;
  }
  EXPECT_EQ(num_bad, 0);
  EXPECT_EQ(std::count(used.begin(), used.end(), 0), 0)
      << "unreferenced vertices";
  // One closed surface of genus 0.
  const int euler = num_vertices - static_cast<int>(directed.size()) / 2 +
                    static_cast<int>(faces.rows());
  EXPECT_EQ(euler, 2);
}

double Volume(const Eigen::MatrixXd& vertices, const Eigen::MatrixXi& faces) {
  double volume = 0.0;
  for (int f = 0; f < faces.rows(); ++f) {
    volume += Vertex(vertices, faces(f, 0))
                  .dot(Vertex(vertices, faces(f, 1))
                           .cross(Vertex(vertices, faces(f, 2)))) /
              6.0;
  }
  return volume;
}

TEST(DefaultBody, ArraysHaveSmplLayout) {
  const BodyModel& model = Body();
  const int V = model.num_vertices();
  EXPECT_GE(V, 5000);
  EXPECT_LE(V, 10000);
  EXPECT_EQ(model.v_template.cols(), 3);
  EXPECT_EQ(model.faces.cols(), 3);
  EXPECT_EQ(model.shapedirs.rows(), 3 * V);
  EXPECT_EQ(model.shapedirs.cols(), kNumDefaultBodyBetas);
  EXPECT_EQ(model.posedirs.size(), 0);
  EXPECT_FALSE(model.has_pose_blend_shapes());
  EXPECT_EQ(model.j_regressor.rows(), kNumJoints);
  EXPECT_EQ(model.j_regressor.cols(), V);
  EXPECT_EQ(model.skinning_weights.rows(), V);
  EXPECT_EQ(model.skinning_weights.cols(), kNumJoints);
  EXPECT_EQ(model.parents, kSmplParents);
  EXPECT_EQ(model.source, "default");
  EXPECT_TRUE(model.v_template.allFinite());
  EXPECT_TRUE(model.shapedirs.allFinite());
  EXPECT_TRUE(model.j_regressor.allFinite());
  EXPECT_TRUE(model.skinning_weights.allFinite());
  EXPECT_GE(model.faces.minCoeff(), 0);
  EXPECT_LT(model.faces.maxCoeff(), V);
}

TEST(DefaultBody, MeshIsClosedManifoldOutward) {
  const BodyModel& model = Body();
  ExpectClosedManifold(model.faces, model.num_vertices());
  // Outward orientation and a human volume (about 60-80 litres).
  const double volume = Volume(model.v_template, model.faces);
  EXPECT_GT(volume, 0.05);
  EXPECT_LT(volume, 0.09);
  // No slivers (marching tetrahedra makes them; any non-affine shape or pose
  // displacement flips them): every angle at least 10 degrees.
  double min_angle = M_PI;
  for (int f = 0; f < model.faces.rows(); ++f) {
    for (int c = 0; c < 3; ++c) {
      const Eigen::Vector3d corner =
          Vertex(model.v_template, model.faces(f, c));
      const Eigen::Vector3d u =
          Vertex(model.v_template, model.faces(f, (c + 1) % 3)) - corner;
      const Eigen::Vector3d v =
          Vertex(model.v_template, model.faces(f, (c + 2) % 3)) - corner;
      min_angle = std::min(min_angle, std::atan2(u.cross(v).norm(), u.dot(v)));
    }
  }
  EXPECT_GT(min_angle * 180.0 / M_PI, 10.0);
}

TEST(DefaultBody, HumanProportionsInTPose) {
  const BodyModel& model = Body();
  const Eigen::Vector3d min_corner =
      model.v_template.colwise().minCoeff().transpose();
  const Eigen::Vector3d max_corner =
      model.v_template.colwise().maxCoeff().transpose();
  const double height = max_corner.y() - min_corner.y();
  EXPECT_GT(height, 1.6);
  EXPECT_LT(height, 1.85);
  EXPECT_NEAR(min_corner.y(), -1.2, 0.03);  // Soles.
  // T-pose arm span about equal to the height; left/right symmetric.
  EXPECT_NEAR(max_corner.x() - min_corner.x(), height, 0.12);
  EXPECT_NEAR(max_corner.x(), -min_corner.x(), 0.01);
  // Depth (z) much smaller than width.
  EXPECT_LT(max_corner.z() - min_corner.z(), 0.45);
}

TEST(DefaultBody, SkinningWeightsAreConvexAndFollowTheBones) {
  const BodyModel& model = Body();
  const Eigen::MatrixXd& w = model.skinning_weights;
  EXPECT_GE(w.minCoeff(), 0.0);
  EXPECT_LT((w.rowwise().sum().array() - 1.0).abs().maxCoeff(), 1e-9);

  const RestJoints joints = DefaultBodyRestJoints();
  // Vertices near the middle third of a bone belong to it. Limbs: the third is
  // measured along the bone, within 10 cm of its axis. The neck and the trunk
  // are upright columns while their bones lean (SMPL's head joint sits 5 cm in
  // front of the neck joint, 34 degrees off vertical), so there the third is
  // measured by height: a slab perpendicular to the leaning neck bone would
  // reach the back of the skull, up to 3 cm above the head joint, which has to
  // move with the head. The trunk is 20-30 cm deep and wide, so spine1 is
  // checked within 20 cm of its axis, on the front and back of the belly
  // (within 10 cm of the midline).
  struct Bone {
    int joint, child;
    double max_distance;
    bool by_height;
  };
  const std::vector<Bone> bones = {{1, 4, 0.1, false},
                                   {2, 5, 0.1, false},
                                   {4, 7, 0.1, false},
                                   {5, 8, 0.1, false},
                                   {16, 18, 0.1, false},
                                   {17, 19, 0.1, false},
                                   {18, 20, 0.1, false},
                                   {19, 21, 0.1, false},
                                   {12, 15, 0.1, true},
                                   {3, 6, 0.2, true}};
  for (const Bone& bone : bones) {
    const Eigen::Vector3d a = joints.row(bone.joint).transpose();
    const Eigen::Vector3d b = joints.row(bone.child).transpose();
    int num_checked = 0, num_wrong = 0;
    for (int v = 0; v < model.num_vertices(); ++v) {
      const Eigen::Vector3d p = Vertex(model.v_template, v);
      const double t = bone.by_height
                           ? (p.y() - a.y()) / (b.y() - a.y())
                           : (p - a).dot(b - a) / (b - a).squaredNorm();
      if (t < 0.35 || t > 0.65) continue;
      Eigen::Vector3d offset = p - (a + t * (b - a));
      if (bone.by_height) offset.y() = 0.0;
      if (offset.norm() > bone.max_distance) continue;
      if (a.x() * p.x() < 0.0) continue;  // On the bone's side of the body.
      if (bone.joint == 3 && std::abs(p.x()) > 0.1) continue;
      ++num_checked;
      int dominant;
      w.row(v).maxCoeff(&dominant);
      num_wrong += dominant != bone.joint;
    }
    EXPECT_GT(num_checked, 20) << kJointNames[bone.joint];
    EXPECT_EQ(num_wrong, 0) << kJointNames[bone.joint] << " of " << num_checked;
  }

  // Hands, head and feet.
  auto dominant_at = [&](const Eigen::Vector3d& point) {
    int best = 0;
    double best_distance = 1e9;
    for (int v = 0; v < model.num_vertices(); ++v) {
      const double d = (Vertex(model.v_template, v) - point).norm();
      if (d < best_distance) best_distance = d, best = v;
    }
    int dominant;
    w.row(best).maxCoeff(&dominant);
    return dominant;
  };
  EXPECT_EQ(dominant_at(Eigen::Vector3d(0.0, 0.6, 0.0)),
            15);  // Top of the head.
  EXPECT_EQ(dominant_at(Eigen::Vector3d(0.95, 0.21, -0.03)),
            22);  // Left finger tips.
  EXPECT_EQ(dominant_at(Eigen::Vector3d(-0.95, 0.21, -0.03)), 23);
  EXPECT_EQ(dominant_at(Eigen::Vector3d(0.1, -1.18, -0.1)), 7);  // Left heel.
  EXPECT_EQ(dominant_at(Eigen::Vector3d(-0.115, -1.17, 0.25)),
            11);                                                 // Right toes.
  EXPECT_EQ(dominant_at(Eigen::Vector3d(0.0, -0.25, -0.2)), 0);  // Buttocks.

  // Joints blend: the vertices closest to the left elbow use both the upper arm
  // and forearm.
  const Eigen::Vector3d elbow = joints.row(18).transpose();
  int num_blended = 0, num_near = 0;
  for (int v = 0; v < model.num_vertices(); ++v) {
    if ((Vertex(model.v_template, v) - elbow).norm() > 0.06) continue;
    ++num_near;
    num_blended += w(v, 16) > 0.1 && w(v, 18) > 0.1;
  }
  EXPECT_GT(num_near, 10);
  EXPECT_GT(num_blended, num_near / 2);
}

TEST(DefaultBody, RegressorIsConvexAndReproducesDesignedJoints) {
  const BodyModel& model = Body();
  EXPECT_GE(model.j_regressor.minCoeff(), 0.0);
  EXPECT_LT((model.j_regressor.rowwise().sum().array() - 1.0).abs().maxCoeff(),
            1e-9);
  const RestJoints designed = DefaultBodyRestJoints();
  const RestJoints regressed = model.j_regressor * model.v_template;
  for (int j = 0; j < kNumJoints; ++j) {
    EXPECT_LT((regressed.row(j) - designed.row(j)).norm(), 0.02)
        << kJointNames[j];
    // Local: only vertices within 25 cm of the joint take part.
    for (int v = 0; v < model.num_vertices(); ++v) {
      if (model.j_regressor(j, v) == 0.0) continue;
      EXPECT_LT((model.v_template.row(v) - designed.row(j)).norm(), 0.25)
          << kJointNames[j];
    }
  }
  // Designed skeleton: SMPL-like rest pose.
  EXPECT_NEAR(designed(0, 1), -0.22, 0.02);
  EXPECT_GT(designed(16, 0), 0.0);  // Left = +x.
  EXPECT_NEAR(designed(7, 1), -1.1, 0.05);
}

TEST(DefaultBody, HeightCoefficientIsMonotonicAndMovesTheHead) {
  const BodyModel& model = Body();
  double previous_height = 0.0, previous_head = -1e9;
  for (const double beta : {-2.0, -1.0, 0.0, 1.0, 2.0}) {
    const Eigen::MatrixXd vertices = Shaped(model, Beta(0, beta));
    const double height =
        vertices.col(1).maxCoeff() - vertices.col(1).minCoeff();
    const double head = (model.j_regressor.row(15) * vertices)(1);
    EXPECT_GT(height, previous_height) << beta;
    EXPECT_GT(head, previous_head) << beta;
    previous_height = height;
    previous_head = head;
  }
  const double delta =
      Shaped(model, Beta(0, 1.0)).col(1).maxCoeff() -
      Shaped(model, Beta(0, 1.0)).col(1).minCoeff() -
      (model.v_template.col(1).maxCoeff() - model.v_template.col(1).minCoeff());
  EXPECT_GT(delta, 0.04);
  EXPECT_LT(delta, 0.12);
}

TEST(DefaultBody, ShapeCoefficientsDoWhatTheirNamesSay) {
  const BodyModel& model = Body();
  const RestJoints rest = model.j_regressor * model.v_template;
  auto joints_for = [&](int k, double beta) -> RestJoints {
    return model.j_regressor * Shaped(model, Beta(k, beta));
  };
  // Leg length: ankle goes down ~3.5 cm, knee ~half, hip stays.
  RestJoints j = joints_for(1, 1.0);
  EXPECT_NEAR(j(7, 1) - rest(7, 1), -0.035, 0.006);
  EXPECT_NEAR(j(4, 1) - rest(4, 1), -0.0175, 0.006);
  EXPECT_NEAR(j(1, 1) - rest(1, 1), 0.0, 0.004);
  // Arm length: left wrist +x, right wrist -x by ~2.5 cm.
  j = joints_for(2, 1.0);
  EXPECT_NEAR(j(20, 0) - rest(20, 0), 0.025, 0.005);
  EXPECT_NEAR(j(21, 0) - rest(21, 0), -0.025, 0.005);
  EXPECT_NEAR(j(16, 0) - rest(16, 0), 0.0, 0.004);
  // Torso length: neck and head up by ~3 cm, pelvis fixed.
  j = joints_for(3, 1.0);
  EXPECT_NEAR(j(15, 1) - rest(15, 1), 0.03, 0.005);
  EXPECT_NEAR(j(0, 1) - rest(0, 1), 0.0, 0.004);
  // Shoulder width: shoulders spread.
  j = joints_for(4, 1.0);
  EXPECT_NEAR((j(16, 0) - j(17, 0)) - (rest(16, 0) - rest(17, 0)), 0.04, 0.004);
  // Hip width: hips spread, by as much as the legs below them move (1.5 cm
  // each).
  j = joints_for(5, 1.0);
  EXPECT_NEAR((j(1, 0) - j(2, 0)) - (rest(1, 0) - rest(2, 0)), 0.03, 0.003);
  EXPECT_NEAR((j(4, 0) - j(5, 0)) - (rest(4, 0) - rest(5, 0)), 0.03, 0.001);
  // Girth coefficients increase the volume and hardly move the joints.
  const double volume = Volume(model.v_template, model.faces);
  for (int k : {6, 7, 8, 9}) {
    const Eigen::MatrixXd shaped = Shaped(model, Beta(k, 1.0));
    EXPECT_GT(Volume(shaped, model.faces), volume * 1.005)
        << kDefaultBodyBetaNames[k];
    EXPECT_LT(Volume(Shaped(model, Beta(k, -1.0)), model.faces), volume)
        << kDefaultBodyBetaNames[k];
    const RestJoints moved = model.j_regressor * shaped;
    for (int joint = 0; joint < kNumJoints; ++joint) {
      if (k == 9 && joint == 15) continue;
      EXPECT_LT((moved.row(joint) - rest.row(joint)).norm(), 0.012)
          << kDefaultBodyBetaNames[k] << " " << kJointNames[joint];
    }
  }
  // Every coefficient keeps the mesh plausible up to +-3: still outward, no
  // flipped faces.
  for (int k = 0; k < kNumDefaultBodyBetas; ++k) {
    for (const double beta : {-3.0, -2.0, 2.0, 3.0}) {
      const Eigen::MatrixXd shaped = Shaped(model, Beta(k, beta));
      ASSERT_TRUE(shaped.allFinite());
      EXPECT_GT(Volume(shaped, model.faces), 0.04) << kDefaultBodyBetaNames[k];
      int num_flipped = 0;
      for (int f = 0; f < model.faces.rows(); ++f) {
        auto normal = [&](const Eigen::MatrixXd& x) {
          return (Vertex(x, model.faces(f, 1)) - Vertex(x, model.faces(f, 0)))
              .cross(Vertex(x, model.faces(f, 2)) -
                     Vertex(x, model.faces(f, 0)));
        };
        num_flipped += normal(shaped).dot(normal(model.v_template)) <= 0.0;
      }
      EXPECT_EQ(num_flipped, 0) << kDefaultBodyBetaNames[k] << " " << beta;
    }
  }
}

TEST(DefaultBody, PosesWithBodyPoser) {
  const BodyModel& model = Body();
  model.Validate();
  const BodyPoser poser(model, Beta(0, 0.5));
  // Centroid of the vertices dominated by `joint`.
  auto part_centroid = [&](const Eigen::MatrixXd& vertices, int joint) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int count = 0;
    for (int v = 0; v < model.num_vertices(); ++v) {
      int dominant;
      model.skinning_weights.row(v).maxCoeff(&dominant);
      if (dominant != joint) continue;
      sum += Vertex(vertices, v);
      ++count;
    }
    EXPECT_GT(count, 10) << kJointNames[joint];
    return Eigen::Vector3d(sum / count);
  };
  const RestJoints& joints = poser.rest_joints();
  const Eigen::MatrixXd rest =
      poser.PoseVertices(PoseVector::Zero(), Eigen::Vector3d::Zero());
  EXPECT_TRUE(rest.isApprox(poser.shaped_vertices(), 1e-9));

  PoseVector pose = PoseVector::Zero();
  pose[3 * 18 + 1] =
      -M_PI / 2;  // Left elbow: forearm turns from +x to +z (forward).
  pose[3 * 4 + 0] =
      M_PI / 2;  // Left knee: shin turns from -y to -z (backward).
  const Eigen::MatrixXd posed =
      poser.PoseVertices(pose, Eigen::Vector3d(0.1, 0.2, 0.3));
  ASSERT_TRUE(posed.allFinite());
  const Eigen::Vector3d translation(0.1, 0.2, 0.3);
  const Eigen::Vector3d elbow = joints.row(18).transpose();
  const Eigen::Vector3d hand_rest = part_centroid(rest, 22);
  const Eigen::Vector3d hand_posed = part_centroid(posed, 22) - translation;
  // The hand swings about the elbow: same distance, now in front of it.
  EXPECT_NEAR((hand_posed - elbow).norm(), (hand_rest - elbow).norm(), 0.01);
  EXPECT_NEAR(hand_posed.x(), elbow.x(), 0.04);
  EXPECT_GT(hand_posed.z() - elbow.z(), 0.3);
  // The foot swings behind the knee; the right side does not move.
  const Eigen::Vector3d knee = joints.row(4).transpose();
  const Eigen::Vector3d foot_posed = part_centroid(posed, 7) - translation;
  EXPECT_LT(foot_posed.z() - knee.z(), -0.3);
  EXPECT_NEAR(foot_posed.y(), knee.y(), 0.08);
  EXPECT_LT(
      (part_centroid(posed, 23) - translation - part_centroid(rest, 23)).norm(),
      1e-9);
  EXPECT_LT(
      (part_centroid(posed, 8) - translation - part_centroid(rest, 8)).norm(),
      1e-9);
  // The posed surface is still closed and outward (same faces).
  EXPECT_GT(Volume(posed, model.faces), 0.04);
}

TEST(DefaultBody, IsFastEnough) {
  const auto start = std::chrono::steady_clock::now();
  const BodyModel model = MakeDefaultBody();
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  EXPECT_EQ(model.num_vertices(), Body().num_vertices());  // Deterministic.
  EXPECT_TRUE(model.v_template.isApprox(Body().v_template));
  EXPECT_LT(seconds,
            3.0);  // Target 1.5 s on 2 cores; margin for loaded machines.
}

}  // namespace
}  // namespace pina
