// Tests of mesh observations: samples on the whole surface in proportion to
// area, meshes without surface as skipped frames, the folder listing (frame
// numbers, order, selection, initial poses) and its input errors. The fit to
// mesh observations is tested end to end in tests/init_tool_test.cc.
#include "pina_ceres/init/mesh_observation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include "pina_ceres/body/motion.h"
#include "pina_ceres/geometry/triangle_mesh.h"
#include "pina_ceres/io/npz.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

namespace pina {
namespace {

// A 0.1 x 0.1 x 1 m box: the two end caps hold 0.02 of its 0.42 m^2.
TriangleMesh LongBox() {
  return MakeBoxMesh(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.1, 0.1, 1.0));
}

// Distance of `point` to the surface of the axis-aligned box [lo, hi] for a
// point inside or on it.
double DistanceToBoxSurface(const Eigen::Vector3d& point,
                            const Eigen::Vector3d& lo,
                            const Eigen::Vector3d& hi) {
  return std::min((point - lo).minCoeff(), (hi - point).minCoeff());
}

TEST(MeshObservation, SamplesTheWholeSurfaceByArea) {
  const TriangleMesh box = LongBox();
  const FrameObservation frame =
      MeshObservation("box.ply", box, /*max_points=*/2000, /*seed=*/7);
  EXPECT_EQ(frame.name, "box.ply");
  EXPECT_TRUE(frame.whole_surface);
  EXPECT_TRUE(frame.usable());
  EXPECT_TRUE(frame.skip_reason.empty());
  EXPECT_EQ(frame.mask_distance, nullptr);
  EXPECT_FALSE(frame.has_keypoints);
  ASSERT_EQ(frame.points.size(), 2000u);
  int on_caps = 0;
  int on_each_side[4] = {0, 0, 0, 0};
  for (const Eigen::Vector3d& point : frame.points) {
    ASSERT_LT(
        DistanceToBoxSurface(
            point, Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.1, 0.1, 1.0)),
        1e-12);
    ASSERT_GT(
        DistanceToBoxSurface(
            point, Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.1, 0.1, 1.0)),
        -1e-12);
    if (point.z() < 1e-12 || point.z() > 1.0 - 1e-12) {
      ++on_caps;
    } else {
      on_each_side[point.x() < 1e-12         ? 0
                   : point.x() > 0.1 - 1e-12 ? 1
                   : point.y() < 1e-12       ? 2
                                             : 3]++;
    }
  }
  // Expected 2000 * 0.02 / 0.42 = 95 on the caps (sd ~9.5); choosing faces
  // uniformly would put a third of the points there.
  EXPECT_GT(on_caps, 50);
  EXPECT_LT(on_caps, 150);
  // Every long side (expected 476, sd ~19) is sampled: the whole surface, not
  // one view of it.
  for (int side = 0; side < 4; ++side) EXPECT_GT(on_each_side[side], 380);

  const FrameObservation same = MeshObservation("box.ply", box, 2000, 7);
  EXPECT_EQ(same.points, frame.points);
  const FrameObservation other = MeshObservation("box.ply", box, 2000, 8);
  EXPECT_NE(other.points, frame.points);
}

TEST(MeshObservation, MeshWithoutSurfaceIsSkipped) {
  TriangleMesh points_only = LongBox();
  points_only.faces.clear();
  const FrameObservation no_faces =
      MeshObservation("cloud.ply", points_only, 100, 1);
  EXPECT_FALSE(no_faces.usable());
  EXPECT_TRUE(no_faces.whole_surface);
  EXPECT_EQ(no_faces.skip_reason, "cloud.ply: the mesh has no faces");

  TriangleMesh flat;
  flat.vertices = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
  flat.faces = {{0, 1, 2}};
  const FrameObservation no_area = MeshObservation("flat.ply", flat, 100, 1);
  EXPECT_FALSE(no_area.usable());
  EXPECT_EQ(no_area.skip_reason, "flat.ply: the mesh has surface area 0");
}

