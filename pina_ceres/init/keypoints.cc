#include "pina_ceres/init/keypoints.h"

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

Keypoints2d ReadOpenPoseKeypoints(const std::string& path) {
  RequireFile(path, "keypoints file");
  cv::FileStorage storage;
  try {
    storage.open(path, cv::FileStorage::READ | cv::FileStorage::FORMAT_JSON);
  } catch (const cv::Exception& error) {
    throw InputError(StrCat(path, ": not a valid JSON file (", error.msg, ")"));
  }
  PINA_INPUT_CHECK(storage.isOpened(), path, ": cannot be read as JSON");
  Keypoints2d result;
  for (auto& pixel : result.pixel) pixel.setZero();
  const cv::FileNode people = storage["people"];
  PINA_INPUT_CHECK(!people.empty() && people.isSeq(),
                   path,
                   ": expected an array 'people' (OpenPose JSON)");
  double best_score = -1;
  for (const cv::FileNode& person : people) {
    const cv::FileNode values = person["pose_keypoints_2d"];
    PINA_INPUT_CHECK(values.isSeq(),
                     path,
                     ": a person without an array 'pose_keypoints_2d'");
    PINA_INPUT_CHECK(values.size() == 3 * kNumBody25Keypoints,
                     path,
                     ": pose_keypoints_2d has ",
                     values.size(),
                     " values but expected 75 (BODY_25: x, y, confidence per "
                     "keypoint)");
    Keypoints2d keypoints;
    double score = 0;
    for (int k = 0; k < kNumBody25Keypoints; ++k) {
      double xyc[3];
      for (int i = 0; i < 3; ++i) {
        const cv::FileNode value = values[3 * k + i];
        PINA_INPUT_CHECK(value.isReal() || value.isInt(),
                         path,
                         ": pose_keypoints_2d[",
                         3 * k + i,
                         "] is not a number");
        xyc[i] = static_cast<double>(value);
        PINA_INPUT_CHECK(std::isfinite(xyc[i]),
                         path,
                         ": pose_keypoints_2d[",
                         3 * k + i,
                         "] is not finite");
      }
      PINA_INPUT_CHECK(xyc[2] >= 0 && xyc[2] <= 1,
                       path,
                       ": confidence of ",
                       kBody25Names[k],
                       " is ",
                       xyc[2],
                       " but expected [0, 1]");
      keypoints.pixel[k] = Eigen::Vector2d(xyc[0], xyc[1]);
      keypoints.confidence[k] = xyc[2];
      score += xyc[2];
    }
    if (score > best_score) {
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
