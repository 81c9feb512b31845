#include "pina_ceres/synth/sensor_noise.h"

#include <glog/logging.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>

#include "pina_ceres/util/error.h"
#include "pina_ceres/util/random.h"

namespace pina {
namespace {

constexpr int kDx[4] = {1, -1, 0, 0};
constexpr int kDy[4] = {0, 0, 1, -1};

// A smooth random field on the image with values in [-1, 1]: a normalised sum
// of a few plane waves with periods of 40 to 160 pixels.
class BorderField {
 public:
  explicit BorderField(std::mt19937_64* random) {
    for (Wave& wave : waves_) {
      const double angle = 2 * M_PI * Uniform01(random);
      const double period = 40.0 + 120.0 * Uniform01(random);
      wave.kx = 2 * M_PI * std::cos(angle) / period;
      wave.ky = 2 * M_PI * std::sin(angle) / period;
      wave.phase = 2 * M_PI * Uniform01(random);
    }
  }
  double operator()(int x, int y) const {
    double sum = 0;
    for (const Wave& wave : waves_) {
      sum += std::sin(wave.kx * x + wave.ky * y + wave.phase);
    }
    return std::clamp(sum / std::sqrt(0.5 * waves_.size()) / 1.5, -1.0, 1.0);
  }

 private:
  struct Wave {
    double kx, ky, phase;
  };
  std::array<Wave, 4> waves_;
};

}  // namespace

const std::vector<std::string>& SensorNoiseNames() {
  static const std::vector<std::string> names = {"clean", "kinect"};
  return names;
}

SensorNoiseOptions SensorNoisePreset(const std::string& name) {
  SensorNoiseOptions options;
  options.preset = name;
  if (name == "clean") return options;
  if (name == "kinect") {
    // Azure Kinect NFOV-like: about 1.5 mm at 1 m, growing with z^2; ToF
    // returns fade beyond 70 degrees of incidence.
    options.sigma_at_1m = 0.0015;
    options.grazing_start_degrees = 70.0;
    options.grazing_full_degrees = 85.0;
    options.edge_dropout_probability = 0.3;
    options.flying_pixel_probability = 0.2;
    options.mask_border_pixels = 2;
    return options;
  }
  std::string names;
  for (const std::string& known : SensorNoiseNames()) names += " " + known;
  throw InputError(
      StrCat("unknown noise model '", name, "'; expected one of:", names));
}

double IncidenceAngleDegrees(const CameraIntrinsics& camera,
                             const Eigen::Isometry3d& cam_from_world,
                             int x,
                             int y,
                             const Eigen::Vector3d& world_normal) {
  const Eigen::Vector3d ray = camera.BackProject(x, y, 1.0).normalized();
  const Eigen::Vector3d normal =
      (cam_from_world.linear() * world_normal).normalized();
  const double cosine = std::min(1.0, std::abs(ray.dot(normal)));
  return std::acos(cosine) * 180.0 / M_PI;
}

SensorFrame ApplySensorNoise(const DepthRender& render,
                             const TriangleMesh& mesh,
                             const CameraIntrinsics& camera,
                             const Eigen::Isometry3d& cam_from_world,
                             const SensorNoiseOptions& options,
                             uint64_t seed) {
  CHECK_GT(options.depth_scale, 0);
  const int width = render.width, height = render.height;
  // util/random.h: the same noise from the same seed with every library.
  std::mt19937_64 random(seed);
  const auto unit = [&random] { return Uniform01(&random); };
  const auto index = [width](int x, int y) {
    return static_cast<size_t>(y) * width + x;
  };
  const auto inside = [&](int x, int y) {
    return x >= 0 && y >= 0 && x < width && y < height;
  };

  // The person's bounding box: nothing happens further than a few pixels
  // from it.
  int x_min = width, x_max = -1, y_min = height, y_max = -1;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      if (render.depth[index(x, y)] <= 0) continue;
      x_min = std::min(x_min, x);
      x_max = std::max(x_max, x);
      y_min = std::min(y_min, y);
      y_max = std::max(y_max, y);
    }
  }

  // 1-2: dropouts and flying pixels on a float copy of the depth.
  std::vector<double> depth(render.depth.begin(), render.depth.end());
  const bool grazing = options.grazing_start_degrees < 90.0;
  const bool edges = options.edge_dropout_probability > 0 ||
                     options.flying_pixel_probability > 0;
  for (int y = std::max(0, y_min - 1); y <= std::min(height - 1, y_max + 1);
       ++y) {
    for (int x = std::max(0, x_min - 1); x <= std::min(width - 1, x_max + 1);
         ++x) {
      const size_t i = index(x, y);
      const double z = render.depth[i];
      if (z <= 0) {
        // A background pixel next to the person: mixed return.
        if (options.flying_pixel_probability <= 0) continue;
        double neighbour = 0;
        for (int k = 0; k < 4; ++k) {
          const int nx = x + kDx[k], ny = y + kDy[k];
          if (inside(nx, ny) && render.depth[index(nx, ny)] > 0) {
            neighbour = render.depth[index(nx, ny)];
          }
        }
        if (neighbour > 0 && unit() < 0.5 * options.flying_pixel_probability) {
          const double u = 0.2 + 0.6 * unit();
          depth[i] = neighbour + u * (options.background_depth - neighbour);
        }
        continue;
      }
      if (grazing) {
        const double angle = IncidenceAngleDegrees(
            camera, cam_from_world, x, y, mesh.FaceNormal(render.face[i]));
        const double ramp =
            options.grazing_full_degrees > options.grazing_start_degrees
                ? (angle - options.grazing_start_degrees) /
                      (options.grazing_full_degrees -
                       options.grazing_start_degrees)
                : (angle > options.grazing_start_degrees ? 1.0 : 0.0);
        if (ramp > 0 && unit() < ramp) {
          depth[i] = 0;
          continue;
        }
      }
      if (!edges) continue;
      double far = 0;  // Depth beyond the edge; 0 when this is no edge pixel.
      for (int k = 0; k < 4; ++k) {
        const int nx = x + kDx[k], ny = y + kDy[k];
        if (!inside(nx, ny)) continue;
        const double neighbour = render.depth[index(nx, ny)];
        if (neighbour <= 0) {
          far = std::max(far, options.background_depth);
        } else if (neighbour - z > options.depth_jump) {
          far = std::max(far, static_cast<double>(neighbour));
        } else if (z - neighbour > options.depth_jump) {
          far = std::max(far, z);  // The near side of a jump: an edge too.
        }
      }
      if (far <= 0) continue;
      if (unit() < options.flying_pixel_probability) {
        depth[i] = z + (0.2 + 0.6 * unit()) * (far - z);
      } else if (unit() < options.edge_dropout_probability) {
        depth[i] = 0;
      }
    }
  }

  // 3-4: noise and quantisation.
  SensorFrame frame;
  frame.depth = Image<uint16_t>(width, height);
  for (size_t i = 0; i < depth.size(); ++i) {
    double z = depth[i];
    if (z <= 0) continue;
    if (options.sigma_at_1m > 0) {
      z += options.sigma_at_1m * z * z * StandardNormal(&random);
    }
    const double units = std::round(z / options.depth_scale);
    frame.depth.pixels[i] =
        units > 0 && units < 65535 ? static_cast<uint16_t>(units) : 0;
  }

  // 5: the mask with a wandering border.
  frame.mask = DepthMask(render);
  const int radius = options.mask_border_pixels;
  if (radius > 0) {
    const BorderField field(&random);
    const Image<uint8_t> truth = frame.mask;
    // Only pixels within `radius` of the person's bounding box can change.
    for (int y = std::max(0, y_min - radius);
         y <= std::min(height - 1, y_max + radius);
         ++y) {
      for (int x = std::max(0, x_min - radius);
           x <= std::min(width - 1, x_max + radius);
           ++x) {
        const int amount = static_cast<int>(std::lround(radius * field(x, y)));
        if (amount == 0) continue;
        const bool person = truth.at(x, y) != 0;
        // Dilation turns background within `amount` of the person into
        // person; erosion the other way round.
        if (person == (amount > 0)) continue;
        const int r = std::abs(amount);
        bool near_other = false;
        for (int dy = -r; dy <= r && !near_other; ++dy) {
          for (int dx = -r; dx <= r && !near_other; ++dx) {
            if (inside(x + dx, y + dy) &&
                (truth.at(x + dx, y + dy) != 0) != person) {
              near_other = true;
            }
          }
        }
        if (near_other) frame.mask.at(x, y) = person ? 0 : 255;
      }
    }
  }
  return frame;
}

}  // namespace pina
