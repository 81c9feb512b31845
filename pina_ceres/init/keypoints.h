// 2D keypoints for pose initialisation: reading OpenPose BODY_25 JSON files
// and the mapping from the body model to the 25 BODY_25 keypoints.
//
// BODY_25 order: 0 nose, 1 neck, 2 right shoulder, 3 right elbow, 4 right
// wrist, 5 left shoulder, 6 left elbow, 7 left wrist, 8 mid hip, 9 right hip,
// 10 right knee, 11 right ankle, 12 left hip, 13 left knee, 14 left ankle,
// 15 right eye, 16 left eye, 17 right ear, 18 left ear, 19 left big toe,
// 20 left small toe, 21 left heel, 22 right big toe, 23 right small toe,
// 24 right heel.
//
// Mapping to the body (Body25Mapping):
//   * joints, for every model: neck = SMPL joint 12, shoulders 17/16, elbows
//     19/18, wrists 21/20, hips 2/1, knees 5/4, ankles 8/7 (right/left), mid
//     hip = the mean of the two hip joints;
//   * face and feet from vertices. A model with SMPL's 6890 vertices uses the
//     vertex ids of the smplx package (nose 332, right/left eye 6260/2800,
//     right/left ear 4071/583, left big toe 3216, left small toe 3226, left
//     heel 3387, right big toe 6617, right small toe 6624, right heel 6787).
//     The default body (source "default") picks each landmark as the support
//     vertex of a body region in a direction (the vertex maximising dot(x, d)
//     on the rest mesh at betas = 0), regions by the joint with the largest
//     skinning weight: nose = head (15), d = (0, 0, 1); eyes = head
//     vertices at least 2.5 cm beside and 2 cm above the nose,
//     (+-0.3, 0.35, 1); ears = head, (+-1, 0.1, 0); big toes = foot or ankle
//     (10/7 left, 11/8 right), (-+0.3, -0.2, 1) (medial); small toes
//     (+-0.5, -0.2, 1) (lateral); heels (0, -0.4, -1); signs for left/right,
//     left = +x. Any other model: those 11 keypoints are not used.
#ifndef PINA_CERES_INIT_KEYPOINTS_H_
#define PINA_CERES_INIT_KEYPOINTS_H_

#include <Eigen/Core>
#include <array>
#include <string>
#include <utility>
#include <vector>

#include "pina_ceres/body/body_model.h"

namespace pina {

inline constexpr int kNumBody25Keypoints = 25;
extern const std::array<const char*, kNumBody25Keypoints> kBody25Names;

struct Keypoints2d {
  std::array<Eigen::Vector2d, kNumBody25Keypoints> pixel;
  std::array<double, kNumBody25Keypoints> confidence{};  // 0 = not detected.
};

// Reads an OpenPose JSON file ({"people": [{"pose_keypoints_2d": [x, y, c, ...
// 75 values]}, ...]}). Several people: the one with the largest summed
// confidence. No people: all confidences 0. Throws InputError naming the file
// for a missing or malformed file or a pose_keypoints_2d of the wrong length.
Keypoints2d ReadOpenPoseKeypoints(const std::string& path);

// OpenPose's file name for an image: <dir>/<image stem>_keypoints.json.
std::string OpenPoseKeypointsPath(const std::string& keypoints_dir,
                                  const std::string& image_path);

// Where keypoint k sits on the body: a vertex (vertex >= 0) or a weighted sum
// of posed joints (joints not empty); neither = not available for this model.
struct Body25Source {
  int vertex = -1;
  std::vector<std::pair<int, double>> joints;
  bool available() const { return vertex >= 0 || !joints.empty(); }
};
std::array<Body25Source, kNumBody25Keypoints> Body25Mapping(
    const BodyModel& model);

}  // namespace pina

#endif  // PINA_CERES_INIT_KEYPOINTS_H_