// Writes `names` (meshes: the long box) into the test's folder, which
// MakeTestDir empties first (so a second call replaces the first folder).
std::string MakeMeshDir(const std::vector<std::string>& names) {
  const std::string dir = JoinPath(MakeTestDir(), "meshes");
  CreateDirectories(dir);
  for (const std::string& name : names) {
    WriteMesh(JoinPath(dir, name), LongBox());
  }
  return dir;
}

std::vector<int> Indices(const MeshSequence& sequence) {
  std::vector<int> indices;
  for (const MeshFrame& frame : sequence.frames) indices.push_back(frame.index);
  return indices;
}

TEST(OpenMeshSequence, NumericStemsAreTheFrameNumbers) {
  const std::string dir =
      MakeMeshDir({"000010.ply", "2.obj", "000003.ply", "000004.ply"});
  std::ofstream(JoinPath(dir, "notes.txt")) << "not a mesh\n";
  CreateDirectories(JoinPath(dir, "000005.ply"));  // A folder, not a mesh.
  MeshSequenceOptions options;
  options.mesh_dir = dir;
  const MeshSequence sequence = OpenMeshSequence(options);
  EXPECT_EQ(sequence.num_mesh_files, 4);
  EXPECT_EQ(Indices(sequence), std::vector<int>({2, 3, 4, 10}));
  EXPECT_EQ(sequence.frames[0].path, JoinPath(dir, "2.obj"));
  EXPECT_EQ(sequence.frames[3].path, JoinPath(dir, "000010.ply"));
  EXPECT_EQ(sequence.initial_poses.num_frames(), 0);

  // The selection counts positions in that order.
  options.first_frame = 1;
  options.frame_stride = 2;
  EXPECT_EQ(Indices(OpenMeshSequence(options)), std::vector<int>({3, 10}));
  options.last_frame = 2;
  EXPECT_EQ(Indices(OpenMeshSequence(options)), std::vector<int>({3}));
}

TEST(OpenMeshSequence, OtherStemsNumberFramesByPosition) {
  const std::string dir =
      MakeMeshDir({"scan_b.PLY", "scan_a.obj", "000007.ply"});
  MeshSequenceOptions options;
  options.mesh_dir = dir;
  const MeshSequence sequence = OpenMeshSequence(options);
  EXPECT_EQ(Indices(sequence), std::vector<int>({0, 1, 2}));
  EXPECT_EQ(sequence.frames[0].path, JoinPath(dir, "000007.ply"));
  EXPECT_EQ(sequence.frames[1].path, JoinPath(dir, "scan_a.obj"));
  EXPECT_EQ(sequence.frames[2].path, JoinPath(dir, "scan_b.PLY"));
}

TEST(OpenMeshSequence, InitialPosesPerSelectedFrameOrPerFile) {
  const std::string dir = MakeMeshDir({"0.ply", "1.ply", "2.ply"});
  const PoseSequence walk = MakeProceduralMotion("walk", 3);
  const std::string poses_path = JoinPath(ParentPath(dir), "poses.npz");
  WritePoseSequence(poses_path, walk);
  MeshSequenceOptions options;
  options.mesh_dir = dir;
  options.init_poses_path = poses_path;
  options.first_frame = 1;
  const MeshSequence sequence = OpenMeshSequence(options);
  ASSERT_EQ(sequence.initial_poses.num_frames(), 2);
  EXPECT_EQ(sequence.initial_poses.poses[0], walk.poses[1]);
  EXPECT_EQ(sequence.initial_poses.translations[1], walk.translations[2]);
  options.first_frame = 0;
  options.last_frame = 1;
  options.frame_stride = 1;
  WriteMesh(JoinPath(dir, "3.ply"), LongBox());  // Neither 2 nor 4 rows.
  EXPECT_NE(InputErrorMessage([&] {
              OpenMeshSequence(options);
            }).find("has poses for 3 frames but 2 frames are selected"),
            std::string::npos);
}

