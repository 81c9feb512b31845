// Normal estimation on one 640x576 depth frame (Azure Kinect NFOV size), on a synthetic
// scene rendered analytically: a sphere in front of a wall, every pixel valid, with 1 mm
// depth noise. "Person" keeps a 260-pixel-wide central band (~150k points), the size of a
// masked person close to the camera; "FullFrame" keeps all 368,640 points.
//
//   normals_bench --benchmark_counters_tabular=true
#include <cmath>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>
#include <Eigen/Core>

#include "pina_ceres/data/normals.h"
#include "pina_ceres/geometry/camera.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

CameraIntrinsics KinectLikeCamera() {
  CameraIntrinsics camera;
  camera.width = 640;
  camera.height = 576;
  camera.fx = camera.fy = 504.0;
  camera.cx = 319.5;
  camera.cy = 287.5;
  return camera;
}

// Camera-frame points of the scene; `band_half_width` < 0 keeps every pixel.
std::vector<Eigen::Vector3d> RenderScene(int band_half_width) {
  const CameraIntrinsics camera = KinectLikeCamera();
  const Eigen::Vector3d sphere_center(0.1, -0.1, 2.0);
  const double sphere_radius = 0.6;
  const double wall_depth = 3.0;
  std::mt19937 random(7);
  std::normal_distribution<double> noise(0.0, 0.001);
  std::vector<Eigen::Vector3d> points;
  points.reserve(static_cast<size_t>(camera.width) * camera.height);
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      if (band_half_width >= 0 && std::abs(u - camera.cx) > band_half_width) continue;
      const Eigen::Vector3d ray((u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, 1.0);
      // Depth z along a ray with z-component 1: solve |z ray - c|^2 = r^2.
      const double a = ray.squaredNorm();
      const double b = -2.0 * ray.dot(sphere_center);
      const double c = sphere_center.squaredNorm() - sphere_radius * sphere_radius;
      const double discriminant = b * b - 4.0 * a * c;
      double z = wall_depth;
      if (discriminant >= 0.0) z = (-b - std::sqrt(discriminant)) / (2.0 * a);
      points.push_back(camera.BackProject(u, v, z + noise(random)));
    }
  }
  return points;
}

void RunNormals(benchmark::State& state, const std::vector<Eigen::Vector3d>& points) {
  SetNumThreads(static_cast<int>(state.range(0)));
  NormalEstimationOptions options;
  options.num_neighbors = static_cast<int>(state.range(1));
  std::vector<Eigen::Vector3d> normals;
  std::vector<float> confidence;
  for (auto _ : state) {
    EstimateNormals(points, options, &normals, &confidence);
    benchmark::DoNotOptimize(normals.data());
  }
  state.counters["points"] = static_cast<double>(points.size());
  state.counters["ms_per_frame"] = benchmark::Counter(
      1e3 * static_cast<double>(state.iterations()),
      benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  SetNumThreads(0);
}

void BM_NormalsPerson(benchmark::State& state) {
  static const std::vector<Eigen::Vector3d> points = RenderScene(130);
  RunNormals(state, points);
}

void BM_NormalsFullFrame(benchmark::State& state) {
  static const std::vector<Eigen::Vector3d> points = RenderScene(-1);
  RunNormals(state, points);
}

// Arguments: threads, neighbours.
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
