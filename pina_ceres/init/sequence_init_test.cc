#include "pina_ceres/init/sequence_init.h"

#include <glog/logging.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <mutex>
#include <string>
#include <vector>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/data/prepared_frame.h"
#include "pina_ceres/init/init_test_util.h"
#include "pina_ceres/io/image_io.h"
#include "pina_ceres/synth/synthetic_sequence.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

namespace pina {
namespace {

#define EXPECT_CONTAINS(text, part) \
  EXPECT_NE(std::string(text).find(part), std::string::npos) << (text)

constexpr int kWidth = 40;
constexpr int kHeight = 30;
constexpr int kMaskBegin = 10;  // The mask covers columns [10, 30).
constexpr int kMaskEnd = 30;

std::string FrameName(int i) {
  char name[16];
  std::snprintf(name, sizeof(name), "%06d.png", i);
  return name;
}

// Collects the text of every message of `severity` logged while it exists.
class LogCollector : public google::LogSink {
 public:
  explicit LogCollector(google::LogSeverity severity = google::GLOG_WARNING)
      : severity_(severity) {
    google::AddLogSink(this);
  }
  ~LogCollector() override { google::RemoveLogSink(this); }
  void send(google::LogSeverity severity,
            const char*,
            const char*,
            int,
            const google::LogMessageTime&,
            const char* message,
            size_t message_len) override {
    if (severity != severity_) return;
    std::lock_guard<std::mutex> lock(mutex_);
    text_ += std::string(message, message_len) + "\n";
  }
  std::string text() {
    std::lock_guard<std::mutex> lock(mutex_);
    return text_;
  }

