// Normal estimation (EstimateNormals, FLANN k-NN with k = 16) on one 640x576
// depth frame of an Azure-Kinect-NFOV-like camera (fx = fy = 504), rendered
// with RenderDepth:
//   Person:    the default body (T pose, 1.74 m tall, 1.81 m arm span) at 2.5 m
//   from the
//              camera, masked to the body's pixels (the realistic case: the
//              silhouette covers ~30k pixels; the exact count is reported as
//              `points`).
//   FullFrame: the same body in front of a wall at 3.5 m, every one of the
//   368,640 pixels
//              valid (the worst case: an unmasked frame).
// Depth gets N(0, 1 mm) noise along the ray before back-projection.
//
//   cmake --build <build> --target normals_bench -j1
//   <build>/bench/normals_bench --benchmark_counters_tabular=true
// ms_per_frame is the wall-clock time of one EstimateNormals call (target: <=
// 50 ms on 2 threads).
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <chrono>
#include <random>
#include <vector>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/data/normals.h"
#include "pina_ceres/geometry/camera.h"
#include "pina_ceres/geometry/depth_renderer.h"
#include "pina_ceres/geometry/triangle_mesh.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

constexpr double kBodyDistance =
    2.5;  // Metres from the camera to the body's centre.
constexpr double kWallDistance = 3.5;

CameraIntrinsics KinectLikeCamera() {
  CameraIntrinsics camera;
  camera.width = 640;
  camera.height = 576;
  camera.fx = camera.fy = 504.0;
  camera.cx = 319.5;
  camera.cy = 287.5;
  return camera;
}

// The default body in camera coordinates, facing the camera (body y up and z
// forward map to camera -y and -z), its bounding box centred on the optical
// axis at kBodyDistance.
TriangleMesh BodyInCameraFrame() {
  const BodyModel model = MakeDefaultBody();
  TriangleMesh mesh;
  for (int v = 0; v < model.v_template.rows(); ++v) {
    const Eigen::Vector3d p = model.v_template.row(v).transpose();
    mesh.vertices.emplace_back(p.x(), -p.y(), -p.z());
  }
  for (int f = 0; f < model.faces.rows(); ++f) {
    // The reflection (x, y, z) -> (x, -y, -z) is a rotation: orientation is
    // kept.
    mesh.faces.push_back(model.faces.row(f).transpose());
  }
  Eigen::Vector3d lo, hi;
  mesh.BoundingBox(&lo, &hi);
  const Eigen::Vector3d shift =
      Eigen::Vector3d(0, 0, kBodyDistance) - 0.5 * (lo + hi);
  for (Eigen::Vector3d& p : mesh.vertices) p += shift;
  return mesh;
}

// Camera-frame points of the rendered frame; `with_wall` adds a wall behind the
// body that fills every other pixel.
std::vector<Eigen::Vector3d> RenderFrame(bool with_wall) {
  const CameraIntrinsics camera = KinectLikeCamera();
  TriangleMesh scene = BodyInCameraFrame();
  if (with_wall) {
    const TriangleMesh wall =
        MakeBoxMesh(Eigen::Vector3d(-4, -4, kWallDistance),
                    Eigen::Vector3d(4, 4, kWallDistance + 0.1));
    const int offset = scene.num_vertices();
    scene.vertices.insert(
        scene.vertices.end(), wall.vertices.begin(), wall.vertices.end());
    for (const Eigen::Vector3i& f : wall.faces) {
      scene.faces.push_back(f + Eigen::Vector3i::Constant(offset));
    }
  }
  const DepthRender render =
      RenderDepth(scene, camera, Eigen::Isometry3d::Identity());
  std::mt19937 random(7);
  std::normal_distribution<double> noise(0.0, 0.001);
  std::vector<Eigen::Vector3d> points;
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const double z = render.depth_at(u, v);
      if (z <= 0) continue;
      points.push_back(camera.BackProject(u, v, z + noise(random)));
    }
  }
  return points;
}

// Arguments: threads, neighbours.
void RunNormals(benchmark::State& state,
                const std::vector<Eigen::Vector3d>& points) {
  SetNumThreads(static_cast<int>(state.range(0)));
  NormalEstimationOptions options;
  options.num_neighbors = static_cast<int>(state.range(1));
  std::vector<Eigen::Vector3d> normals;
  std::vector<float> confidence;
  double seconds = 0;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    EstimateNormals(points, options, &normals, &confidence);
    benchmark::DoNotOptimize(normals.data());
    seconds +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
            .count();
  }
  SetNumThreads(0);
  state.counters["points"] = static_cast<double>(points.size());
  state.counters["ms_per_frame"] =
      1e3 * seconds / static_cast<double>(state.iterations());
}

void BM_NormalsPerson(benchmark::State& state) {
  static const auto* const points =
      new std::vector<Eigen::Vector3d>(RenderFrame(false));
  RunNormals(state, *points);
}

void BM_NormalsFullFrame(benchmark::State& state) {
  static const auto* const points =
      new std::vector<Eigen::Vector3d>(RenderFrame(true));
  RunNormals(state, *points);
}

BENCHMARK(BM_NormalsPerson)
    ->Args({2, 16})
    ->Args({1, 16})
    ->Args({2, 20})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_NormalsFullFrame)
    ->Args({2, 16})
    ->Args({1, 16})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace pina

BENCHMARK_MAIN();
