// pina_animate: a learned avatar animated with a motion it was not trained on.
// Each frame's mesh is the avatar's canonical shape at the frame's pose
// conditioning (MISE, pina_ceres/geometry/mise.h), forward-skinned with the
// avatar's skinning network (pina_ceres/fit/avatar_mesh.h).
//
//   pina_animate --avatar=A.avatar --motion=NAME|poses.npz --output_dir=OUT
//                [--num_frames=N] [--turn_degrees=0] [--body_model=smpl.npz]
//                [--mise_base_resolution=32] [--mise_upsampling_steps=2]
//
// NAME is a procedural motion of pina_ceres/body/motion.h (the unseen test
// motions are squat, arm_raise, reach, twist); a .npz is a pose sequence
// (poses (N, 72), trans (N, 3)); its betas are ignored, the avatar keeps its
// own shape. Writes OUT/meshes/NNNNNN.ply, one per frame, OUT/preview.png
// and OUT/pina_animate.log; an avatar with colour (pina_fit with colour
// images) gives coloured meshes and preview.
#include <gflags/gflags.h>
#include <glog/logging.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/data/sequence_flags.h"  // --body_model.
#include "pina_ceres/deform/canonical_skeleton.h"
#include "pina_ceres/fit/avatar.h"
#include "pina_ceres/fit/avatar_color.h"
#include "pina_ceres/fit/avatar_mesh.h"
#include "pina_ceres/geometry/mesh_io.h"
#include "pina_ceres/geometry/mesh_preview.h"
#include "pina_ceres/geometry/mise.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "pina_ceres/util/tool_main.h"
#include "tools/mise_flags.h"

DEFINE_string(avatar, "", "The .avatar file to animate.");
DEFINE_string(motion,
              "",
              "A procedural motion name (squat, arm_raise, reach, twist are "
              "not seen in training; walk, turn are) or a pose-sequence .npz.");
DEFINE_string(output_dir, "", "Folder for meshes/ and the log.");
DEFINE_int32(num_frames,
             0,
             "Frames to write: for a procedural motion the length of its "
             "cycle (0 = 60), for a .npz the first N frames (0 = all).");
DEFINE_double(turn_degrees,
              0.0,
              "Procedural motions: total rotation about the vertical axis.");

namespace pina {
namespace {

constexpr int kDefaultProceduralFrames = 60;

int Run() {
  const std::string output_dir = ResolveFlagPath("output_dir");
  const std::string avatar_path = ResolveFlagPath("avatar");
  const std::string motion_name = IsPoseSequenceFile(FLAGS_motion)
                                      ? ResolveFlagPath("motion")
                                      : FLAGS_motion;
  PINA_INPUT_CHECK(!output_dir.empty(),
                   "no output folder given (--output_dir)");
  PINA_INPUT_CHECK(!avatar_path.empty(), "no avatar given (--avatar)");
  PINA_INPUT_CHECK(!FLAGS_motion.empty(),
                   "no motion given (--motion=NAME or poses.npz)");
  PINA_INPUT_CHECK(FLAGS_num_frames >= 0, "--num_frames must be >= 0");
  const MiseOptions mise = MiseOptionsFromFlags();
  // Everything is read before anything is written: bad input leaves no
  // output behind.
  const Avatar avatar = ReadAvatar(avatar_path);
  const BodyModel body =
      LoadAvatarBodyModel(avatar, avatar_path, ResolveFlagPath("body_model"));
  const PoseSequence motion = LoadMotion(motion_name,
                                         FLAGS_num_frames,
                                         kDefaultProceduralFrames,
                                         FLAGS_turn_degrees);

  const std::string mesh_dir = JoinPath(output_dir, "meshes");
  CreateDirectories(mesh_dir);
  LogToFile(JoinPath(output_dir, "pina_animate.log"));
  const int num_frames = motion.num_frames();
  LOG(INFO) << "pina_animate: " << avatar_path << ", body '" << body.source
            << "', motion " << motion_name << " (" << num_frames
            << " frames), MISE " << mise.base_resolution << " x 2^"
            << mise.num_upsampling_steps;

  const CanonicalSkeleton skeleton(BodyPoser(body, avatar.betas),
                                   avatar.canonical_pose);
  const Eigen::AlignedBox3d box = CanonicalAvatarBox(avatar, body);
  // Without pose conditioning the canonical shape is the same in every
  // frame: extract it once.
  // An avatar with colour colours every extracted mesh from its coloured
  // canonical mesh (closest point in canonical space).
  std::unique_ptr<CanonicalColorField> color_field;
  if (avatar.has_color()) {
    color_field = std::make_unique<CanonicalColorField>(avatar.color_mesh);
  }
  TriangleMesh fixed_canonical;
  if (!avatar.shape_options.pose_conditioning) {
    fixed_canonical =
        CanonicalAvatarMesh(avatar, avatar.canonical_pose, box, mise);
    if (color_field != nullptr) color_field->ColorMesh(&fixed_canonical);
  }
  // Up to five evenly spaced frames go into preview.png.
  const int preview_step = std::max(1, (num_frames + 4) / 5);
  std::vector<TriangleMesh> preview_meshes;
  const auto start = std::chrono::steady_clock::now();
  for (int frame = 0; frame < num_frames; ++frame) {
    const PoseVector& pose = motion.poses[frame];
    TriangleMesh canonical;
    if (avatar.shape_options.pose_conditioning) {
      canonical = CanonicalAvatarMesh(avatar, pose, box, mise);
      if (color_field != nullptr) color_field->ColorMesh(&canonical);
    } else {
      canonical = fixed_canonical;
    }
    PINA_INPUT_CHECK(canonical.num_faces() > 0,
                     avatar_path,
                     ": the shape network has no surface in the canonical box "
                     "at frame ",
                     frame);
    const TriangleMesh posed = SkinCanonicalMesh(
        avatar, skeleton, canonical, pose, motion.translations[frame]);
    WriteMesh(JoinPath(mesh_dir, FrameFileName(frame, ".ply")), posed);
    if (frame % preview_step == 0) preview_meshes.push_back(posed);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
            .count();
    LOG(INFO) << "frame " << frame + 1 << "/" << num_frames << ": "
              << posed.num_vertices() << " vertices, " << seconds
              << " s, about "
              << seconds / (frame + 1) * (num_frames - frame - 1) << " s left";
  }
  WriteMeshPreview(JoinPath(output_dir, "preview.png"),
                   preview_meshes,
                   MeshPreviewOptions());
  LOG(INFO) << "wrote " << num_frames << " meshes to " << mesh_dir
            << " and preview.png";
  return 0;
}

}  // namespace
}  // namespace pina

int main(int argc, char** argv) {
  return pina::RunTool(
      argc,
      argv,
      "Animates a learned avatar with a motion it was not trained on: a "
      "procedural motion (squat, arm_raise, reach, twist, walk, turn, ...) "
      "or a pose-sequence .npz; writes one mesh per frame "
      "(OUT/meshes/NNNNNN.ply), preview.png and pina_animate.log.\n"
      "\n"
      "Example:\n"
      "  pina_animate --avatar=out/demo/fit/fitted.avatar --motion=squat "
      "--num_frames=10 --output_dir=out/animate",
      {"body_model"},
      pina::Run);
}
