// 2D keypoints for pose initialisation: reading OpenPose JSON files (BODY_25,
// or COCO-18 mapped to BODY_25) and the mapping from the body model to the 25
// BODY_25 keypoints.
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
#include "pina_ceres/io/image_io.h"

namespace pina {

inline constexpr int kNumBody25Keypoints = 25;
extern const std::array<const char*, kNumBody25Keypoints> kBody25Names;

struct Keypoints2d {
  std::array<Eigen::Vector2d, kNumBody25Keypoints> pixel;
  std::array<double, kNumBody25Keypoints> confidence{};  // 0 = not detected.
};

// A keypoint counts as detected for choosing among several people from this
// confidence on (BodyFitOptions::min_keypoint_confidence's default).
inline constexpr double kConfidentKeypoint = 0.1;

// Reads an OpenPose JSON file: {"people": [{"pose_keypoints_2d": [...]}, ...]}
// where pose_keypoints_2d is one of
//   * BODY_25: 75 numbers x, y, c, ... (OpenPose's own layout) or 25 nested
//     [x, y, c] triples;
//   * COCO-18 (OpenPose's COCO model and other detectors): 54 numbers or 18
//     triples, in COCO's order (nose, neck, right shoulder, elbow, wrist,
//     left shoulder, elbow, wrist, right hip, knee, ankle, left hip, knee,
//     ankle, right eye, left eye, right ear, left ear), mapped to BODY_25: the
//     mid hip is the mean of the two hips when both have a confidence of at
//     least kConfidentKeypoint (confidence: the smaller one), else missing;
//     the six foot keypoints are missing (confidence 0).
// Pixels are of the depth image, confidences in [0, 1].
// Several people: with `person_mask` (the frame's mask, nonzero = the person),
// the one with the most keypoints of confidence >= kConfidentKeypoint inside
// the mask (at the nearest pixel), ties broken by the larger summed
// confidence; nobody with a keypoint inside the mask gives all confidences 0
// (a detection of someone else must not pull the body). Without a mask: the
// largest summed confidence. No people: all confidences 0. Throws InputError
// naming the file for a missing or malformed file or an unknown layout.
Keypoints2d ReadOpenPoseKeypoints(const std::string& path,
                                  const Image<uint8_t>* person_mask = nullptr);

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
