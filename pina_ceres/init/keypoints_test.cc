#include "pina_ceres/init/keypoints.h"

#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <fstream>
#include <string>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

namespace pina {
namespace {

const BodyModel& Body() {
  static const BodyModel body = MakeDefaultBody();
  return body;
}

std::string Keypoints(double x0, double confidence, int count = 75) {
  std::string values;
  for (int i = 0; i < count; ++i) {
    const int k = i / 3;
    const double value =
        i % 3 == 0 ? x0 + k : (i % 3 == 1 ? 100.0 + 2 * k : confidence);
    values += (i > 0 ? "," : "") + std::to_string(value);
  }
  return values;
}

// The same values as Keypoints() as nested [x, y, c] triples.
std::string NestedKeypoints(double x0, double confidence, int count = 25) {
  std::string values;
  for (int k = 0; k < count; ++k) {
    values += (k > 0 ? ",[" : "[") + std::to_string(x0 + k) + "," +
              std::to_string(100.0 + 2 * k) + "," + std::to_string(confidence) +
              "]";
  }
  return values;
}

// OpenPose's layout, including its empty face/hand arrays.
std::string Person(const std::string& values) {
  return "{\"person_id\":[-1],\"pose_keypoints_2d\":[" + values +
         "],\"face_keypoints_2d\":[],\"hand_left_keypoints_2d\":[],"
         "\"hand_right_keypoints_2d\":[],\"pose_keypoints_3d\":[],"
         "\"face_keypoints_3d\":[],\"hand_left_keypoints_3d\":[],"
         "\"hand_right_keypoints_3d\":[]}";
}

std::string WriteJson(const std::string& dir,
                      const std::string& name,
                      const std::string& people) {
  const std::string path = JoinPath(dir, name);
  std::ofstream(path) << "{\"version\":1.3,\"people\":[" << people << "]}\n";
  return path;
}

TEST(ReadOpenPoseKeypoints, ReadsTheMostConfidentPerson) {
  const std::string dir = MakeTestDir();
  const std::string path =
      WriteJson(dir,
                "000003_keypoints.json",
                Person(Keypoints(10, 0.2)) + "," + Person(Keypoints(50, 0.9)));
  const Keypoints2d keypoints = ReadOpenPoseKeypoints(path);
  EXPECT_NEAR(keypoints.pixel[4].x(), 54.0, 1e-9);
  EXPECT_NEAR(keypoints.pixel[4].y(), 108.0, 1e-9);
  EXPECT_NEAR(keypoints.confidence[24], 0.9, 1e-9);
  EXPECT_EQ(OpenPoseKeypointsPath(dir, "/data/depth/000003.png"), path);

  const Keypoints2d nobody =
      ReadOpenPoseKeypoints(WriteJson(dir, "empty.json", ""));
  for (double c : nobody.confidence) EXPECT_EQ(c, 0.0);
}

TEST(ReadOpenPoseKeypoints, NestedTriplesReadEqualToFlatValues) {
  const std::string dir = MakeTestDir();
  const Keypoints2d flat = ReadOpenPoseKeypoints(
      WriteJson(dir, "flat.json", Person(Keypoints(10, 0.7))));
  const Keypoints2d nested = ReadOpenPoseKeypoints(
      WriteJson(dir, "nested.json", Person(NestedKeypoints(10, 0.7))));
  for (int k = 0; k < kNumBody25Keypoints; ++k) {
    EXPECT_EQ(nested.pixel[k], flat.pixel[k]) << kBody25Names[k];
    EXPECT_EQ(nested.confidence[k], flat.confidence[k]) << kBody25Names[k];
  }
  EXPECT_NEAR(nested.pixel[24].x(), 34.0, 1e-9);
  EXPECT_NEAR(nested.pixel[24].y(), 148.0, 1e-9);
  EXPECT_NEAR(nested.confidence[24], 0.7, 1e-9);
}

// COCO-18 keypoint k at x = 10 + k, y = 100 + 2k; the hips' confidences given.
std::string CocoKeypoints(bool nested,
                          double right_hip_confidence,
                          double left_hip_confidence) {
  std::string values;
  for (int k = 0; k < 18; ++k) {
    const double confidence =
        k == 8 ? right_hip_confidence
               : (k == 11 ? left_hip_confidence : 0.5 + 0.01 * k);
    const std::string triple = std::to_string(10.0 + k) + "," +
                               std::to_string(100.0 + 2 * k) + "," +
                               std::to_string(confidence);
    values += (k > 0 ? "," : "") + (nested ? "[" + triple + "]" : triple);
  }
  return values;
}

TEST(ReadOpenPoseKeypoints, CocoEighteenIsMappedToBody25) {
  const std::string dir = MakeTestDir();
  // BODY_25 index of each COCO keypoint, written out by name.
  const std::array<const char*, 18> coco_names = {"nose",
                                                  "neck",
                                                  "right_shoulder",
                                                  "right_elbow",
                                                  "right_wrist",
                                                  "left_shoulder",
                                                  "left_elbow",
                                                  "left_wrist",
                                                  "right_hip",
                                                  "right_knee",
                                                  "right_ankle",
                                                  "left_hip",
                                                  "left_knee",
                                                  "left_ankle",
                                                  "right_eye",
                                                  "left_eye",
                                                  "right_ear",
                                                  "left_ear"};
  for (const bool nested : {false, true}) {
    const Keypoints2d keypoints = ReadOpenPoseKeypoints(
        WriteJson(dir, "coco.json", Person(CocoKeypoints(nested, 0.8, 0.6))));
    for (int c = 0; c < 18; ++c) {
      int k = 0;
      while (std::string(kBody25Names[k]) != coco_names[c]) ++k;
      EXPECT_EQ(keypoints.pixel[k], Eigen::Vector2d(10.0 + c, 100.0 + 2 * c))
          << coco_names[c];
      if (c != 8 && c != 11) {
        EXPECT_NEAR(keypoints.confidence[k], 0.5 + 0.01 * c, 1e-9);
      }
    }
    // Mid hip: the mean of the hips (COCO 8 and 11), the smaller confidence.
    EXPECT_EQ(keypoints.pixel[8], Eigen::Vector2d(19.5, 119.0));
    EXPECT_NEAR(keypoints.confidence[8], 0.6, 1e-9);
    for (int k = 19; k < kNumBody25Keypoints; ++k) {
      EXPECT_EQ(keypoints.confidence[k], 0.0) << kBody25Names[k];
    }
  }
  // A hip below kConfidentKeypoint: no mid hip.
  const Keypoints2d one_hip = ReadOpenPoseKeypoints(
      WriteJson(dir, "one_hip.json", Person(CocoKeypoints(false, 0.8, 0.05))));
  EXPECT_EQ(one_hip.confidence[8], 0.0);
  EXPECT_NEAR(one_hip.confidence[9], 0.8, 1e-9);
  EXPECT_NEAR(one_hip.confidence[12], 0.05, 1e-9);
}

TEST(ReadOpenPoseKeypoints, WithAMaskReadsThePersonInsideIt) {
  const std::string dir = MakeTestDir();
  // Keypoint k of Keypoints(x0, c) is at (x0 + k, 100 + 2k). The mask covers
  // x in [40, 80): person A (x0 = 10, keypoints x 10..34) is outside it,
  // person B (x0 = 45, x 45..69) inside, person C (x0 = 30, x 30..54) half
  // inside.
  Image<uint8_t> mask(200, 200);
  for (int v = 0; v < 200; ++v) {
    for (int u = 40; u < 80; ++u) mask.at(u, v) = 255;
  }
  const std::string path =
      WriteJson(dir,
                "000001_keypoints.json",
                Person(Keypoints(10, 0.95)) + "," + Person(Keypoints(45, 0.3)) +
                    "," + Person(Keypoints(30, 0.9)));
  // Without the mask: the most confident (A, then C).
  EXPECT_NEAR(ReadOpenPoseKeypoints(path).pixel[0].x(), 10.0, 1e-9);
  const Keypoints2d inside = ReadOpenPoseKeypoints(path, &mask);
  EXPECT_NEAR(inside.pixel[0].x(), 45.0, 1e-9);
  EXPECT_NEAR(inside.confidence[0], 0.3, 1e-9);

  // Keypoints below kConfidentKeypoint do not count: B at 0.05 has none, so
  // C (half inside) is taken.
  const std::string faint_path =
      WriteJson(dir,
                "faint.json",
                Person(Keypoints(45, 0.05)) + "," + Person(Keypoints(30, 0.9)));
  EXPECT_NEAR(
      ReadOpenPoseKeypoints(faint_path, &mask).pixel[0].x(), 30.0, 1e-9);

  // Equal counts inside: the larger summed confidence.
  const std::string tie_path =
      WriteJson(dir,
                "tie.json",
                Person(Keypoints(45, 0.4)) + "," + Person(Keypoints(46, 0.6)));
  EXPECT_NEAR(ReadOpenPoseKeypoints(tie_path, &mask).pixel[0].x(), 46.0, 1e-9);

  // Nobody inside the mask: no keypoints rather than someone else's.
  Image<uint8_t> far_mask(200, 200);
  far_mask.at(150, 20) = 255;
  const Keypoints2d nobody = ReadOpenPoseKeypoints(path, &far_mask);
  for (double c : nobody.confidence) EXPECT_EQ(c, 0.0);
}

TEST(ReadOpenPoseKeypoints, BadFilesAreInputErrorsNamingTheFile) {
  const std::string dir = MakeTestDir();
  const std::string short_path =
      WriteJson(dir, "short.json", Person(Keypoints(10, 0.5, 72)));
  const std::string message =
      InputErrorMessage([&] { ReadOpenPoseKeypoints(short_path); });
  EXPECT_NE(message.find(short_path), std::string::npos) << message;
  EXPECT_NE(message.find("pose_keypoints_2d has 72 entries; expected 75 "
                         "numbers or 25 [x, y, c] triples (BODY_25)"),
            std::string::npos)
      << message;
  EXPECT_NE(message.find("18 triples (COCO)"), std::string::npos) << message;
  const std::string triples_path =
      WriteJson(dir, "triples.json", Person(NestedKeypoints(10, 0.5, 24)));
  EXPECT_NE(InputErrorMessage([&] {
              ReadOpenPoseKeypoints(triples_path);
            }).find("pose_keypoints_2d has 24 entries; expected"),
            std::string::npos);
  // A nested layout whose entries are not all triples.
  const std::string mixed_path =
      WriteJson(dir,
                "mixed.json",
                Person(NestedKeypoints(10, 0.5, 3) + ",[1, 2]," +
                       NestedKeypoints(10, 0.5, 21)));
  EXPECT_NE(InputErrorMessage([&] {
              ReadOpenPoseKeypoints(mixed_path);
            }).find("pose_keypoints_2d[3] is not an [x, y, c] triple"),
            std::string::npos);
  const std::string missing = JoinPath(dir, "missing.json");
  EXPECT_NE(
      InputErrorMessage([&] { ReadOpenPoseKeypoints(missing); }).find(missing),
      std::string::npos);
  const std::string garbage = JoinPath(dir, "garbage.json");
  std::ofstream(garbage) << "{\"people\": [ {\"pose_keypoints_2d\": [1, 2";
  const std::string garbage_message =
      InputErrorMessage([&] { ReadOpenPoseKeypoints(garbage); });
  EXPECT_NE(garbage_message.find(garbage + ": not a valid JSON file"),
            std::string::npos)
      << garbage_message;
  EXPECT_EQ(garbage_message.find('\n'), std::string::npos) << garbage_message;
  const std::string confidence_path =
      WriteJson(dir, "confidence.json", Person(Keypoints(10, 1.5)));
  EXPECT_NE(InputErrorMessage([&] {
              ReadOpenPoseKeypoints(confidence_path);
            }).find("expected [0, 1]"),
            std::string::npos);
}

TEST(Body25Mapping, DefaultBodyLandmarksLieWhereTheirNamesSay) {
  const std::array<Body25Source, kNumBody25Keypoints> mapping =
      Body25Mapping(Body());
  for (int k = 0; k < kNumBody25Keypoints; ++k) {
    EXPECT_TRUE(mapping[k].available()) << kBody25Names[k];
    if (mapping[k].vertex >= 0) {
      std::printf("%s: vertex %d\n", kBody25Names[k], mapping[k].vertex);
    }
  }
  const RestJoints joints = ComputeRestJoints(Body(), Eigen::VectorXd());
  const auto vertex = [&](int k) {
    EXPECT_GE(mapping[k].vertex, 0) << kBody25Names[k];
    return Eigen::Vector3d(Body().v_template.row(mapping[k].vertex));
  };
  const Eigen::Vector3d head = joints.row(15).transpose();
  // Nose and eyes in front of the head joint, eyes above the nose and on
  // their side (left = +x), ears on their side.
  EXPECT_GT(vertex(0).z(), head.z() + 0.05);
  EXPECT_GT(vertex(16).x(), 0.01);
  EXPECT_LT(vertex(15).x(), -0.01);
  EXPECT_GT(vertex(16).y(), vertex(0).y());
  EXPECT_GT(vertex(18).x(), head.x() + 0.05);
  EXPECT_LT(vertex(17).x(), head.x() - 0.05);
  // Toes in front of the ankles and below them, heels behind.
  for (const auto& [big_toe, small_toe, heel, ankle] :
       {std::array<int, 4>{19, 20, 21, 7}, std::array<int, 4>{22, 23, 24, 8}}) {
    const Eigen::Vector3d a = joints.row(ankle).transpose();
    EXPECT_GT(vertex(big_toe).z(), a.z() + 0.08) << kBody25Names[big_toe];
    EXPECT_LT(vertex(big_toe).y(), a.y()) << kBody25Names[big_toe];
    EXPECT_GT(vertex(small_toe).z(), a.z() + 0.04);
    EXPECT_LT(vertex(heel).z(), a.z() - 0.02) << kBody25Names[heel];
    // Big toes medial, small toes lateral.
    EXPECT_LT(std::abs(vertex(big_toe).x()), std::abs(vertex(small_toe).x()));
  }
  // Joint keypoints.
  EXPECT_EQ(mapping[4].joints.front().first, 21);  // Right wrist.
  EXPECT_EQ(mapping[8].joints.size(), 2u);         // Mid hip.
}

TEST(Body25Mapping, SmplTopologyUsesSmplxVertexIdsAndOtherModelsJointsOnly) {
  BodyModel smpl_like = Body();
  smpl_like.source = "user.npz";
  smpl_like.v_template = Eigen::MatrixXd::Zero(6890, 3);
  EXPECT_EQ(Body25Mapping(smpl_like)[0].vertex, 332);
  EXPECT_EQ(Body25Mapping(smpl_like)[24].vertex, 6787);
  BodyModel other = Body();
  other.source = "other.npz";
  const std::array<Body25Source, kNumBody25Keypoints> mapping =
      Body25Mapping(other);
  EXPECT_FALSE(mapping[0].available());
  EXPECT_FALSE(mapping[21].available());
  EXPECT_TRUE(mapping[13].available());
}

}  // namespace
}  // namespace pina
