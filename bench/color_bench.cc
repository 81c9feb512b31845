// Colour accuracy of a learned avatar against a pina_synth scenario's
// ground-truth colour images (BENCHMARKS.md, "Colour"): the avatar (with its
// fused colour, pina_fit with --color_dir) is posed with the true poses of
// every evaluated frame, rendered into the scenario's camera (vertex colours,
// unshaded, pina_synth's background where the avatar does not cover) and
// compared over the true person's pixels (the ground-truth mesh rendered):
// PSNR (RGB) and SSIM (luma, 11 x 11 Gaussian window), eval/image_metrics.h.
// The same geometry with one constant colour, the mean colour of the person
// in the training frames' colour images (the best constant in the L2 sense
// over those), is the baseline; the silhouette IoU of the avatar against the
// true mask, and the colour fused from the same training frames onto the
// true geometry (gt/canonical.ply posed by gt/train/, with the true poses;
// and the constant on it), say how much of the error is geometry.
//
//   color_bench --avatar=OUT/fitted.avatar --scenario=SCENARIO
//               [--split=train|test] [--eval_first=1 --eval_stride=2]
//               [--baseline_first_frame=0 --baseline_stride=2]
//
// train: color/, gt/train/ and gt_poses.npz (e.g. the odd frames when the fit
// used --frame_stride=2); test: the unseen motion, gt/test_color/, gt/test/
// and gt/test_poses.npz. Meshes by MISE 32 x 2^2 (the tools' default).
// Prints one line per frame and the means.
#include <gflags/gflags.h>

#include <cstdio>
#include <vector>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/data/sequence.h"
#include "pina_ceres/data/sequence_flags.h"  // --body_model, --cam_from_world.
#include "pina_ceres/deform/canonical_skeleton.h"
#include "pina_ceres/eval/image_metrics.h"
#include "pina_ceres/fit/avatar.h"
#include "pina_ceres/fit/avatar_color.h"
#include "pina_ceres/fit/avatar_mesh.h"
#include "pina_ceres/geometry/depth_renderer.h"
#include "pina_ceres/geometry/mesh_io.h"
#include "pina_ceres/io/image_io.h"
#include "pina_ceres/synth/synthetic_sequence.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "pina_ceres/util/tool_main.h"

DEFINE_string(avatar, "", "The avatar (.avatar) with colour.");
DEFINE_string(scenario, "", "The pina_synth folder with colour images.");
DEFINE_string(split, "train", "train (training motion) or test (unseen).");
DEFINE_int32(eval_first, 1, "First evaluated frame.");
DEFINE_int32(eval_stride, 2, "Evaluate every n-th frame.");
DEFINE_int32(baseline_first_frame,
             0,
             "First training frame of the constant-colour baseline's mean.");
DEFINE_int32(baseline_stride, 2, "Stride of those training frames.");
DEFINE_string(write_images,
              "",
              "Folder for each frame's truth | avatar | constant images.");

