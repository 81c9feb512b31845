// pina_export: a learned avatar as a rigged glTF 2.0 binary (.glb) for game
// engines and DCC tools: the canonical mesh (MISE at the canonical pose, as
// pina_fit and pina_animate extract it) skinned to the 24-joint skeleton with
// the skinning network's 4 largest weights per vertex, the skeleton in the
// canonical (bind) pose, and optionally a motion as an animation clip
// (pina_ceres/fit/gltf_export.h has the layout).
//
//   pina_export --avatar=A.avatar --output=avatar.glb
//               [--motion=NAME|poses.npz] [--num_frames=N]
//               [--body_model=smpl.npz]
//               [--mise_base_resolution=32] [--mise_upsampling_steps=2]
//
// The exported avatar moves with linear blend skinning only: the shape
// network's pose-dependent detail (a pose-conditioned avatar's shape at each
// pose, which pina_animate re-extracts per frame) is lost, as are the weights
// beyond the 4 largest. NAME is a procedural motion of
// pina_ceres/body/motion.h; a .npz is a pose sequence (poses (N, 72),
// trans (N, 3)); keyframes are at 30 fps. Writes the .glb atomically.
#include <gflags/gflags.h>
#include <glog/logging.h>

#include <chrono>
#include <string>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/data/sequence_flags.h"  // --body_model.
#include "pina_ceres/fit/avatar.h"
#include "pina_ceres/fit/avatar_color.h"
#include "pina_ceres/fit/avatar_mesh.h"
#include "pina_ceres/fit/gltf_export.h"
#include "pina_ceres/geometry/mise.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "pina_ceres/util/tool_main.h"
#include "tools/mise_flags.h"

DEFINE_string(avatar, "", "The .avatar file to export.");
DEFINE_string(output, "", "The .glb file to write.");
DEFINE_string(motion,
              "",
              "Optional animation clip: a procedural motion name (squat, "
              "arm_raise, reach, twist, walk, turn, ...) or a pose-sequence "
              ".npz; empty = the rigged avatar without animation.");
DEFINE_int32(num_frames,
             0,
             "Keyframes of the clip (30 fps): for a procedural motion the "
             "length of its cycle (0 = 60), for a .npz the first N frames "
             "(0 = all).");

namespace pina {
namespace {

constexpr int kDefaultProceduralFrames = 60;

int Run() {
  const std::string output = ResolveFlagPath("output");
  const std::string avatar_path = ResolveFlagPath("avatar");
  PINA_INPUT_CHECK(!output.empty(), "no output file given (--output=X.glb)");
  PINA_INPUT_CHECK(!avatar_path.empty(), "no avatar given (--avatar)");
  PINA_INPUT_CHECK(FLAGS_num_frames >= 0, "--num_frames must be >= 0");
  PINA_INPUT_CHECK(!FLAGS_motion.empty() || FLAGS_num_frames == 0,
                   "--num_frames needs a --motion");
  const MiseOptions mise = MiseOptionsFromFlags();
  // Everything is read before anything is written: bad input leaves no
  // output behind.
  const Avatar avatar = ReadAvatar(avatar_path);
  const BodyModel body =
      LoadAvatarBodyModel(avatar, avatar_path, ResolveFlagPath("body_model"));
  PoseSequence motion;
  GltfExportOptions options;
  if (!FLAGS_motion.empty()) {
    const std::string motion_name = IsPoseSequenceFile(FLAGS_motion)
                                        ? ResolveFlagPath("motion")
                                        : FLAGS_motion;
    motion =
        LoadMotion(motion_name, FLAGS_num_frames, kDefaultProceduralFrames);
    options.animation_name = FLAGS_motion;
  }

  LOG(INFO) << "pina_export: " << avatar_path << ", body '" << body.source
            << "', MISE " << mise.base_resolution << " x 2^"
            << mise.num_upsampling_steps << ", "
            << (FLAGS_motion.empty() ? std::string("no animation")
                                     : StrCat("motion ",
                                              FLAGS_motion,
                                              " (",
                                              motion.num_frames(),
                                              " frames)"));
  const auto start = std::chrono::steady_clock::now();
  TriangleMesh canonical = CanonicalAvatarMesh(
      avatar, avatar.canonical_pose, CanonicalAvatarBox(avatar, body), mise);
  PINA_INPUT_CHECK(canonical.num_faces() > 0,
                   avatar_path,
                   ": the shape network has no surface in the canonical box");
  // A coloured avatar (fitted with colour images) exports its colours.
  if (avatar.has_color())
    CanonicalColorField(avatar.color_mesh).ColorMesh(&canonical);
  const std::string parent = ParentPath(output);
  if (!parent.empty()) CreateDirectories(parent);
  WriteRiggedGltf(output,
                  avatar,
                  body,
                  canonical,
                  FLAGS_motion.empty() ? nullptr : &motion,
                  options);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  LOG(INFO) << "wrote " << output << ": " << canonical.num_vertices()
            << " vertices, " << canonical.num_faces() << " faces, " << seconds
            << " s";
  return 0;
}

}  // namespace
}  // namespace pina

int main(int argc, char** argv) {
  return pina::RunTool(
      argc,
      argv,
      "Exports a learned avatar as a rigged glTF 2.0 binary (.glb): the "
      "canonical mesh (MISE at the canonical pose) with normals, the 24-joint "
      "skeleton in the canonical (bind) pose with inverse bind matrices, the "
      "skinning network's 4 largest weights per vertex (renormalised), and "
      "optionally a motion as an animation clip (joint rotations and root "
      "translation, 30 fps). The exported avatar moves with linear blend "
      "skinning only: the shape network's pose-dependent detail is lost.\n"
      "\n"
      "Example:\n"
      "  pina_export --avatar=out/demo/fit/fitted.avatar --motion=squat "
      "--output=out/avatar.glb",
      {"body_model"},
      pina::Run);
}
