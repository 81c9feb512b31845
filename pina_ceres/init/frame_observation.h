// One frame's observation for pose initialisation (init/body_fitter.h): the
// observed points in the world frame, the mask's distance transform and the
// optional 2D keypoints, made from a back-projected depth image.
#ifndef PINA_CERES_INIT_FRAME_OBSERVATION_H_
#define PINA_CERES_INIT_FRAME_OBSERVATION_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "pina_ceres/geometry/camera.h"
#include "pina_ceres/init/body_fit_residuals.h"
#include "pina_ceres/init/keypoints.h"
#include "pina_ceres/io/image_io.h"

namespace pina {

// One frame's observation, in the world frame.
struct FrameObservation {
  std::string name;  // For messages (the depth file).
  // Empty: the frame has nothing to fit (no depth points, an empty mask); the
  // fitter skips it and marks it invalid, `skip_reason` says why.
  std::vector<Eigen::Vector3d> points;
  std::string skip_reason;
  std::shared_ptr<const MaskDistanceMap> mask_distance;
  // Per image row, the number of person pixels (empty without a mask
  // distance): what FrameAssessment::row_coverage measures the body against.
  std::vector<int> mask_row_pixels;
  // Per point (empty: unknown): whether its pixel lies on a long part of the
  // person's silhouette narrower than kThinPartWidth (an arm, a shin below a
  // hem). Clothing is broad (a skirt, a coat's tails) and a limb is thin and
  // long, so such a point far outside the body is a limb the body has
  // missed, not a garment: the fitter's clothing margin keeps it.
  std::vector<bool> on_thin_part;
  bool has_keypoints = false;
  Keypoints2d keypoints;
  // True: `points` sample a whole surface (a scan or mesh, pina_init
  // --mesh_dir), not one camera's view: every body vertex is matched to the
  // observation (two-way distance), there is no silhouette and no visibility
  // test, and the camera only supplies the world's up direction.
  bool whole_surface = false;

  bool usable() const { return !points.empty(); }
};

// Silhouette width (metres at the points' median depth) below which a part of
// the mask counts as thin (FrameObservation::on_thin_part): a morphological
// opening of the mask with a disc of this diameter removes arms (8-10 cm),
// shins (10 cm) and the neck and keeps the torso (over 20 cm from the side)
// and broad garments; of what it removes, the parts at least 1.5 widths long
// are thin parts (a limb), shorter ones are not (the neck, a hand, a
// garment's rounded-off corners).
constexpr double kThinPartWidth = 0.12;

// Back-projected depth (camera frame) to an observation: up to `max_points`
// points drawn without replacement (deterministic for `seed`) moved to the
// world frame, and the distance transform of `mask` (or, when null, of the
// pixels with a valid depth), and which points lie on thin parts of that
// mask (`thin_part_width` metres, 0: none are). Needs points: a frame without
// any is an InputError naming `name` (loaders that tolerate such frames, e.g.
// LoadFrameObservations, make an UnusableFrameObservation instead).
FrameObservation MakeFrameObservation(
    const std::string& name,
    const std::vector<Eigen::Vector3d>& points_in_camera,
    const std::vector<Eigen::Vector2i>& pixels,
    const Image<uint8_t>* mask,
    const CameraIntrinsics& camera,
    const Eigen::Isometry3d& cam_from_world,
    int max_points,
    uint64_t seed,
    double thin_part_width = kThinPartWidth);

// A frame with nothing to fit: `name`, no points, no mask distance, `reason`
// (one line naming the file and why) as the skip reason.
FrameObservation UnusableFrameObservation(const std::string& name,
                                          const std::string& reason);

}  // namespace pina

#endif  // PINA_CERES_INIT_FRAME_OBSERVATION_H_
