#include "pina_ceres/init/keypoints.h"

#include <gtest/gtest.h>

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

TEST(ReadOpenPoseKeypoints, BadFilesAreInputErrorsNamingTheFile) {
  const std::string dir = MakeTestDir();
  const std::string short_path =
      WriteJson(dir, "short.json", Person(Keypoints(10, 0.5, 74)));
  const std::string message =
      InputErrorMessage([&] { ReadOpenPoseKeypoints(short_path); });
  EXPECT_NE(message.find(short_path), std::string::npos) << message;
  EXPECT_NE(message.find("has 74 values but expected 75"), std::string::npos)
      << message;
  const std::string missing = JoinPath(dir, "missing.json");
  EXPECT_NE(
      InputErrorMessage([&] { ReadOpenPoseKeypoints(missing); }).find(missing),
      std::string::npos);
  const std::string garbage = JoinPath(dir, "garbage.json");
  std::ofstream(garbage) << "{\"people\": [ {\"pose_keypoints_2d\": [1, 2";
  EXPECT_NE(
      InputErrorMessage([&] { ReadOpenPoseKeypoints(garbage); }).find(garbage),
      std::string::npos);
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
