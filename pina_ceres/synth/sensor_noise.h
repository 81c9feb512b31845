// A time-of-flight depth sensor's artefacts applied to a rendered depth image
// (synthetic sequences): what a clean render turns into on an Azure-Kinect-like
// camera.
//
// Model (in the order applied; every random choice is per pixel and
// independent unless said otherwise, deterministic for a seed):
//   1. Grazing-angle dropout: a pixel whose view ray makes an angle theta with
//      the surface normal is missing with probability
//      clamp((theta - grazing_start) / (grazing_full - grazing_start), 0, 1):
//      0 below grazing_start, rising linearly to 1 at grazing_full.
//   2. Edges: a person pixel is an edge pixel when a 4-neighbour is background
//      or differs in depth by more than depth_jump. An edge pixel becomes a
//      flying pixel with probability flying_pixel_probability (its depth moves
//      to z + u (z_far - z), u ~ U(0.2, 0.8), z_far the background_depth or
//      the farther neighbour's depth), otherwise it is missing with
//      probability edge_dropout_probability. A background pixel next to the
//      person becomes a flying pixel with probability flying_pixel_probability
//      / 2 (between the neighbour's depth and background_depth).
//   3. Depth noise: every remaining depth gets Gaussian noise with
//      sigma(z) = sigma_at_1m * z^2 (metres), then
//   4. quantisation: round(z / depth_scale) units (1 mm by default); depths
//      outside the 16-bit range become 0 (missing).
//   5. Mask: the person mask is the rendered silhouette, with its border
//      eroded or dilated by up to mask_border_pixels pixels, the amount
//      varying smoothly along the border (a random low-frequency field per
//      frame), like the errors of a segmentation network.
// Presets: "clean" (only quantisation) and "kinect" (all of the above).
#ifndef PINA_CERES_SYNTH_SENSOR_NOISE_H_
#define PINA_CERES_SYNTH_SENSOR_NOISE_H_

#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "pina_ceres/geometry/camera.h"
#include "pina_ceres/geometry/depth_renderer.h"
#include "pina_ceres/geometry/triangle_mesh.h"
#include "pina_ceres/io/image_io.h"

namespace pina {

// Defaults: "clean".
struct SensorNoiseOptions {
  // The preset these options started from (set by SensorNoisePreset; written
  // to seq.flags' comment).
  std::string preset = "clean";
  double sigma_at_1m = 0.0;    // Metres; sigma(z) = sigma_at_1m * z^2.
  double depth_scale = 0.001;  // Metres per depth unit (quantisation step).
  double grazing_start_degrees = 90.0;  // 90: no grazing-angle dropout.
  double grazing_full_degrees = 90.0;
  double edge_dropout_probability = 0.0;
  double flying_pixel_probability = 0.0;
  double depth_jump = 0.05;       // Metres: neighbour difference of an edge.
  double background_depth = 4.5;  // Camera z of the (unrendered) wall behind.
  int mask_border_pixels = 0;     // Maximum erosion / dilation.
};

// "clean" or "kinect"; throws InputError for another name.
SensorNoiseOptions SensorNoisePreset(const std::string& name);
const std::vector<std::string>& SensorNoiseNames();

struct SensorFrame {
  Image<uint16_t> depth;  // depth_scale metres per unit; 0 = missing.
  Image<uint8_t> mask;    // 255 = person.
};

// Applies the model to `render` of `mesh` (the normals come from its faces)
// seen by `camera` at `cam_from_world`. Deterministic for a seed.
SensorFrame ApplySensorNoise(const DepthRender& render,
                             const TriangleMesh& mesh,
                             const CameraIntrinsics& camera,
                             const Eigen::Isometry3d& cam_from_world,
                             const SensorNoiseOptions& options,
                             uint64_t seed);

// Angle (degrees) between the view ray of pixel (x, y) and the normal of
// `world_normal` seen by the camera (0 = facing the camera).
double IncidenceAngleDegrees(const CameraIntrinsics& camera,
                             const Eigen::Isometry3d& cam_from_world,
                             int x,
                             int y,
                             const Eigen::Vector3d& world_normal);

}  // namespace pina

#endif  // PINA_CERES_SYNTH_SENSOR_NOISE_H_
