#include "pina_ceres/synth/clothed_subject.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <map>
#include <memory>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/body/motion.h"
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
