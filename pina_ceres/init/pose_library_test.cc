#include "pina_ceres/init/pose_library.h"

#include <gtest/gtest.h>

#include <set>

#include "pina_ceres/init/pose_prior.h"

namespace pina {
namespace {

TEST(PoseLibrary, NamesAreUniqueAndPosesLieWithinTheJointLimits) {
  const std::vector<LibraryPose>& library = PoseLibrary();
  ASSERT_GE(library.size(), 9u);
  std::set<std::string> names;
  const std::array<JointLimit, kNumJoints>& limits = JointLimits();
  for (const LibraryPose& entry : library) {
    EXPECT_TRUE(names.insert(entry.name).second) << entry.name;
    EXPECT_TRUE(entry.pose.allFinite()) << entry.name;
    EXPECT_EQ(entry.pose.head<3>().norm(), 0.0) << entry.name;
    for (int j = 1; j < kNumJoints; ++j) {
      for (int a = 0; a < 3; ++a) {
        EXPECT_GE(entry.pose[3 * j + a], limits[j].lower[a])
            << entry.name << " joint " << j;
        EXPECT_LE(entry.pose[3 * j + a], limits[j].upper[a])
            << entry.name << " joint " << j;
      }
    }
  }
}

// Every pose is a distinct start: at least one joint 30 degrees away from
// every other pose's.
TEST(PoseLibrary, PosesAreDistinctStarts) {
  const std::vector<LibraryPose>& library = PoseLibrary();
  for (size_t a = 0; a < library.size(); ++a) {
    for (size_t b = a + 1; b < library.size(); ++b) {
      double largest = 0;
      for (int j = 1; j < kNumJoints; ++j) {
        largest = std::max(largest,
                           (library[a].pose.segment<3>(3 * j) -
                            library[b].pose.segment<3>(3 * j))
                               .norm());
      }
      EXPECT_GT(largest, 30 * M_PI / 180)
          << library[a].name << " vs " << library[b].name;
    }
  }
}

TEST(PoseLibrary, SquatBendsTheKneesAndArmsRaisedLiftsTheArms) {
  for (const LibraryPose& entry : PoseLibrary()) {
    if (entry.name == "squat" || entry.name == "squat_arms_raised") {
      EXPECT_GT(entry.pose[3 * 4], 1.5) << entry.name;  // Left knee flexion.
      EXPECT_GT(entry.pose[3 * 5], 1.5) << entry.name;
    }
    if (entry.name == "arms_raised" || entry.name == "squat_arms_raised") {
      // The left arm (+x at rest) rotated up about +z.
      EXPECT_GT(entry.pose[3 * 16 + 2], 1.0) << entry.name;
      EXPECT_LT(entry.pose[3 * 17 + 2], -1.0) << entry.name;
    }
  }
}

}  // namespace
}  // namespace pina
