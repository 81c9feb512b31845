#include "pina_ceres/fit/avatar_color.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <vector>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/eval/image_metrics.h"
#include "pina_ceres/geometry/depth_renderer.h"
#include "pina_ceres/io/npz.h"
#include "pina_ceres/synth/subject_albedo.h"
#include "pina_ceres/synth/synthetic_sequence.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

namespace pina {
namespace {

// A square grid in the plane z = depth of the camera frame, facing the camera
// (which looks along +z): corners (x0, y0) to (x1, y1), n x n vertices.
TriangleMesh FacingGrid(
    double x0, double y0, double x1, double y1, double depth, int n) {
  TriangleMesh grid;
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      grid.vertices.emplace_back(
          x0 + (x1 - x0) * i / (n - 1), y0 + (y1 - y0) * j / (n - 1), depth);
    }
  }
  for (int j = 0; j + 1 < n; ++j) {
    for (int i = 0; i + 1 < n; ++i) {
      const int a = j * n + i, b = a + 1, c = a + n, d = c + 1;
      // Normals towards -z, the camera.
      grid.faces.emplace_back(a, c, b);
      grid.faces.emplace_back(b, c, d);
    }
  }
  return grid;
}

// A green wall with a red card in front of its middle: the wall's vertices
// behind the card are not seen (the observed depth is the card's), so they
// take the wall's colour from their neighbours, not the card's; the wall's
// border against the grey background keeps its colour too (edge margin).
TEST(AvatarColor, OccludedVerticesDoNotTakeTheOccludersColour) {
  const CameraIntrinsics camera{160, 120, 150.0, 150.0, 79.5, 59.5};
  const Eigen::Vector3f green(0.1f, 0.7f, 0.2f), red(0.9f, 0.1f, 0.1f);
  const Eigen::Vector3f background(0.5f, 0.5f, 0.5f);
  const TriangleMesh wall = FacingGrid(-0.6, -0.45, 0.6, 0.45, 2.0, 25);
  const TriangleMesh card = FacingGrid(-0.2, -0.15, 0.2, 0.15, 1.5, 5);
  TriangleMesh scene = wall;
  const int offset = scene.num_vertices();
  scene.vertices.insert(
      scene.vertices.end(), card.vertices.begin(), card.vertices.end());
  for (const Eigen::Vector3i& face : card.faces) {
    scene.faces.push_back(face + Eigen::Vector3i::Constant(offset));
  }
  scene.vertex_colors.assign(offset, green);
  scene.vertex_colors.resize(scene.num_vertices(), red);
  const Eigen::Isometry3d identity = Eigen::Isometry3d::Identity();
  const DepthRender render = RenderDepth(scene, camera, identity);

  ColorFrame frame;
  frame.color = RenderVertexColors(render, scene, camera, identity, background);
  frame.depth = DepthToImage(render);
  frame.mask = DepthMask(render);
  const ColorRegistration aligned = ColorRegistration::Aligned(camera);
  const ColorFusionResult fused =
      FuseVertexColors(wall, {wall.vertices}, {frame}, aligned);

  int hidden = 0;
  for (int v = 0; v < wall.num_vertices(); ++v) {
    const Eigen::Vector3d& p = wall.vertices[v];
    // Behind the card as seen from the camera (the card at 1.5 m covers
    // |x| < 0.267, |y| < 0.2 of the wall at 2 m).
    if (std::abs(p.x()) < 0.25 && std::abs(p.y()) < 0.18) {
      ++hidden;
      EXPECT_EQ(fused.num_samples[v], 0) << v;
    }
    EXPECT_LT((fused.colors[v] - green).norm(), 0.02) << v;
  }
  EXPECT_GT(hidden, 20);
  EXPECT_GE(fused.num_unseen, hidden);
  EXPECT_EQ(fused.num_unreached, 0);

  // The observed-depth test is what keeps the card out: without it the
  // hidden vertices take red.
  ColorFusionOptions no_depth_test;
  no_depth_test.depth_tolerance = 10.0;
  no_depth_test.depth_jump = 10.0;
  const ColorFusionResult fooled =
      FuseVertexColors(wall, {wall.vertices}, {frame}, aligned, no_depth_test);
  int red_vertices = 0;
  for (const Eigen::Vector3f& color : fooled.colors) {
    red_vertices += (color - red).norm() < 0.05;
  }
  EXPECT_GT(red_vertices, hidden / 2);
}