namespace pina {
namespace {

Image<uint8_t> ReadFrameColor(const std::string& dir, int frame) {
  return ReadColorImage(JoinPath(dir, FrameFileName(frame, ".png")));
}

int Run() {
  PINA_INPUT_CHECK(!FLAGS_avatar.empty() && !FLAGS_scenario.empty(),
                   "--avatar and --scenario are required");
  PINA_INPUT_CHECK(FLAGS_split == "train" || FLAGS_split == "test",
                   "--split must be train or test");
  PINA_INPUT_CHECK(FLAGS_eval_stride > 0 && FLAGS_baseline_stride > 0,
                   "strides must be positive");
  const Avatar avatar = ReadAvatar(FLAGS_avatar);
  PINA_INPUT_CHECK(
      avatar.has_color(), FLAGS_avatar, ": the avatar has no colour");
  const BodyModel body =
      LoadAvatarBodyModel(avatar, FLAGS_avatar, ResolveFlagPath("body_model"));
  const MiseOptions mise;  // pina_fit's and pina_animate's defaults.
  const std::string& scenario = FLAGS_scenario;
  const CameraIntrinsics camera =
      ReadIntrinsicsJson(JoinPath(scenario, "intrinsics.json"));
  Eigen::Isometry3d cam_from_world =
      SyntheticCamFromWorld(SyntheticSequenceOptions());
  CamFromWorldFromFlags(&cam_from_world);
  const bool train = FLAGS_split == "train";
  const PoseSequence truth = ReadPoseSequence(
      JoinPath(scenario, train ? "gt_poses.npz" : "gt/test_poses.npz"));
  const std::string color_dir =
      JoinPath(scenario, train ? "color" : "gt/test_color");
  const std::string mesh_dir =
      JoinPath(scenario, train ? "gt/train" : "gt/test");
  const Eigen::Vector3f background =
      SyntheticSequenceOptions().color_background;

  // The baseline's constant: the mean colour of the person in the training
  // frames (true masks).
  const PoseSequence training_truth =
      ReadPoseSequence(JoinPath(scenario, "gt_poses.npz"));
  // The same training frames fuse a colour onto the true geometry
  // (gt/canonical.ply, posed by gt/train/, which keep its vertex order): what
  // the fusion gives without geometry or pose errors.
  const TriangleMesh true_canonical =
      ReadMesh(JoinPath(scenario, "gt/canonical.ply"));
  std::vector<ColorFrame> training_frames;
  std::vector<std::vector<Eigen::Vector3d>> training_vertices;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  int64_t count = 0;
  for (int f = FLAGS_baseline_first_frame; f < training_truth.num_frames();
       f += FLAGS_baseline_stride) {
    ColorFrame frame;
    frame.color = ReadFrameColor(JoinPath(scenario, "color"), f);
    frame.depth =
        ReadDepthPng(JoinPath(scenario, "depth/" + FrameFileName(f, ".png")));
    frame.mask =
        ReadMaskPng(JoinPath(scenario, "mask/" + FrameFileName(f, ".png")));
    frame.cam_from_world = cam_from_world;
    const TriangleMesh posed =
        ReadMesh(JoinPath(scenario, "gt/train/" + FrameFileName(f, ".ply")));
    PINA_INPUT_CHECK(posed.num_vertices() == true_canonical.num_vertices(),
                     scenario,
                     ": gt/train/ and gt/canonical.ply differ in vertices");
    const Image<uint8_t> mask =
        DepthMask(RenderDepth(posed, camera, cam_from_world));
    for (int y = 0; y < camera.height; ++y) {
      for (int x = 0; x < camera.width; ++x) {
        if (mask.at(x, y) == 0) continue;
        for (int c = 0; c < 3; ++c) mean[c] += frame.color.at(x, y, c) / 255.0;
        ++count;
      }
    }
    training_frames.push_back(std::move(frame));
    training_vertices.push_back(posed.vertices);
  }
  PINA_INPUT_CHECK(count > 0, scenario, ": no person in the training frames");
  mean /= static_cast<double>(count);
  const std::vector<Eigen::Vector3f> true_geometry_colors =
      FuseVertexColors(true_canonical,
                       training_vertices,
                       training_frames,
                       ColorRegistration::Aligned(camera))
          .colors;

  const CanonicalSkeleton skeleton(BodyPoser(body, avatar.betas),
                                   avatar.canonical_pose);
  const Eigen::AlignedBox3d box = CanonicalAvatarBox(avatar, body);
  const CanonicalColorField field(avatar.color_mesh);
  constexpr int kScores = 9;
  double sums[kScores] = {};
  int num_evaluated = 0;
  std::printf(
      "frame,psnr_db,ssim,constant_psnr_db,constant_ssim,mask_iou,"
      "true_geometry_psnr_db,true_geometry_ssim,true_constant_psnr_db,"
      "true_constant_ssim\n");
  for (int f = FLAGS_eval_first; f < truth.num_frames();
       f += FLAGS_eval_stride) {
    const Image<uint8_t> reference = ReadFrameColor(color_dir, f);
    TriangleMesh true_mesh =
        ReadMesh(JoinPath(mesh_dir, FrameFileName(f, ".ply")));
    const DepthRender true_render =
        RenderDepth(true_mesh, camera, cam_from_world);
    const Image<uint8_t> person = DepthMask(true_render);
    true_mesh.vertex_colors = true_geometry_colors;
    const Image<uint8_t> true_geometry = RenderVertexColors(
        true_render, true_mesh, camera, cam_from_world, background);
    true_mesh.vertex_colors.assign(true_mesh.num_vertices(),
                                   mean.cast<float>());
    const Image<uint8_t> true_constant = RenderVertexColors(
        true_render, true_mesh, camera, cam_from_world, background);
    TriangleMesh canonical =
        CanonicalAvatarMesh(avatar, truth.poses[f], box, mise);
    field.ColorMesh(&canonical);
    TriangleMesh posed = SkinCanonicalMesh(
        avatar, skeleton, canonical, truth.poses[f], truth.translations[f]);
    const DepthRender render = RenderDepth(posed, camera, cam_from_world);
    const Image<uint8_t> learned =
        RenderVertexColors(render, posed, camera, cam_from_world, background);
    posed.vertex_colors.assign(posed.num_vertices(), mean.cast<float>());
    const Image<uint8_t> constant =
        RenderVertexColors(render, posed, camera, cam_from_world, background);
    if (!FLAGS_write_images.empty()) {
      CreateDirectories(FLAGS_write_images);
      Image<uint8_t> strip(3 * camera.width, camera.height, 3);
      const Image<uint8_t>* parts[3] = {&reference, &learned, &constant};
      for (int k = 0; k < 3; ++k) {
        for (int y = 0; y < camera.height; ++y) {
          for (int x = 0; x < camera.width; ++x) {
            for (int c = 0; c < 3; ++c) {
              strip.at(k * camera.width + x, y, c) = parts[k]->at(x, y, c);
            }
          }
        }
      }
      WritePng(JoinPath(FLAGS_write_images, FrameFileName(f, ".png")), strip);
    }
    int64_t both = 0, either = 0;
    for (size_t i = 0; i < person.pixels.size(); ++i) {
      const bool a = person.pixels[i] != 0, b = render.face[i] >= 0;
      both += a && b;
      either += a || b;
    }
    const double scores[kScores] = {
        MaskedPsnr(learned, reference, person),
        MaskedSsim(learned, reference, person),
        MaskedPsnr(constant, reference, person),
        MaskedSsim(constant, reference, person),
        either > 0 ? double(both) / either : 0.0,
        MaskedPsnr(true_geometry, reference, person),
        MaskedSsim(true_geometry, reference, person),
        MaskedPsnr(true_constant, reference, person),
        MaskedSsim(true_constant, reference, person)};
    std::printf("%d", f);
    for (int k = 0; k < kScores; ++k) {
      std::printf(",%.4g", scores[k]);
      sums[k] += scores[k];
    }
    std::printf("\n");
    ++num_evaluated;
  }
  PINA_INPUT_CHECK(num_evaluated > 0, "no frame to evaluate");
  std::printf("mean");
  for (int k = 0; k < kScores; ++k)
    std::printf(",%.4g", sums[k] / num_evaluated);
  std::printf("\n");
  return 0;
}

}  // namespace
}  // namespace pina

int main(int argc, char** argv) {
  return pina::RunTool(
      argc,
      argv,
      "color_bench --avatar=OUT/fitted.avatar --scenario=SCENARIO "
      "[--split=train|test]\n"
      "Colour PSNR / SSIM of a learned avatar against a pina_synth "
      "scenario's colour images.",
      pina::Run);
}