TEST(OpenMeshSequence, BadFoldersFailNamingThem) {
  MeshSequenceOptions options;
  options.mesh_dir = JoinPath(MakeTestDir(), "missing");
  EXPECT_NE(
      InputErrorMessage([&] { OpenMeshSequence(options); }).find("missing"),
      std::string::npos);
  options.mesh_dir = MakeMeshDir({});
  std::ofstream(JoinPath(options.mesh_dir, "000000.png")) << "x";
  EXPECT_NE(InputErrorMessage([&] {
              OpenMeshSequence(options);
            }).find("has no .ply or .obj files"),
            std::string::npos);
  options.mesh_dir = MakeMeshDir({"000001.ply", "1.obj"});
  EXPECT_NE(InputErrorMessage([&] {
              OpenMeshSequence(options);
            }).find("are both frame 1"),
            std::string::npos);
  options.mesh_dir = MakeMeshDir({"000001.ply"});
  options.first_frame = 1;
  EXPECT_NE(InputErrorMessage([&] {
              OpenMeshSequence(options);
            }).find("selects no frame of the 1 meshes"),
            std::string::npos);
  options.first_frame = 0;
  options.scale = 0;
  EXPECT_NE(InputErrorMessage([&] {
              OpenMeshSequence(options);
            }).find("scale must be positive"),
            std::string::npos);
}

TEST(LoadMeshObservations, ScalesSamplesAndSkipsEmptyMeshes) {
  const std::string dir = MakeMeshDir({"000000.ply", "000002.obj"});
  TriangleMesh empty = LongBox();
  empty.faces.clear();
  WriteMesh(JoinPath(dir, "000001.ply"), empty);
  MeshSequenceOptions options;
  options.mesh_dir = dir;
  options.scale = 0.5;
  const std::vector<FrameObservation> frames =
      LoadMeshObservations(OpenMeshSequence(options), /*max_points=*/50);
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_TRUE(frames[0].usable());
  EXPECT_FALSE(frames[1].usable());
  EXPECT_EQ(frames[1].name, JoinPath(dir, "000001.ply"));
  EXPECT_TRUE(frames[2].usable());
  for (const FrameObservation* frame : {&frames[0], &frames[2]}) {
    EXPECT_TRUE(frame->whole_surface);
    ASSERT_EQ(frame->points.size(), 50u);
    for (const Eigen::Vector3d& point : frame->points) {
      EXPECT_LE(point.z(), 0.5 + 1e-12);  // The 1 m box scaled by 0.5.
      EXPECT_LE(point.x(), 0.05 + 1e-12);
    }
  }
  // Each frame its own seed (1 + frame number): the same box, other samples.
  EXPECT_NE(frames[0].points, frames[2].points);
}

TEST(LoadMeshObservations, NoMeshWithSurfaceFails) {
  const std::string dir = MakeMeshDir({});
  TriangleMesh empty = LongBox();
  empty.faces.clear();
  WriteMesh(JoinPath(dir, "000000.ply"), empty);
  WriteMesh(JoinPath(dir, "000001.ply"), empty);
  MeshSequenceOptions options;
  options.mesh_dir = dir;
  const MeshSequence sequence = OpenMeshSequence(options);
  EXPECT_EQ(InputErrorMessage([&] { LoadMeshObservations(sequence, 10); }),
            "no mesh in '" + dir + "' has a surface to fit (" +
                JoinPath(dir, "000000.ply") + ": the mesh has no faces, ...)");
}

TEST(LoadMeshObservations, UnreadableMeshFailsNamingTheFirstOne) {
  const std::string dir = MakeMeshDir({"000000.ply", "000003.ply"});
  std::ofstream(JoinPath(dir, "000001.ply")) << "not a mesh\n";
  std::ofstream(JoinPath(dir, "000002.obj")) << "f 1 2 3\n";
  MeshSequenceOptions options;
  options.mesh_dir = dir;
  const MeshSequence sequence = OpenMeshSequence(options);
  const std::string message =
      InputErrorMessage([&] { LoadMeshObservations(sequence, 10); });
  EXPECT_NE(message.find("000001.ply"), std::string::npos) << message;
  EXPECT_EQ(message.find('\n'), std::string::npos) << message;
}

}  // namespace
}  // namespace pina
