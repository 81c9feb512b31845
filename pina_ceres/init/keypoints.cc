#include "pina_ceres/init/keypoints.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <opencv2/core.hpp>

#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"

namespace pina {

const std::array<const char*, kNumBody25Keypoints> kBody25Names = {
    "nose",           "neck",          "right_shoulder", "right_elbow",
    "right_wrist",    "left_shoulder", "left_elbow",     "left_wrist",
    "mid_hip",        "right_hip",     "right_knee",     "right_ankle",
    "left_hip",       "left_knee",     "left_ankle",     "right_eye",
    "left_eye",       "right_ear",     "left_ear",       "left_big_toe",
    "left_small_toe", "left_heel",     "right_big_toe",  "right_small_toe",
    "right_heel"};

namespace {

constexpr int kNumCocoKeypoints = 18;
// The BODY_25 index of each COCO-18 keypoint (BODY_25 is COCO-18 with the mid
// hip inserted at 8 and six foot keypoints appended).
constexpr std::array<int, kNumCocoKeypoints> kCocoToBody25 = {
    0, 1, 2, 3, 4, 5, 6, 7, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18};
constexpr int kBody25MidHip = 8, kBody25RightHip = 9, kBody25LeftHip = 12;

double ReadNumber(const cv::FileNode& node,
                  const std::string& path,
                  const std::string& where) {
  PINA_INPUT_CHECK(
      node.isReal() || node.isInt(), path, ": ", where, " is not a number");
  const double value = static_cast<double>(node);
  PINA_INPUT_CHECK(std::isfinite(value), path, ": ", where, " is not finite");
  return value;
}

// One person's pose_keypoints_2d (any accepted layout) in BODY_25 order.
Keypoints2d ReadPerson(const cv::FileNode& values, const std::string& path) {
  const int count = static_cast<int>(values.size());
  const bool nested = count > 0 && values[0].isSeq();
  const bool body25 =
      nested ? count == kNumBody25Keypoints : count == 3 * kNumBody25Keypoints;
  const bool coco =
      nested ? count == kNumCocoKeypoints : count == 3 * kNumCocoKeypoints;
  PINA_INPUT_CHECK(body25 || coco,
                   path,
                   ": pose_keypoints_2d has ",
                   count,
                   " entries; expected 75 numbers or 25 [x, y, c] triples "
                   "(BODY_25), or 54 numbers or 18 triples (COCO)");
  Keypoints2d keypoints;
  for (auto& pixel : keypoints.pixel) pixel.setZero();
  const int num_keypoints = body25 ? kNumBody25Keypoints : kNumCocoKeypoints;
  for (int k = 0; k < num_keypoints; ++k) {
    double xyc[3];
    if (nested) {
      const cv::FileNode triple = values[k];
      PINA_INPUT_CHECK(triple.isSeq() && triple.size() == 3,
                       path,
                       ": pose_keypoints_2d[",
                       k,
                       "] is not an [x, y, c] triple");
      for (int i = 0; i < 3; ++i) {
        xyc[i] = ReadNumber(
            triple[i], path, StrCat("pose_keypoints_2d[", k, "][", i, "]"));
      }
    } else {
      for (int i = 0; i < 3; ++i) {
        xyc[i] = ReadNumber(values[3 * k + i],
                            path,
                            StrCat("pose_keypoints_2d[", 3 * k + i, "]"));
      }
    }
    const int target = body25 ? k : kCocoToBody25[k];
    PINA_INPUT_CHECK(xyc[2] >= 0 && xyc[2] <= 1,
                     path,
                     ": confidence of ",
                     kBody25Names[target],
                     " is ",
                     xyc[2],
                     " but expected [0, 1]");
    keypoints.pixel[target] = Eigen::Vector2d(xyc[0], xyc[1]);
    keypoints.confidence[target] = xyc[2];
  }
  if (coco) {
    const double right = keypoints.confidence[kBody25RightHip];
    const double left = keypoints.confidence[kBody25LeftHip];
    if (right >= kConfidentKeypoint && left >= kConfidentKeypoint) {
      keypoints.pixel[kBody25MidHip] = 0.5 * (keypoints.pixel[kBody25RightHip] +
                                              keypoints.pixel[kBody25LeftHip]);
      keypoints.confidence[kBody25MidHip] = std::min(right, left);
    }
  }
  return keypoints;
}

// Keypoints of confidence >= kConfidentKeypoint whose nearest pixel is inside
// the mask.
int ConfidentKeypointsInside(const Keypoints2d& keypoints,
                             const Image<uint8_t>& mask) {
  int count = 0;
  for (int k = 0; k < kNumBody25Keypoints; ++k) {
    if (keypoints.confidence[k] < kConfidentKeypoint) continue;
    const double u = std::round(keypoints.pixel[k].x());
    const double v = std::round(keypoints.pixel[k].y());
    if (u < 0 || v < 0 || u >= mask.width || v >= mask.height) continue;
    count += mask.at(static_cast<int>(u), static_cast<int>(v)) != 0;
  }
  return count;
}

}  // namespace

Keypoints2d ReadOpenPoseKeypoints(const std::string& path,
                                  const Image<uint8_t>* person_mask) {
  RequireFile(path, "keypoints file");
  cv::FileStorage storage;
  try {
    storage.open(path, cv::FileStorage::READ | cv::FileStorage::FORMAT_JSON);
  } catch (const cv::Exception& error) {
    // OpenCV's message spans lines; errors are one line.
    std::string reason = error.msg;
    std::replace(reason.begin(), reason.end(), '\n', ' ');
    while (!reason.empty() && reason.back() == ' ') reason.pop_back();
    throw InputError(StrCat(path, ": not a valid JSON file (", reason, ")"));
  }
  PINA_INPUT_CHECK(storage.isOpened(), path, ": cannot be read as JSON");
  Keypoints2d result;
  for (auto& pixel : result.pixel) pixel.setZero();
  const cv::FileNode people = storage["people"];
  PINA_INPUT_CHECK(!people.empty() && people.isSeq(),
                   path,
                   ": expected an array 'people' (OpenPose JSON)");
  bool found = false;
  int best_inside = 0;
  double best_score = 0;
  for (const cv::FileNode& person : people) {
    const cv::FileNode values = person["pose_keypoints_2d"];
    PINA_INPUT_CHECK(values.isSeq(),
                     path,
                     ": a person without an array 'pose_keypoints_2d'");
    const Keypoints2d keypoints = ReadPerson(values, path);
    double score = 0;
    for (double confidence : keypoints.confidence) score += confidence;
    const int inside = person_mask != nullptr
                           ? ConfidentKeypointsInside(keypoints, *person_mask)
                           : 0;
    if (person_mask != nullptr && inside == 0) continue;
    if (!found || inside > best_inside ||
        (inside == best_inside && score > best_score)) {
      found = true;
      best_inside = inside;
      best_score = score;
      result = keypoints;
    }
  }
  return result;
}

std::string OpenPoseKeypointsPath(const std::string& keypoints_dir,
                                  const std::string& image_path) {
  return JoinPath(
      keypoints_dir,
      std::filesystem::path(image_path).stem().string() + "_keypoints.json");
}

namespace {

int DominantJoint(const BodyModel& model, int v) {
  int best = 0;
  model.skinning_weights.row(v).maxCoeff(&best);
  return best;
}

// The vertex among those dominated by `joints` (and accepted by `keep`) that
// maximises dot(x, d).
template <typename Keep>
int SupportVertex(const BodyModel& model,
                  const std::vector<int>& joints,
                  const Eigen::Vector3d& direction,
                  const Keep& keep) {
  const Eigen::Vector3d d = direction.normalized();
  int best = -1;
  double best_score = -std::numeric_limits<double>::infinity();
  for (int v = 0; v < model.num_vertices(); ++v) {
    const int dominant = DominantJoint(model, v);
    bool in_region = false;
    for (int joint : joints) in_region = in_region || joint == dominant;
    if (!in_region || !keep(Eigen::Vector3d(model.v_template.row(v)))) {
      continue;
    }
    const double score = model.v_template.row(v).dot(d);
    if (score > best_score) {
      best_score = score;
      best = v;
    }
  }
  return best;
}

}  // namespace

std::array<Body25Source, kNumBody25Keypoints> Body25Mapping(
    const BodyModel& model) {
  std::array<Body25Source, kNumBody25Keypoints> mapping;
  const auto joint = [&](int keypoint, int smpl_joint) {
    mapping[keypoint].joints = {{smpl_joint, 1.0}};
  };
  joint(1, 12);
  joint(2, 17);
  joint(3, 19);
  joint(4, 21);
  joint(5, 16);
  joint(6, 18);
  joint(7, 20);
  mapping[8].joints = {{1, 0.5}, {2, 0.5}};
  joint(9, 2);
  joint(10, 5);
  joint(11, 8);
  joint(12, 1);
  joint(13, 4);
  joint(14, 7);
  if (model.num_vertices() == 6890) {
    // smplx's vertex_ids["smplh"] (SMPL topology).
    const std::array<std::pair<int, int>, 11> ids = {{{0, 332},
                                                      {15, 6260},
                                                      {16, 2800},
                                                      {17, 4071},
                                                      {18, 583},
                                                      {19, 3216},
                                                      {20, 3226},
                                                      {21, 3387},
                                                      {22, 6617},
                                                      {23, 6624},
                                                      {24, 6787}}};
    for (const auto& [keypoint, vertex] : ids)
      mapping[keypoint].vertex = vertex;
  } else if (model.source == "default") {
    const auto any = [](const Eigen::Vector3d&) { return true; };
    const auto support = [&](int keypoint,
                             const std::vector<int>& joints,
                             const Eigen::Vector3d& direction) {
      mapping[keypoint].vertex = SupportVertex(model, joints, direction, any);
    };
    support(0, {15}, {0, 0, 1});
    // Eyes: beside and above the nose (which would otherwise win).
    const Eigen::Vector3d nose = model.v_template.row(mapping[0].vertex);
    const auto eye = [&](int keypoint, double side) {
      mapping[keypoint].vertex = SupportVertex(
          model, {15}, {0.3 * side, 0.35, 1}, [&](const Eigen::Vector3d& x) {
            return side * (x.x() - nose.x()) >= 0.025 &&
                   x.y() >= nose.y() + 0.02;
          });
    };
    eye(15, -1);
    eye(16, 1);
    support(17, {15}, {-1, 0.1, 0});
    support(18, {15}, {1, 0.1, 0});
    support(19, {10, 7}, {-0.3, -0.2, 1});
    support(20, {10, 7}, {0.5, -0.2, 1});
    support(21, {10, 7}, {0, -0.4, -1});
    support(22, {11, 8}, {0.3, -0.2, 1});
    support(23, {11, 8}, {-0.5, -0.2, 1});
    support(24, {11, 8}, {0, -0.4, -1});
  }
  return mapping;
}

}  // namespace pina
