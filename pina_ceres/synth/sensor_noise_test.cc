#include "pina_ceres/synth/sensor_noise.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "pina_ceres/util/error.h"

namespace pina {
namespace {

const CameraIntrinsics kCamera{200, 160, 200.0, 200.0, 99.5, 79.5};

// A plane through (0, 0, distance) (camera frame = world frame) whose normal
// is -z tilted by `tilt_degrees` about y, as a quad covering the whole image
// (its corners are the image corners' rays hitting the plane, so all of them
// lie in front of the camera).
TriangleMesh Wall(double distance, double tilt_degrees) {
  const double tilt = tilt_degrees * M_PI / 180.0;
  const Eigen::Vector3d normal(std::sin(tilt), 0, -std::cos(tilt));
  const Eigen::Vector3d origin(0, 0, distance);
  TriangleMesh mesh;
  for (const Eigen::Vector2d& corner :
       {Eigen::Vector2d(-2, -2),
        Eigen::Vector2d(kCamera.width + 1, -2),
        Eigen::Vector2d(kCamera.width + 1, kCamera.height + 1),
        Eigen::Vector2d(-2, kCamera.height + 1)}) {
    const Eigen::Vector3d ray = kCamera.BackProject(corner.x(), corner.y(), 1);
    mesh.vertices.push_back(ray * normal.dot(origin) / normal.dot(ray));
  }
  // Counter-clockwise seen from the camera (the normal faces it).
  mesh.faces = {Eigen::Vector3i(0, 2, 1), Eigen::Vector3i(0, 3, 2)};
  return mesh;
}

double MeasuredSigma(double distance, const SensorNoiseOptions& options) {
  const TriangleMesh wall = Wall(distance, 0.0);
  const Eigen::Isometry3d identity = Eigen::Isometry3d::Identity();
  const DepthRender render = RenderDepth(wall, kCamera, identity);
  double sum_sq = 0;
  int count = 0;
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    const SensorFrame frame =
        ApplySensorNoise(render, wall, kCamera, identity, options, seed);
    for (size_t i = 0; i < frame.depth.pixels.size(); ++i) {
      EXPECT_GT(frame.depth.pixels[i], 0);  // Nothing grazing, no edges.
      const double error =
          frame.depth.pixels[i] * options.depth_scale - distance;
      sum_sq += error * error;
      ++count;
    }
  }
  return std::sqrt(sum_sq / count);
}

TEST(SensorNoise, DepthSigmaGrowsWithTheSquareOfTheDistance) {
  const SensorNoiseOptions kinect = SensorNoisePreset("kinect");
  ASSERT_GT(kinect.sigma_at_1m, 0);
  for (const double distance : {1.0, 3.0}) {
    const double expected = kinect.sigma_at_1m * distance * distance;
    EXPECT_NEAR(MeasuredSigma(distance, kinect), expected, 0.1 * expected)
        << distance << " m";
  }
  SensorNoiseOptions custom = kinect;
  custom.sigma_at_1m = 0.004;
  EXPECT_NEAR(MeasuredSigma(2.0, custom), 0.016, 0.0016);
}

TEST(SensorNoise, CleanOnlyQuantises) {
  const TriangleMesh wall = Wall(1.7, 35.0);
  const Eigen::Isometry3d identity = Eigen::Isometry3d::Identity();
  const DepthRender render = RenderDepth(wall, kCamera, identity);
  const SensorFrame frame = ApplySensorNoise(
      render, wall, kCamera, identity, SensorNoisePreset("clean"), 5);
  EXPECT_EQ(frame.depth.pixels, DepthToImage(render, 0.001).pixels);
  EXPECT_EQ(frame.mask.pixels, DepthMask(render).pixels);
}

TEST(SensorNoise, GrazingDropoutOnlyAboveTheThreshold) {
  // Tilted by 60 degrees: the incidence angle spans about 35 to 85 degrees
  // across the image.
  const TriangleMesh wall = Wall(2.0, 60.0);
  const Eigen::Isometry3d identity = Eigen::Isometry3d::Identity();
  const DepthRender render = RenderDepth(wall, kCamera, identity);
  SensorNoiseOptions options;  // Only the grazing dropout.
  options.grazing_start_degrees = 65.0;
  options.grazing_full_degrees = 75.0;
  const SensorFrame frame =
      ApplySensorNoise(render, wall, kCamera, identity, options, 3);
  int below = 0, ramp = 0, ramp_missing = 0, above = 0;
  for (int y = 0; y < kCamera.height; ++y) {
    for (int x = 0; x < kCamera.width; ++x) {
      ASSERT_GT(render.depth_at(x, y), 0);
      const double angle = IncidenceAngleDegrees(
          kCamera, identity, x, y, wall.FaceNormal(render.face_at(x, y)));
      const bool missing = frame.depth.at(x, y) == 0;
      if (angle < 65.0) {
        EXPECT_FALSE(missing) << x << " " << y << " at " << angle;
        ++below;
      } else if (angle > 75.0) {
        EXPECT_TRUE(missing) << x << " " << y << " at " << angle;
        ++above;
      } else {
        ++ramp;
        ramp_missing += missing;
      }
    }
  }
  ASSERT_GT(below, 1000);
  ASSERT_GT(above, 100);
  ASSERT_GT(ramp, 1000);
  // The probability ramps linearly: about half of the ramp is missing.
  EXPECT_NEAR(static_cast<double>(ramp_missing) / ramp, 0.5, 0.1);
}

TEST(SensorNoise, EdgeArtefactsStayAtTheSilhouette) {
  // A box 1.5 m away in front of nothing.
  const TriangleMesh box = MakeBoxMesh(Eigen::Vector3d(-0.3, -0.25, 1.5),
                                       Eigen::Vector3d(0.3, 0.25, 1.8));
  const Eigen::Isometry3d identity = Eigen::Isometry3d::Identity();
  const DepthRender render = RenderDepth(box, kCamera, identity);
  SensorNoiseOptions options = SensorNoisePreset("kinect");
  options.sigma_at_1m = 0;  // Exact depths, so flying pixels stand out.
  const SensorFrame frame =
      ApplySensorNoise(render, box, kCamera, identity, options, 11);
  const Image<uint8_t> truth = DepthMask(render);
  // Distance (Chebyshev, pixels) to the silhouette border, up to 4.
  const auto border_distance = [&](int x, int y) {
    for (int r = 1; r <= 4; ++r) {
      for (int dy = -r; dy <= r; ++dy) {
        for (int dx = -r; dx <= r; ++dx) {
          const int nx = x + dx, ny = y + dy;
          if (nx < 0 || ny < 0 || nx >= kCamera.width || ny >= kCamera.height)
            continue;
          if (truth.at(nx, ny) != truth.at(x, y)) return r;
        }
      }
    }
    return 5;
  };
  int flying = 0, missing = 0, mask_changes = 0;
  for (int y = 0; y < kCamera.height; ++y) {
    for (int x = 0; x < kCamera.width; ++x) {
      const double z = frame.depth.at(x, y) * 0.001;
      const double rendered = render.depth_at(x, y);
      const int distance = border_distance(x, y);
      if (frame.mask.at(x, y) != truth.at(x, y)) {
        ++mask_changes;
        EXPECT_LE(distance, 2);
      }
      if (rendered > 0 && z == 0) {
        ++missing;
        EXPECT_EQ(distance, 1);
      }
      if (z > 0 && std::abs(z - rendered) > 0.001) {
        ++flying;
        EXPECT_EQ(distance, 1);
        EXPECT_GT(z, 1.5);
        EXPECT_LT(z, options.background_depth);
      }
    }
  }
  EXPECT_GT(flying, 20);
  EXPECT_GT(missing, 20);
  EXPECT_GT(mask_changes, 20);
}

TEST(SensorNoise, PresetsRecordTheirNames) {
  for (const std::string& name : SensorNoiseNames()) {
    EXPECT_EQ(SensorNoisePreset(name).preset, name);
  }
  // The defaults are the clean sensor's and say so.
  EXPECT_EQ(SensorNoiseOptions().preset, "clean");
}

TEST(SensorNoise, UnknownPresetIsAnInputError) {
  EXPECT_THROW(SensorNoisePreset("lidar"), InputError);
}

}  // namespace
}  // namespace pina