// Registered (not aligned) colour: a colour camera of another size, shifted
// sideways, sees the same wall; the fused colours are the same.
TEST(AvatarColor, RegisteredColourCameraProjectsThroughTheExtrinsics) {
  const CameraIntrinsics depth_camera{160, 120, 150.0, 150.0, 79.5, 59.5};
  const CameraIntrinsics color_camera{200, 150, 190.0, 190.0, 99.5, 74.5};
  TriangleMesh wall = FacingGrid(-0.6, -0.45, 0.6, 0.45, 2.0, 25);
  for (const Eigen::Vector3d& p : wall.vertices) {
    wall.vertex_colors.emplace_back(
        0.5f + 0.6f * p.x(), 0.5f + 0.8f * p.y(), 0.4f);
  }
  ColorRegistration registration;
  registration.depth_camera = depth_camera;
  registration.color_camera = color_camera;
  registration.color_from_depth.translation() = Eigen::Vector3d(-0.05, 0, 0);
  const Eigen::Isometry3d identity = Eigen::Isometry3d::Identity();
  const DepthRender depth = RenderDepth(wall, depth_camera, identity);
  ColorFrame frame;
  frame.depth = DepthToImage(depth);
  frame.color = RenderVertexColors(
      RenderDepth(wall, color_camera, registration.color_from_depth),
      wall,
      color_camera,
      registration.color_from_depth,
      Eigen::Vector3f::Zero());
  const ColorFusionResult fused =
      FuseVertexColors(wall, {wall.vertices}, {frame}, registration);
  int seen = 0;
  for (int v = 0; v < wall.num_vertices(); ++v) {
    if (fused.num_samples[v] == 0) continue;
    ++seen;
    EXPECT_LT((fused.colors[v] - wall.vertex_colors[v]).norm(), 0.01) << v;
  }
  EXPECT_GT(seen, wall.num_vertices() / 2);
}

// The canonical colour lookup: colours of a coarse sphere (an affine function
// of the position) onto a finer one.
TEST(AvatarColor, ColorFieldColoursAnotherMeshFromTheClosestPoint) {
  const auto color_at = [](const Eigen::Vector3d& p) {
    return Eigen::Vector3f(
        0.5 + 0.8 * p.x(), 0.5 + 0.6 * p.y(), 0.3 + 0.5 * p.z());
  };
  TriangleMesh coarse = MakeIcosphere(Eigen::Vector3d::Zero(), 0.5, 3);
  for (const Eigen::Vector3d& p : coarse.vertices) {
    coarse.vertex_colors.push_back(color_at(p));
  }
  const CanonicalColorField field(coarse);
  TriangleMesh fine = MakeIcosphere(Eigen::Vector3d::Zero(), 0.5, 4);
  field.ColorMesh(&fine);
  ASSERT_EQ(fine.vertex_colors.size(), fine.vertices.size());
  for (int v = 0; v < fine.num_vertices(); ++v) {
    // Fine vertices lie up to ~6 mm off the coarse triangles.
    EXPECT_LT((fine.vertex_colors[v] - color_at(fine.vertices[v])).norm(),
              0.01);
  }
}

