// Canonical mesh extraction of a learned avatar: MISE (geometry/mise.h,
// CanonicalAvatarMesh) against dense sampling of the same final lattice, both
// with EvaluateAvatarSdf and the largest component kept. Reports SDF
// evaluations, wall time and whether the meshes agree (same faces, largest
// vertex difference). Not a Google Benchmark: one dense run at 256 takes tens
// of seconds.
//
//   mesh_bench --avatar=/tmp/mesh_pre/pretrained.avatar --resolutions=128,256
//
// Results: BENCHMARKS.md.
#include <gflags/gflags.h>
#include <glog/logging.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <sstream>
#include <string>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/fit/avatar.h"
#include "pina_ceres/fit/avatar_mesh.h"
#include "pina_ceres/fit/pretrain.h"
#include "pina_ceres/geometry/iso_surface.h"
#include "pina_ceres/geometry/mise.h"
#include "pina_ceres/util/parallel.h"

DEFINE_string(avatar, "", "The .avatar file (e.g. from pina_pretrain).");
DEFINE_string(resolutions,
              "128,256",
              "Final cells along the longest side (base * 2^k).");
DEFINE_int32(base_resolution, 32, "MISE cells at the coarsest level.");
DEFINE_double(band_factor, 1.0, "MiseOptions::band_factor.");

namespace pina {
namespace {

double Seconds(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
      .count();
}

TriangleMesh DenseMesh(const Avatar& avatar,
                       const IsoSurfaceGrid& grid,
                       int64_t* num_evaluations) {
  *num_evaluations = grid.num_samples();
  return ExtractCanonicalMesh(avatar, grid);
}

int Run() {
  CHECK(!FLAGS_avatar.empty()) << "--avatar is required";
  const Avatar avatar = ReadAvatar(FLAGS_avatar);
  const BodyModel body = LoadBodyModelOrDefault(avatar.body_model);
  const Eigen::AlignedBox3d box = CanonicalAvatarBox(avatar, body);
  printf("avatar %s, box %.2f x %.2f x %.2f m, %d threads\n",
         FLAGS_avatar.c_str(),
         box.sizes().x(),
         box.sizes().y(),
         box.sizes().z(),
         NumThreads());
  printf("%10s %6s %12s %9s %9s %9s %11s %13s\n",
         "resolution",
         "method",
         "evaluations",
         "seconds",
         "vertices",
         "faces",
         "same faces",
         "max |dv| (m)");
  std::stringstream list(FLAGS_resolutions);
  std::string item;
  while (std::getline(list, item, ',')) {
    const int resolution = std::stoi(item);
    MiseOptions options;
    options.base_resolution = FLAGS_base_resolution;
    options.band_factor = FLAGS_band_factor;
    options.num_upsampling_steps = 0;
    while (FLAGS_base_resolution * (1 << options.num_upsampling_steps) <
           resolution) {
      ++options.num_upsampling_steps;
    }
    CHECK_EQ(FLAGS_base_resolution * (1 << options.num_upsampling_steps),
             resolution)
        << "resolutions must be base_resolution * 2^k";

    auto start = std::chrono::steady_clock::now();
    int64_t mise_evaluations = 0;
    const TriangleMesh mise = CanonicalAvatarMesh(
        avatar, avatar.canonical_pose, box, options, &mise_evaluations);
    const double mise_seconds = Seconds(start);

    start = std::chrono::steady_clock::now();
    int64_t dense_evaluations = 0;
    const TriangleMesh dense =
        DenseMesh(avatar, MiseGrid(box, options), &dense_evaluations);
    const double dense_seconds = Seconds(start);

    const bool same_faces = mise.faces == dense.faces;
    double max_difference = -1.0;  // -1: vertex counts differ.
    if (mise.num_vertices() == dense.num_vertices()) {
      max_difference = 0.0;
      for (int v = 0; v < mise.num_vertices(); ++v) {
        max_difference = std::max(
            max_difference, (mise.vertices[v] - dense.vertices[v]).norm());
      }
    }
    printf("%10d %6s %12lld %9.2f %9d %9d %11s %13s\n",
           resolution,
           "dense",
           static_cast<long long>(dense_evaluations),
           dense_seconds,
           dense.num_vertices(),
           dense.num_faces(),
           "",
           "");
    printf("%10d %6s %12lld %9.2f %9d %9d %11s %13.3g\n",
           resolution,
           "MISE",
           static_cast<long long>(mise_evaluations),
           mise_seconds,
           mise.num_vertices(),
           mise.num_faces(),
           same_faces ? "yes" : "no",
           max_difference);
    fflush(stdout);
  }
  return 0;
}

}  // namespace
}  // namespace pina

int main(int argc, char** argv) {
  gflags::ParseCommandLineFlags(&argc, &argv, true);
  google::InitGoogleLogging(argv[0]);
  return pina::Run();
}
