// Pinhole camera intrinsics shared by back-projection, rendering and keypoint projection.
#ifndef PINA_CERES_GEOMETRY_CAMERA_H_
#define PINA_CERES_GEOMETRY_CAMERA_H_

#include <Eigen/Core>

namespace pina {

// Camera frame: x right, y down, z forward (OpenCV convention); depth is z.
struct CameraIntrinsics {
  int width = 0;
  int height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;

  // Pixel (u, v) at depth z (metres) to a point in the camera frame. Pixel centres are
  // at integer coordinates.
  Eigen::Vector3d BackProject(double u, double v, double z) const {
    return Eigen::Vector3d((u - cx) * z / fx, (v - cy) * z / fy, z);
  }
  Eigen::Vector2d Project(const Eigen::Vector3d& point_in_camera) const {
    return Eigen::Vector2d(fx * point_in_camera.x() / point_in_camera.z() + cx,
                           fy * point_in_camera.y() / point_in_camera.z() + cy);
  }
};

}  // namespace pina

#endif  // PINA_CERES_GEOMETRY_CAMERA_H_