 private:
  const google::LogSeverity severity_;
  std::mutex mutex_;
  std::string text_;
};

// dir/{depth,mask}/00000i.png: a plane at 1.5 m, the mask a band of columns.
// dir/intrinsics.json.
SequenceOptions WriteSequence(const std::string& dir, int num_frames) {
  CreateDirectories(JoinPath(dir, "depth"));
  CreateDirectories(JoinPath(dir, "mask"));
  Image<uint16_t> depth(kWidth, kHeight);
  for (uint16_t& value : depth.pixels) value = 1500;
  Image<uint8_t> mask(kWidth, kHeight);
  for (int v = 0; v < kHeight; ++v) {
    for (int u = kMaskBegin; u < kMaskEnd; ++u) mask.at(u, v) = 255;
  }
  for (int i = 0; i < num_frames; ++i) {
    WriteDepthPng(JoinPath(dir, "depth/" + FrameName(i)), depth);
    WritePng(JoinPath(dir, "mask/" + FrameName(i)), mask);
  }
  std::ofstream(JoinPath(dir, "intrinsics.json"))
      << "{\"width\": " << kWidth << ", \"height\": " << kHeight
      << ", \"fx\": 40, \"fy\": 40, \"cx\": 19.5, \"cy\": 14.5}\n";
  SequenceOptions options;
  options.depth_dir = JoinPath(dir, "depth");
  options.mask_dir = JoinPath(dir, "mask");
  options.intrinsics_path = JoinPath(dir, "intrinsics.json");
  return options;
}

// Frame i becomes a recording's empty frame: all-zero depth and mask.
void EmptyFrame(const std::string& dir, int i) {
  WriteDepthPng(JoinPath(dir, "depth/" + FrameName(i)),
                Image<uint16_t>(kWidth, kHeight));
  WritePng(JoinPath(dir, "mask/" + FrameName(i)),
           Image<uint8_t>(kWidth, kHeight));
}

// A person whose 25 keypoints lie at x = x0 + k / 2 (rounded down to pixels
// of the frame), y = 5 + k / 2, confidence c.
std::string Person(double x0, double confidence) {
  std::string values;
  for (int k = 0; k < 25; ++k) {
    values += (k > 0 ? "," : "") + std::to_string(x0 + k / 2) + "," +
              std::to_string(5 + k / 2) + "," + std::to_string(confidence);
  }
  return "{\"pose_keypoints_2d\":[" + values + "]}";
}

void WriteKeypoints(const std::string& dir, int i, const std::string& content) {
  std::ofstream(JoinPath(dir, FrameName(i).substr(0, 6) + "_keypoints.json"))
      << content;
}

TEST(LoadFrameObservations, AnEmptyFrameIsUnusableAndTheOthersLoad) {
  const std::string dir = MakeTestDir();
  const Sequence sequence = OpenSequence([&] {
    SequenceOptions options = WriteSequence(dir, 4);
    EmptyFrame(dir, 2);
    return options;
  }());
  const std::string keypoints_dir = JoinPath(dir, "keypoints");
  CreateDirectories(keypoints_dir);
  // Frame 0: two people, the less confident one inside the mask (x 12..24);
  // frame 1: a truncated file; frame 2 (empty): a good file, not read;
  // frame 3: no file.
  WriteKeypoints(
      keypoints_dir,
      0,
      "{\"people\":[" + Person(0, 0.9) + "," + Person(12, 0.4) + "]}");
  WriteKeypoints(keypoints_dir, 1, "{\"people\":[{\"pose_keypoints_2d\":[1,");
  WriteKeypoints(keypoints_dir, 2, "{\"people\":[" + Person(12, 0.4) + "]}");

  FrameLoadSummary summary;
  LogCollector warnings;
  const std::vector<FrameObservation> frames = LoadFrameObservations(
      sequence, Eigen::Isometry3d::Identity(), 50, keypoints_dir, &summary);
  ASSERT_EQ(frames.size(), 4u);
  for (int f : {0, 1, 3}) {
    EXPECT_TRUE(frames[f].usable()) << f;
    EXPECT_EQ(frames[f].name, sequence.frames[f].depth_path);
    EXPECT_EQ(frames[f].points.size(), 50u);
    for (const Eigen::Vector3d& point : frames[f].points) {
      EXPECT_NEAR(point.z(), 1.5, 1e-9);
    }
    EXPECT_NE(frames[f].mask_distance, nullptr);
  }
  const FrameObservation& empty = frames[2];
  EXPECT_FALSE(empty.usable());
  EXPECT_EQ(empty.name, sequence.frames[2].depth_path);
  EXPECT_CONTAINS(empty.skip_reason,
                  JoinPath(dir, "mask/000002.png") + ": the mask is empty");
  EXPECT_FALSE(empty.has_keypoints);

  ASSERT_TRUE(frames[0].has_keypoints);
  EXPECT_NEAR(frames[0].keypoints.pixel[0].x(), 12.0, 1e-9);
  EXPECT_NEAR(frames[0].keypoints.confidence[0], 0.4, 1e-9);
  EXPECT_FALSE(frames[1].has_keypoints);
  EXPECT_FALSE(frames[3].has_keypoints);

  EXPECT_EQ(summary.num_frames, 4);
  EXPECT_EQ(summary.num_empty_mask, 1);
  EXPECT_EQ(summary.num_no_valid_depth, 0);
  EXPECT_EQ(summary.num_skipped(), 1);
  EXPECT_EQ(summary.num_usable(), 3);
  EXPECT_EQ(summary.num_keypoints_unreadable, 1);
  EXPECT_EQ(summary.num_keypoints_missing, 1);
  EXPECT_EQ(summary.ToString(),
            "4 frames: 3 usable, 1 skipped (1 empty mask); 2 fitted without "
            "keypoints (1 keypoints file missing, 1 unreadable)");

  // One warning per bad file, naming it, and the summary.
  const std::string logged = warnings.text();
  EXPECT_CONTAINS(logged,
                  JoinPath(dir, "mask/000002.png") +
                      ": the mask is empty (no nonzero pixel marks the "
                      "person): frame 2 skipped");
  EXPECT_CONTAINS(logged, JoinPath(keypoints_dir, "000001_keypoints.json"));
  EXPECT_CONTAINS(logged, "frame 1 is fitted without keypoints");
  EXPECT_CONTAINS(logged,
                  JoinPath(keypoints_dir, "000003_keypoints.json") +
                      ": no such keypoints file; frame 3 is fitted without "
                      "keypoints");
  EXPECT_EQ(logged.find("frame 0"), std::string::npos) << logged;
  EXPECT_CONTAINS(logged, summary.ToString());
}

TEST(LoadFrameObservations, NoValidDepthInsideTheMaskIsSkippedToo) {
  const std::string dir = MakeTestDir();
  const SequenceOptions options = WriteSequence(dir, 3);
  WriteDepthPng(JoinPath(dir, "depth/000001.png"),
                Image<uint16_t>(kWidth, kHeight));  // Mask kept.
  FrameLoadSummary summary;
  const std::vector<FrameObservation> frames = LoadFrameObservations(
      OpenSequence(options), Eigen::Isometry3d::Identity(), 50, "", &summary);
  EXPECT_TRUE(frames[0].usable());
  EXPECT_FALSE(frames[1].usable());
  EXPECT_CONTAINS(
      frames[1].skip_reason,
      JoinPath(dir, "depth/000001.png") + ": no valid depth inside the mask");
  EXPECT_TRUE(frames[2].usable());
  EXPECT_EQ(summary.num_no_valid_depth, 1);
  EXPECT_EQ(summary.num_empty_mask, 0);
  EXPECT_EQ(summary.ToString(),
            "3 frames: 2 usable, 1 skipped (1 without valid depth)");
  EXPECT_FALSE(frames[0].has_keypoints);  // No keypoints folder.
}

TEST(LoadFrameObservations, NoUsableFrameIsAnInputErrorNamingTheFolder) {
  const std::string dir = MakeTestDir();
  const SequenceOptions options = WriteSequence(dir, 2);
  EmptyFrame(dir, 0);
  EmptyFrame(dir, 1);
  const Sequence sequence = OpenSequence(options);
  LogCollector warnings;
  const std::string message = InputErrorMessage([&] {
    LoadFrameObservations(sequence, Eigen::Isometry3d::Identity(), 50, "");
  });
  EXPECT_CONTAINS(message,
                  "no frame of " + options.depth_dir + " has person points");
  EXPECT_CONTAINS(message, "2 frames: 0 usable, 2 skipped (2 empty masks)");
  EXPECT_CONTAINS(message, JoinPath(dir, "mask/000000.png"));
  // The error is the only report (tools print one line).
  EXPECT_EQ(warnings.text(), "");
}

TEST(LoadFrameObservations, BadImagesAndAMissingKeypointsFolderStayFatal) {
  const std::string dir = MakeTestDir();
  const SequenceOptions options = WriteSequence(dir, 2);
  const Sequence sequence = OpenSequence(options);
  const std::string missing = JoinPath(dir, "no_keypoints");
  EXPECT_CONTAINS(InputErrorMessage([&] {
                    LoadFrameObservations(
                        sequence, Eigen::Isometry3d::Identity(), 50, missing);
                  }),
                  missing);
  // A depth image of the wrong size written after OpenSequence's check.
  WriteDepthPng(JoinPath(dir, "depth/000001.png"), Image<uint16_t>(20, 10));
  EXPECT_CONTAINS(InputErrorMessage([&] {
                    LoadFrameObservations(
                        sequence, Eigen::Isometry3d::Identity(), 50, "");
                  }),
                  JoinPath(dir, "depth/000001.png") + ": depth image is 20x10");
}

// The clothing detection tells the skirt from the naked body, and for the
// naked one its plain fit's start hypotheses, given to the sequence's fit
// (the same plain fit), give the same poses without a second start search.
TEST(DetectLooseClothing, TellsASkirtAndItsStartsSaveTheSearch) {
  const BodyModel body = MakeDefaultBody();
  BodyFitOptions options;
  options.max_points = 400;
  options.max_visible_vertices = 200;
  options.num_yaw_candidates = 4;  // The walk starts facing the camera.
  options.verbose = false;
  for (const std::string subject : {"naked", "skirt"}) {
    const SyntheticSequenceOptions sequence =
        init_testing::SmallSequence(subject, "clean", 1, 30);
    const std::string dir = MakeTestDir();
    WriteSyntheticSequence(body, sequence, dir);
    const std::vector<FrameObservation> frames =
        init_testing::LoadSyntheticFrames(dir, sequence, options.max_points);
    const Eigen::Isometry3d cam_from_world = SyntheticCamFromWorld(sequence);
    const ClothingDetection detection = DetectLooseClothing(
        body, options, frames, sequence.camera, cam_from_world, {}, {});
    EXPECT_EQ(detection.loose, subject == "skirt")
        << subject << ": " << detection.outside_fraction;
    if (detection.loose) {
      // The clothing-aware fit will search again.
      EXPECT_TRUE(detection.first_starts.empty());
      continue;
    }
    ASSERT_GE(detection.first_starts.size(), 1u) << subject;
    BodyFitOptions plain = options;
    plain.clothing_aware = false;
    const BodyFitter fitter(body, sequence.camera, cam_from_world, plain);
    const BodyFitResult searched = fitter.Fit(frames, nullptr, {});
    const BodyFitResult reused = fitter.Fit(frames, detection.first_starts, {});
    ASSERT_EQ(searched.first_starts.size(), detection.first_starts.size());
    for (size_t s = 0; s < searched.first_starts.size(); ++s) {
      EXPECT_EQ(searched.first_starts[s].pose, detection.first_starts[s].pose);
    }
    for (int f = 0; f < 3; ++f) {
      EXPECT_TRUE(reused.valid[f]) << f;
      EXPECT_LT((reused.poses.poses[f] - searched.poses.poses[f])
                    .cwiseAbs()
                    .maxCoeff(),
                1e-9)
          << f;
    }
  }
}

// Two passes from the automatic start (a first personal body from frame 0,
// then the three frames on it): with PassTwoStart::kBoth, pass two tracks the
// frames from pass one's first frame and from the search again (the search
// beyond pass one's frames only where it disagrees), and finishes the one it
// keeps exactly as the single-start pass two from that start would. Pass two
// keeps the first body here (pass_two_personal_shape off), so that the
// results compare directly.
TEST(FitSequence, PassTwoFromBothStartsIsTheSingleStartFitItKeeps) {
  const BodyModel body = MakeDefaultBody();
  BodyFitOptions options;
  options.max_points = 400;
  options.max_visible_vertices = 200;
  options.num_yaw_candidates = 4;
  options.use_pose_library = false;
  options.clothing_aware = false;
  options.verbose = false;
  options.personal_first_frames = 1;
  options.pass_two_personal_shape = false;
  const SyntheticSequenceOptions sequence =
      init_testing::SmallSequence("naked", "kinect", 2, 30);
  const std::string dir = MakeTestDir();
  WriteSyntheticSequence(body, sequence, dir);
  const std::vector<FrameObservation> frames =
      init_testing::LoadSyntheticFrames(dir, sequence, options.max_points);
  const Eigen::Isometry3d cam_from_world = SyntheticCamFromWorld(sequence);
  const auto fit = [&](PassTwoStart start,
                       const std::string& name,
                       double agreement_degrees = 15) {
    BodyFitOptions pass_options = options;
    pass_options.pass_two_start = start;
    pass_options.pass_two_agreement_degrees = agreement_degrees;
    BodyModel fitted_body;
    BodyFitResult result = FitSequence(body,
                                       pass_options,
                                       frames,
                                       sequence.camera,
                                       cam_from_world,
                                       {},
                                       Eigen::VectorXd(),
                                       false,
                                       JoinPath(dir, name + ".npz"),
                                       &fitted_body);
    EXPECT_GT(fitted_body.num_vertices(), 0) << name;
    return result;
  };
  const BodyFitResult reused = fit(PassTwoStart::kPassOne, "reused");
  const BodyFitResult searched = fit(PassTwoStart::kSearch, "searched");
  // The two single-start fits differ, so the choice shows.
  double difference = 0;
  for (int f = 0; f < 3; ++f) {
    EXPECT_TRUE(reused.valid[f] && searched.valid[f]) << f;
    difference = std::max(difference,
                          (reused.poses.poses[f] - searched.poses.poses[f])
                              .cwiseAbs()
                              .maxCoeff());
  }
  ASSERT_GT(difference, 1e-3);
  // With the default agreement (15 degrees) the search's first frame agrees
  // and only the first track goes on; with none, both are tracked through
  // and compared. Either way the kept sequence is finished exactly as a
  // single-start pass two from its start.
  for (const double degrees : {15.0, 0.0}) {
    LogCollector info(google::GLOG_INFO);
    const BodyFitResult both = fit(PassTwoStart::kBoth, "both", degrees);
    const std::string log = info.text();
    const bool agreed = log.find("agrees") != std::string::npos;
    const bool kept_search = log.find("kept the search's") != std::string::npos;
    EXPECT_EQ(agreed, degrees > 0) << log;
    if (!agreed) {
      EXPECT_NE(log.find(kept_search ? "fits better" : "fits no better"),
                std::string::npos)
          << log;
    }
    const BodyFitResult& kept = kept_search ? searched : reused;
    for (int f = 0; f < 3; ++f) {
      EXPECT_TRUE(both.valid[f]) << degrees << " degrees, frame " << f;
      EXPECT_LT(
          (both.poses.poses[f] - kept.poses.poses[f]).cwiseAbs().maxCoeff(),
          1e-9)
          << degrees << " degrees, frame " << f;
      EXPECT_LT(
          (both.poses.translations[f] - kept.poses.translations[f]).norm(),
          1e-9)
          << degrees << " degrees, frame " << f;
    }
  }
}

TEST(SelectFramesToFit, LeavesOutFramesWithoutPointsOrAValidPose) {
  const std::string dir = MakeTestDir();
  const SequenceOptions options = WriteSequence(dir, 4);
  EmptyFrame(dir, 1);
  const Sequence sequence = OpenSequence(options);
  const std::vector<PreparedFrame> prepared =
      PrepareFrames(sequence, {}, EmptyFramePolicy::kKeep);
  ASSERT_EQ(prepared.size(), 4u);
  EXPECT_FALSE(prepared[1].usable());
  LogCollector warnings;
  const FitFrameSelection selection =
      SelectFramesToFit(sequence, {true, true, true, false}, prepared);
  EXPECT_EQ(selection.frames, (std::vector<int>{0, 2}));
  EXPECT_EQ(selection.fitted, (std::vector<bool>{true, false, true, false}));
  EXPECT_EQ(selection.num_without_points, 1);
  EXPECT_EQ(selection.num_invalid_pose, 1);
  EXPECT_EQ(selection.ToString(),
            "2 of 4 frames fitted; left out: 1 without person points, 1 with "
            "an invalid initial pose");
  const std::string logged = warnings.text();
  EXPECT_CONTAINS(logged,
                  JoinPath(dir, "mask/000001.png") +
                      ": the mask is empty (no nonzero pixel marks the "
                      "person): frame 1 left out");
  EXPECT_CONTAINS(logged,
                  "frame 3 (" + JoinPath(dir, "depth/000003.png") +
                      ") is marked invalid in the initial poses");

  EXPECT_CONTAINS(
      InputErrorMessage([&] {
        SelectFramesToFit(sequence, {false, true, false, false}, prepared);
      }),
      "no frame of " + options.depth_dir +
          " has both person points and a valid initial pose: 0 "
          "of 4 frames fitted");

  RequirePersonPoints(sequence, prepared);  // Frames 0, 2 and 3 have some.
  EmptyFrame(dir, 0);
  EmptyFrame(dir, 2);
  EmptyFrame(dir, 3);
  const std::vector<PreparedFrame> all_empty =
      PrepareFrames(sequence, {}, EmptyFramePolicy::kKeep);
  EXPECT_CONTAINS(
      InputErrorMessage([&] { RequirePersonPoints(sequence, all_empty); }),
      "no frame of " + options.depth_dir +
          " has person points: all 4 frames skipped; first: " +
          JoinPath(dir, "mask/000000.png") + ": the mask is empty");
}

}  // namespace
}  // namespace pina
