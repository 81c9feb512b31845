#include "pina_ceres/synth/clothed_subject.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <iostream>
#include <map>
#include <memory>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/geometry/depth_renderer.h"
#include "pina_ceres/geometry/mesh_distance.h"
#include "pina_ceres/util/error.h"

namespace pina {
namespace {

const BodyModel& Body() {
  static const BodyModel body = MakeDefaultBody();
  return body;
}

ClothedSubjectOptions Preset(const std::string& name) {
  return ClothedSubjectPreset(name);
}

// Each preset is built once (about a second each) and shared by the tests.
const ClothedSubject& Subject(const std::string& name) {
  static std::map<std::string, std::unique_ptr<ClothedSubject>> subjects;
  std::unique_ptr<ClothedSubject>& subject = subjects[name];
  if (!subject) {
    subject = std::make_unique<ClothedSubject>(
        Body(), Eigen::VectorXd(), ClothedSubjectPreset(name));
  }
  return *subject;
}

// Largest signed distance of the canonical body's vertices to the clothed
// canonical mesh (<= 0: the body is inside the clothing).
double MaxBodySignedDistance(const ClothedSubject& subject) {
  const MeshDistanceField clothed(subject.canonical_mesh());
  double max_distance = -1e9;
  for (const Eigen::Vector3d& v : subject.canonical_body().vertices) {
    max_distance = std::max(max_distance, clothed.SignedDistance(v));
  }
  return max_distance;
}

TEST(ClothedSubject, PresetsAreClosedManifoldsAroundTheBody) {
  for (const std::string name : {"tight", "skirt", "jacket_hood"}) {
    const ClothedSubject& subject = Subject(name);
    const TriangleMesh& mesh = subject.canonical_mesh();
    EXPECT_TRUE(IsClosedOrientedManifold(mesh)) << name;
    // Outward orientation: positive enclosed volume (divergence theorem).
    double volume = 0;
    for (const Eigen::Vector3i& f : mesh.faces) {
      volume += mesh.vertices[f[0]].dot(
                    mesh.vertices[f[1]].cross(mesh.vertices[f[2]])) /
                6.0;
    }
    EXPECT_GT(volume, 0.03) << name;
    // Clothing is outside the body: no body vertex pokes through (the
    // tolerance covers the piecewise linear extraction).
    EXPECT_LT(MaxBodySignedDistance(subject), 1e-3) << name;
    // Posed meshes keep the connectivity.
    EXPECT_EQ(subject.PosedMesh(PoseVector::Zero(), Eigen::Vector3d::Zero())
                  .num_faces(),
              mesh.num_faces());
  }
}

TEST(ClothedSubject, PosedClothingStillEnclosesThePosedBody) {
  // Walking and squatting bend hips and knees far from the canonical pose.
  const PoseSequence walk = MakeProceduralMotion("walk", 8);
  const PoseSequence squat = MakeProceduralMotion("squat", 8);
  const BodyPoser poser(Body(), Eigen::VectorXd());
  for (const std::string name : {"tight", "skirt"}) {
    for (const PoseSequence* motion : {&walk, &squat}) {
      const int frame = motion == &walk ? 2 : 4;
      const PoseVector& pose = motion->poses[frame];
      const Eigen::Vector3d& translation = motion->translations[frame];
      const MeshDistanceField clothed(
          Subject(name).PosedMesh(pose, translation));
      int outside = 0;
      for (const Eigen::Vector3d& v :
           poser.PosedMesh(pose, translation).vertices) {
        // Where the body touches itself (inner thighs) the posed clothing
        // intersects itself too and the pseudo-normal sign is unreliable:
        // the winding number decides. 5 mm: in a deep squat the thighs rise
        // into the skinned lower skirt by a few millimetres.
        if (clothed.SignedDistance(v) > 5e-3 && clothed.WindingNumber(v) < 0.5)
          ++outside;
      }
      EXPECT_EQ(outside, 0) << name << " frame " << frame;
    }
  }
}

TEST(ClothedSubject, LoosenessMovesTheClothingAway) {
  // A looser subject encloses more volume than a tight one, and both more than
  // the naked body.
  const auto volume = [](const TriangleMesh& mesh) {
    double sum = 0;
    for (const Eigen::Vector3i& f : mesh.faces) {
      sum += mesh.vertices[f[0]].dot(
                 mesh.vertices[f[1]].cross(mesh.vertices[f[2]])) /
             6.0;
    }
    return sum;
  };
  const ClothedSubject& naked = Subject("naked");
  const ClothedSubject& tight = Subject("tight");
  const ClothedSubject& skirt = Subject("skirt");
  // Coarser lattice for the extra subject (the volume hardly depends on it).
  ClothedSubjectOptions loose_options = Preset("skirt");
  loose_options.looseness = 2.0;
  loose_options.voxel_size = 0.025;
  const ClothedSubject loose(Body(), Eigen::VectorXd(), loose_options);
  EXPECT_GT(volume(tight.canonical_mesh()), volume(naked.canonical_mesh()));
  EXPECT_GT(volume(loose.canonical_mesh()), volume(skirt.canonical_mesh()));
  EXPECT_GT(loose.garment_geometry().hem_radii.x(),
            skirt.garment_geometry().hem_radii.x());
}

// Vertices of the skirt's hem: near the lower edge of the shell and well away
// from the legs' own clothing layer.
std::vector<int> HemVertices(const ClothedSubject& subject) {
  const GarmentGeometry& geometry = subject.garment_geometry();
  std::vector<int> hem;
  const MeshDistanceField body(subject.canonical_body());
  for (int v = 0; v < subject.canonical_mesh().num_vertices(); ++v) {
    const Eigen::Vector3d& p = subject.canonical_mesh().vertices[v];
    const Eigen::Vector2d radial(p.x() - geometry.hem_center.x(),
                                 p.z() - geometry.hem_center.y());
    if (p.y() < geometry.hem_y + 0.04 && p.y() > geometry.hem_y - 0.04 &&
        radial.cwiseQuotient(geometry.hem_radii).norm() > 0.8) {
      hem.push_back(v);
    }
  }
  return hem;
}

TEST(ClothedSubject, SkirtHemClearsTheLegsAndSwingsWithTheHips) {
  const ClothedSubject& subject = Subject("skirt");
  ASSERT_TRUE(subject.garment_geometry().has_hem);
  const std::vector<int> hem = HemVertices(subject);
  ASSERT_GT(hem.size(), 30u);
  // At rest (the canonical pose) the hem is at least 5 cm from the legs.
  const MeshDistanceField body(subject.canonical_body());
  double min_distance = 1e9;
  for (int v : hem) {
    min_distance = std::min(
        min_distance,
        body.ClosestPoint(subject.canonical_mesh().vertices[v]).distance);
  }
  EXPECT_GT(min_distance, 0.05);

  // Two poses that differ only in the hip angles (pelvis fixed): the hem
  // moves, and further than the waist does.
  PoseVector straight = subject.skeleton().canonical_pose();
  PoseVector flexed = straight;
  flexed[3 * 1] = -0.5;  // Left hip forward (about 29 degrees).
  flexed[3 * 2] = -0.5;  // Right hip forward.
  const TriangleMesh a = subject.PosedMesh(straight, Eigen::Vector3d::Zero());
  const TriangleMesh b = subject.PosedMesh(flexed, Eigen::Vector3d::Zero());
  double hem_motion = 0;
  for (int v : hem) hem_motion += (a.vertices[v] - b.vertices[v]).norm();
  hem_motion /= hem.size();
  EXPECT_GT(hem_motion, 0.05);
  // The swung hem moves forward (+z).
  double forward = 0;
  for (int v : hem) forward += b.vertices[v].z() - a.vertices[v].z();
  EXPECT_GT(forward / hem.size(), 0.03);
  // The canonical pose reproduces the canonical mesh.
  for (int v = 0; v < a.num_vertices(); v += 97) {
    EXPECT_LT((a.vertices[v] - subject.canonical_mesh().vertices[v]).norm(),
              1e-9);
  }
}

// The dress at a coarse lattice (about a second to build).
const ClothedSubject& CoarseDress() {
  static const ClothedSubject dress = [] {
    ClothedSubjectOptions options = ClothedSubjectPreset("dress");
    options.voxel_size = 0.03;
    return ClothedSubject(Body(), Eigen::VectorXd(), options);
  }();
  return dress;
}

Eigen::Vector3d CanonicalJoint(const ClothedSubject& subject, int joint) {
  const Eigen::Matrix<double, 3, 4>& transform =
      subject.skeleton().canonical_transforms()[joint];
  return transform.leftCols<3>() *
             subject.skeleton().rest_joints().row(joint).transpose() +
         transform.col(3);
}

TEST(ClothedSubject, DressReachesBelowTheKneesAndItsHemClearsTheLegs) {
  const ClothedSubject& dress = CoarseDress();
  const TriangleMesh& mesh = dress.canonical_mesh();
  EXPECT_TRUE(IsClosedOrientedManifold(mesh));
  const GarmentGeometry& geometry = dress.garment_geometry();
  ASSERT_TRUE(geometry.has_hem);
  // Below the knees: 35 % of the way to the ankles in the canonical pose.
  const double knees_y =
      0.5 * (CanonicalJoint(dress, 4).y() + CanonicalJoint(dress, 5).y());
  EXPECT_LT(geometry.hem_y, knees_y - 0.1);

  // The hem ring: in each of 36 sectors about the dress's axis, the dress
  // vertices (more than 3 cm from the body, so not the legs' own layer) in
  // the lowest 3 cm of the hem. Every sector has some, and all are at least
  // 12 cm from the body's surface (the legs: nothing else is that low).
  const MeshDistanceField body(dress.canonical_body());
  constexpr int kSectors = 36;
  std::vector<int> per_sector(kSectors, 0);
  double nearest = 1e9;
  for (const Eigen::Vector3d& p : mesh.vertices) {
    if (p.y() > geometry.hem_y + 0.03) continue;
    const double distance = body.ClosestPoint(p).distance;
    if (distance < 0.03) continue;
    nearest = std::min(nearest, distance);
    const double angle = std::atan2(p.z() - geometry.hem_center.y(),
                                    p.x() - geometry.hem_center.x());
    ++per_sector[std::min(
        kSectors - 1,
        static_cast<int>((angle + M_PI) / (2 * M_PI) * kSectors))];
  }
  for (int sector = 0; sector < kSectors; ++sector) {
    EXPECT_GT(per_sector[sector], 0) << "sector " << sector;
  }
  EXPECT_GE(nearest, 0.12);
  std::cout << "dress hem: nearest leg surface " << 100 * nearest << " cm\n";

  // Standing (zero pose), the hem hangs below the knees too.
  const BodyPoser& poser = dress.poser();
  BoneTransforms<double> bones;
  poser.PoseVertices(PoseVector::Zero(), Eigen::Vector3d::Zero(), &bones);
  const double standing_knee_y =
      (bones[4] * poser.rest_joints().row(4).transpose().homogeneous()).y();
  const TriangleMesh standing =
      dress.PosedMesh(PoseVector::Zero(), Eigen::Vector3d::Zero());
  double hem_bottom = 1e9;
  for (int v = 0; v < standing.num_vertices(); ++v) {
    if (body.ClosestPoint(mesh.vertices[v]).distance > 0.03) {
      hem_bottom = std::min(hem_bottom, standing.vertices[v].y());
    }
  }
  EXPECT_LT(hem_bottom, standing_knee_y - 0.05);
}

TEST(ClothedSubject, WalkingLegsStayInsideTheDressWhichDoesNotTear) {
  const ClothedSubject& dress = CoarseDress();
  const TriangleMesh& mesh = dress.canonical_mesh();
  const BodyPoser& poser = dress.poser();
  const BodyModel& model = poser.model();
  // Dress vertices: away from the body below the top of the shell.
  const MeshDistanceField body(dress.canonical_body());
  std::vector<bool> garment(mesh.num_vertices());
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    garment[v] = mesh.vertices[v].y() < dress.garment_geometry().hem_top_y &&
                 body.ClosestPoint(mesh.vertices[v]).distance > 0.03;
  }
  const PoseSequence walk = MakeProceduralMotion("walk", 8);
  const CameraIntrinsics camera{160, 160, 120, 120, 79.5, 79.5};
  for (int frame = 0; frame < 8; ++frame) {
    SCOPED_TRACE(frame);
    const TriangleMesh posed =
        dress.PosedMesh(walk.poses[frame], walk.translations[frame]);
    // No tear: the dress's edges stretch at most 3.5 times (the hem
    // shears where the two thighs' swings meet at the front and back;
    // torn cloth between the legs would stretch by the stride, over 20
    // times).
    double stretch = 0;
    for (const Eigen::Vector3i& face : mesh.faces) {
      for (int k = 0; k < 3; ++k) {
        const int a = face[k], b = face[(k + 1) % 3];
        if (!garment[a] || !garment[b]) continue;
        const double rest = (mesh.vertices[a] - mesh.vertices[b]).norm();
        if (rest < 0.01) continue;  // Marching-tetrahedra slivers.
        stretch = std::max(
            stretch, (posed.vertices[a] - posed.vertices[b]).norm() / rest);
      }
    }
    EXPECT_LT(stretch, 3.5);
    // The thighs stay hidden under the dress from the front, back and
    // sides: none of their vertices is (within 2 cm) the first surface a
    // camera ray meets.
    const TriangleMesh legs =
        poser.PosedMesh(walk.poses[frame], walk.translations[frame]);
    int seen = 0;
    for (int view = 0; view < 4; ++view) {
      const Eigen::AngleAxisd yaw(view * M_PI / 2, Eigen::Vector3d::UnitY());
      Eigen::Isometry3d world_from_cam = Eigen::Isometry3d::Identity();
      world_from_cam.linear() =
          yaw.toRotationMatrix() * Eigen::Vector3d(1, -1, -1).asDiagonal();
      world_from_cam.translation() = yaw * Eigen::Vector3d(0, -0.4, 3.0);
      const Eigen::Isometry3d cam_from_world = world_from_cam.inverse();
      const DepthRender render = RenderDepth(posed, camera, cam_from_world);
      for (int v = 0; v < legs.num_vertices(); ++v) {
        if (model.skinning_weights(v, 1) + model.skinning_weights(v, 2) < 0.5)
          continue;  // Not a thigh.
        const Eigen::Vector3d point = cam_from_world * legs.vertices[v];
        const Eigen::Vector2d pixel = camera.Project(point);
        const int x = static_cast<int>(std::lround(pixel.x()));
        const int y = static_cast<int>(std::lround(pixel.y()));
        if (x < 0 || y < 0 || x >= camera.width || y >= camera.height) continue;
        const float depth = render.depth_at(x, y);
        if (depth > 0 && point.z() < depth + 0.02) ++seen;
      }
    }
    EXPECT_EQ(seen, 0);
  }
}

TEST(ClothedSubject, BentElbowsAndKneesWrinkle) {
  const ClothedSubject& subject = Subject("tight");
  PoseVector bent = subject.skeleton().canonical_pose();
  bent[3 * 18 + 1] = 1.2;  // Left elbow.
  bent[3 * 4] = 1.2;       // Left knee.
  const std::vector<Eigen::Vector3d> straight =
      subject.DeformedCanonicalVertices(subject.skeleton().canonical_pose());
  const std::vector<Eigen::Vector3d> wrinkled =
      subject.DeformedCanonicalVertices(bent);
  double max_offset = 0;
  for (size_t v = 0; v < straight.size(); ++v) {
    EXPECT_EQ(straight[v], subject.canonical_mesh().vertices[v]);
    max_offset = std::max(max_offset, (wrinkled[v] - straight[v]).norm());
  }
  EXPECT_GT(max_offset, 0.003);
  EXPECT_LT(max_offset, 0.02);
}

TEST(ClothedSubject, UnknownPresetIsAnInputError) {
  EXPECT_THROW(ClothedSubjectPreset("tuxedo"), InputError);
  EXPECT_EQ(ClothedSubjectNames().back(), "dress");
  EXPECT_EQ(ClothedSubjectPreset("dress").garment, GarmentType::kDress);
}

TEST(ClothedSubject, PresetsRecordTheirNames) {
  for (const std::string& name : ClothedSubjectNames()) {
    EXPECT_EQ(ClothedSubjectPreset(name).preset, name);
  }
  // The defaults are the skirt's and say so.
  EXPECT_EQ(ClothedSubjectOptions().preset, "skirt");
}

TEST(ClothedSubject, ManifoldCheckRejectsOpenAndFlippedMeshes) {
  TriangleMesh box =
      MakeBoxMesh(Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones());
  EXPECT_TRUE(IsClosedOrientedManifold(box));
  TriangleMesh open = box;
  open.faces.pop_back();
  EXPECT_FALSE(IsClosedOrientedManifold(open));
  TriangleMesh flipped = box;
  std::swap(flipped.faces[0][1], flipped.faces[0][2]);
  EXPECT_FALSE(IsClosedOrientedManifold(flipped));
}

}  // namespace
}  // namespace pina
