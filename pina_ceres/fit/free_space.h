// Free space seen by a depth camera, for stage 2's free-space term: a point
// the camera looked through (in front of the first observed surface along its
// ray, or on a ray that met no observed point) lies outside the person, so
// the avatar's SDF there must be positive.
//
// Why stage 2 needs it: the off-surface term keeps its samples 8 cm from the
// proxy body (clothing the proxy lacks must not be carved), so surface that
// the on-surface term grows at a wrong canonical correspondence near the body
// is never removed. A skirt point a hand touches finds its root at the
// canonical hand (the minimum-SDF choice while the skirt is not learned yet,
// BENCHMARKS.md "Stage 2: skinning prior"); the surface grown there follows
// the hand, and in every frame where the hand is away from the skirt the
// camera sees through it.
//
// The map is built from the frame's observed points alone (no depth image):
// each is projected into cells of about `cell_size` metres at its depth, a cell
// keeps its nearest observed depth, and a query takes the nearest depth over
// the 3 x 3 cells around its own (so that a gap between sparse points, or
// the silhouette's edge, is not taken for free space).
#ifndef PINA_CERES_FIT_FREE_SPACE_H_
#define PINA_CERES_FIT_FREE_SPACE_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <functional>
#include <random>
#include <vector>

#include "pina_ceres/geometry/camera.h"

namespace pina {

// The pinhole camera a frame's points were observed with.
struct FitCamera {
  CameraIntrinsics intrinsics;
  Eigen::Isometry3d cam_from_world = Eigen::Isometry3d::Identity();
};

class FreeSpaceMap {
 public:
  // `world_points`: the frame's observed points (3 x N, world frame), seen by
  // `camera`; cells of about `cell_size` metres at the points' median depth.
  FreeSpaceMap(const Eigen::Matrix3Xd& world_points,
               const FitCamera& camera,
               double cell_size);

  // Whether `world_point` projects into the image in front of the camera and
  // at least `depth_margin` in front of every observed point of its cell
  // neighbourhood (or into a neighbourhood without any).
  bool IsFree(const Eigen::Vector3d& world_point, double depth_margin) const;

  int cell_pixels() const { return cell_pixels_; }

 private:
  FitCamera camera_;
  int cell_pixels_ = 1;
  int columns_ = 0;
  int rows_ = 0;
  // Nearest observed depth over each cell's 3 x 3 neighbourhood (+infinity
  // where none), row-major.
  std::vector<float> nearest_depth_;
};

// Up to `count` free points (FreeSpaceMap::IsFree with `depth_margin`) near
// the person: candidates are `anchors` (3 x M: e.g. observed points and posed
// proxy vertices) displaced by N(0, sigma^2 I), drawn in batches; a candidate
// for which `keep` returns false is skipped (e.g. too near an observation).
Eigen::Matrix3Xd SampleFreeSpace(
    const FreeSpaceMap& map,
    const Eigen::Matrix3Xd& anchors,
    int count,
    double sigma,
    double depth_margin,
    const std::function<bool(const Eigen::Vector3d&)>& keep,
    std::mt19937_64* random);

}  // namespace pina

#endif  // PINA_CERES_FIT_FREE_SPACE_H_