// Colour learning on a synthetic subject: the skirt subject (known albedo,
// rendered by pina_synth's code with Kinect-like depth and colour noise) turns
// a full circle in 12 frames; the colour is fused from the 6 even frames onto
// its canonical mesh and rendered in the 6 odd (held-out) frames' views. Over
// the person's pixels it must beat the best constant colour (the mean colour
// of the training frames' person pixels) by kMarginDb. The geometry is the
// subject's own (this tests the fusion, visibility and robustness, not the
// learned shape; BENCHMARKS.md measures a pina_fit avatar).
// Measured (2026-12-17): fused 22.4 dB / SSIM 0.92, constant 11.0 dB / 0.34
// (without the edge rejection, edge_rejection = 0: 23.8 dB, the exact
// geometry has no misregistration to guard against; what remains is the
// per-vertex resolution, 2 cm, and vertices only the held-out views see).
TEST(AvatarColor, FusedColourBeatsTheMeanColourOnHeldOutFrames) {
  constexpr double kMarginDb = 8.0;
  const BodyModel body = MakeDefaultBody();
  SyntheticSequenceOptions options;
  options.num_frames = 12;
  options.turn_degrees = 330;  // 30 degrees a frame.
  options.subject = ClothedSubjectPreset("skirt");
  options.subject.voxel_size = 0.02;
  options.noise = SensorNoisePreset("kinect");
  options.write_gt_meshes = false;
  options.write_color = true;
  options.color_noise = 0.01;
  const ClothedSubject subject(body, Eigen::VectorXd(), options.subject);
  const std::string dir = MakeTestDir();
  WriteSyntheticSequence(subject, options, dir);
  const PoseSequence truth = ReadPoseSequence(JoinPath(dir, "gt_poses.npz"));
  const Eigen::Isometry3d cam_from_world = SyntheticCamFromWorld(options);
  const CameraIntrinsics& camera = options.camera;

  std::vector<ColorFrame> frames;
  std::vector<std::vector<Eigen::Vector3d>> posed;
  Eigen::Vector3d mean_color = Eigen::Vector3d::Zero();
  int64_t num_pixels = 0;
  for (int f = 0; f < options.num_frames; f += 2) {
    ColorFrame frame;
    frame.color =
        ReadColorImage(JoinPath(dir, "color/" + FrameFileName(f, ".png")));
    frame.depth =
        ReadDepthPng(JoinPath(dir, "depth/" + FrameFileName(f, ".png")));
    frame.mask = ReadMaskPng(JoinPath(dir, "mask/" + FrameFileName(f, ".png")));
    frame.cam_from_world = cam_from_world;
    for (int y = 0; y < camera.height; ++y) {
      for (int x = 0; x < camera.width; ++x) {
        if (frame.mask.at(x, y) == 0) continue;
        for (int c = 0; c < 3; ++c)
          mean_color[c] += frame.color.at(x, y, c) / 255.0;
        ++num_pixels;
      }
    }
    frames.push_back(std::move(frame));
    posed.push_back(
        subject.PosedMesh(truth.poses[f], truth.translations[f]).vertices);
  }
  mean_color /= static_cast<double>(num_pixels);
  const ColorFusionResult fused =
      FuseVertexColors(subject.canonical_mesh(),
                       posed,
                       frames,
                       ColorRegistration::Aligned(camera));
  // Never seen: the inside of the skirt's shell, the legs under it, soles,
  // armpits (measured 38 %; 31 % without the edge and depth tests).
  EXPECT_LT(fused.num_unseen, subject.canonical_mesh().num_vertices() / 2);
  // Mean PSNR and SSIM over the held-out frames of the canonical mesh with
  // `colors`, over the person's pixels.
  const auto held_out_scores = [&](const std::vector<Eigen::Vector3f>& colors,
                                   double* psnr,
                                   double* ssim) {
    *psnr = *ssim = 0;
    int num_held_out = 0;
    for (int f = 1; f < options.num_frames; f += 2) {
      TriangleMesh mesh =
          subject.PosedMesh(truth.poses[f], truth.translations[f]);
      const Image<uint8_t> truth_color =
          ReadColorImage(JoinPath(dir, "color/" + FrameFileName(f, ".png")));
      const DepthRender render = RenderDepth(mesh, camera, cam_from_world);
      mesh.vertex_colors = colors;
      const Image<uint8_t> rendered = RenderVertexColors(
          render, mesh, camera, cam_from_world, options.color_background);
      *psnr += MaskedPsnr(rendered, truth_color, DepthMask(render));
      *ssim += MaskedSsim(rendered, truth_color, DepthMask(render));
      ++num_held_out;
    }
    *psnr /= num_held_out;
    *ssim /= num_held_out;
  };
  double fused_psnr = 0, constant_psnr = 0, fused_ssim = 0, constant_ssim = 0;
  held_out_scores(fused.colors, &fused_psnr, &fused_ssim);
  held_out_scores(std::vector<Eigen::Vector3f>(fused.colors.size(),
                                               mean_color.cast<float>()),
                  &constant_psnr,
                  &constant_ssim);
  std::cout << "held-out frames: fused " << fused_psnr << " dB, SSIM "
            << fused_ssim << "; constant " << constant_psnr << " dB, SSIM "
            << constant_ssim << "; unseen vertices " << fused.num_unseen << "/"
            << subject.canonical_mesh().num_vertices() << std::endl;
  EXPECT_GT(fused_psnr, constant_psnr + kMarginDb);
  EXPECT_GT(fused_ssim, constant_ssim + 0.2);
}

}  // namespace
}  // namespace pina
