#include "pina_ceres/init/body_visibility.h"

#include <gtest/gtest.h>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/default_body.h"
#include "pina_ceres/geometry/depth_renderer.h"
#include "pina_ceres/init/pose_prior.h"
#include "pina_ceres/synth/synthetic_sequence.h"

namespace pina {
namespace {

const BodyModel& Body() {
  static const BodyModel body = MakeDefaultBody();
  return body;
}

struct Scene {
  CameraIntrinsics camera = kAzureKinectNfovBinned;
  Eigen::Isometry3d cam_from_world =
      SyntheticCamFromWorld(SyntheticSequenceOptions());
  TriangleMesh body;
};

Scene MakeScene() {
  Scene scene;
  const BodyPoser poser(Body(), Eigen::VectorXd());
  scene.body = poser.PosedMesh(NaturalPose(), Eigen::Vector3d::Zero());
  scene.body.ComputeVertexNormals();
  return scene;
}

// The observation of `mesh` from the scene's camera: every rendered pixel
// back-projected, its mask the rendered pixels.
FrameObservation Observe(const Scene& scene, const TriangleMesh& mesh) {
  const DepthRender render =
      RenderDepth(mesh, scene.camera, scene.cam_from_world);
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2i> pixels;
  for (int y = 0; y < render.height; ++y) {
    for (int x = 0; x < render.width; ++x) {
      const float z = render.depth_at(x, y);
      if (z <= 0) continue;
      points.push_back(scene.camera.BackProject(x, y, z));
      pixels.emplace_back(x, y);
    }
  }
  const Image<uint8_t> mask = DepthMask(render);
  return MakeFrameObservation("test",
                              points,
                              pixels,
                              &mask,
                              scene.camera,
                              scene.cam_from_world,
                              1000,
                              1);
}

BodyEvidence EvidenceOf(const Scene& scene,
                        const TriangleMesh& body,
                        const FrameObservation& frame) {
  const VisibleVertices visible =
      FindVisibleVertices(body, scene.camera, scene.cam_from_world, 320, 0.02);
  const ObservedDepthMap observed(frame, scene.camera, scene.cam_from_world);
  return CountEvidence(ClassifyVisibleVertices(body,
                                               visible.vertices,
                                               frame,
                                               observed,
                                               scene.camera,
                                               scene.cam_from_world,
                                               EvidenceOptions()));
}

TEST(BodyVisibility, TheFrontOfABodyFacingTheCameraIsVisible) {
  const Scene scene = MakeScene();
  const VisibleVertices visible = FindVisibleVertices(
      scene.body, scene.camera, scene.cam_from_world, 320, 0.02);
  const Eigen::Vector3d camera_center =
      scene.cam_from_world.inverse().translation();
  int facing = 0;
  for (int v : visible.vertices) {
    facing += scene.body.vertex_normals[v].dot(camera_center -
                                               scene.body.vertices[v]) > 0;
  }
  EXPECT_EQ(facing, static_cast<int>(visible.vertices.size()));
  // Roughly the front half of the body.
  EXPECT_GT(visible.vertices.size(), 0.3 * scene.body.num_vertices());
  EXPECT_LT(visible.vertices.size(), 0.6 * scene.body.num_vertices());
  EXPECT_NEAR(visible.mean_depth, 2.5, 0.2);
}

TEST(BodyVisibility, TheBodyItselfIsExplained) {
  const Scene scene = MakeScene();
  const BodyEvidence evidence =
      EvidenceOf(scene, scene.body, Observe(scene, scene.body));
  // All but the grazing vertices (unknown, EvidenceOptions::
  // min_facing_cosine) are explained.
  EXPECT_GT(evidence.explained_fraction(), 0.8);
  EXPECT_GT(evidence.explained + evidence.unknown, 0.95 * evidence.visible);
  EXPECT_LT(evidence.in_front_fraction(), 0.01);
}

// Vertices seen at a grazing angle are unknown; with the test off they are
// labelled like the others.
TEST(BodyVisibility, GrazingVerticesAreUnknown) {
  const Scene scene = MakeScene();
  const FrameObservation frame = Observe(scene, scene.body);
  const VisibleVertices visible = FindVisibleVertices(
      scene.body, scene.camera, scene.cam_from_world, 320, 0.02);
  const ObservedDepthMap observed(frame, scene.camera, scene.cam_from_world);
  const Eigen::Vector3d camera_center =
      scene.cam_from_world.inverse().translation();
  EvidenceOptions all;
  all.min_facing_cosine = 0;
  const std::vector<VertexEvidence> with =
      ClassifyVisibleVertices(scene.body,
                              visible.vertices,
                              frame,
                              observed,
                              scene.camera,
                              scene.cam_from_world,
                              EvidenceOptions());
  const std::vector<VertexEvidence> without =
      ClassifyVisibleVertices(scene.body,
                              visible.vertices,
                              frame,
                              observed,
                              scene.camera,
                              scene.cam_from_world,
                              all);
  int grazing = 0;
  for (size_t i = 0; i < visible.vertices.size(); ++i) {
    const int v = visible.vertices[i];
    const double cosine = scene.body.vertex_normals[v].dot(
        (camera_center - scene.body.vertices[v]).normalized());
    if (cosine < EvidenceOptions().min_facing_cosine) {
      ++grazing;
      EXPECT_EQ(with[i], VertexEvidence::kUnknown) << "vertex " << v;
    } else {
      EXPECT_EQ(with[i], without[i]) << "vertex " << v;
    }
  }
  EXPECT_GT(grazing, 0);
}

// A screen 15 cm in front of the legs (a wide skirt seen from the front)
// hides them: hidden, not wrong.
TEST(BodyVisibility, ClothingInFrontHidesTheBodyWithoutMakingItWrong) {
  const Scene scene = MakeScene();
  TriangleMesh observed = scene.body;
  const int base = observed.num_vertices();
  const Eigen::Isometry3d world_from_cam = scene.cam_from_world.inverse();
  // The screen: the body's legs' width and height, 15 cm towards the camera.
  double front = -1e9;
  for (const Eigen::Vector3d& x : scene.body.vertices) {
    if (x.y() < -0.3) front = std::max(front, x.z());
  }
  const double z = front + 0.15;
  observed.vertices.push_back(Eigen::Vector3d(-0.35, -1.2, z));
  observed.vertices.push_back(Eigen::Vector3d(0.35, -1.2, z));
  observed.vertices.push_back(Eigen::Vector3d(0.35, -0.3, z));
  observed.vertices.push_back(Eigen::Vector3d(-0.35, -0.3, z));
  observed.faces.push_back(Eigen::Vector3i(base, base + 1, base + 2));
  observed.faces.push_back(Eigen::Vector3i(base, base + 2, base + 3));
  (void)world_from_cam;
  const BodyEvidence evidence =
      EvidenceOf(scene, scene.body, Observe(scene, observed));
  EXPECT_GT(evidence.hidden, 0.2 * evidence.visible);
  EXPECT_LT(evidence.in_front_fraction(), 0.02);
  EXPECT_GT(evidence.explained_fraction(), 0.3);
}

// A body 10 cm in front of the observed one sticks out of it.
TEST(BodyVisibility, ABodyInFrontOfTheObservationIsInFront) {
  const Scene scene = MakeScene();
  const FrameObservation frame = Observe(scene, scene.body);
  TriangleMesh moved = scene.body;
  for (Eigen::Vector3d& x : moved.vertices) x.z() += 0.10;
  const BodyEvidence evidence = EvidenceOf(scene, moved, frame);
  EXPECT_GT(evidence.in_front_fraction(), 0.8);
  EXPECT_LT(evidence.explained_fraction(), 0.1);
  // And one beside it is outside the mask.
  TriangleMesh beside = scene.body;
  for (Eigen::Vector3d& x : beside.vertices) x.x() += 0.8;
  EXPECT_GT(EvidenceOf(scene, beside, frame).in_front_fraction(), 0.8);
}

TEST(ObservedDepthMap, CellsFollowTheSamplingDensity) {
  const Scene scene = MakeScene();
  const FrameObservation frame = Observe(scene, scene.body);
  const ObservedDepthMap observed(frame, scene.camera, scene.cam_from_world);
  EXPECT_GE(observed.cell_pixels(), 2.0);
  EXPECT_LT(observed.cell_pixels(), 16.0);
  // Off the body there is nothing.
  EXPECT_EQ(observed.DepthAt(Eigen::Vector2d(2, 2)).nearest_around, 0.0);
  // On the chest the depth is the body's.
  const Eigen::Vector2d chest =
      scene.camera.Project(scene.cam_from_world * Eigen::Vector3d(0, 0.2, 0.1));
  EXPECT_NEAR(observed.DepthAt(chest).nearest_around, 2.4, 0.15);
}

}  // namespace
}  // namespace pina
