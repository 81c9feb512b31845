# Short programs that use pina_ceres as a library (not installed). track_pose:
# PINA's on-surface residuals in one's own ceres::Problem, tracking one frame's
# pose with a fixed avatar.
add_executable(track_pose track_pose.cc)
target_link_libraries(track_pose PRIVATE pina_ceres)
pina_project_warnings(track_pose)

if(PINA_BUILD_TESTS)
  # End to end: a frame rendered from a pretrained avatar, tracked from a
  # perturbed pose (tests/track_pose_test.cc).
  pina_add_test(examples_track_pose_test
                ${PROJECT_SOURCE_DIR}/tests/track_pose_test.cc DEPS pina_ceres)
  target_compile_definitions(examples_track_pose_test PRIVATE
    TRACK_POSE_BINARY="$<TARGET_FILE:track_pose>")
  add_dependencies(examples_track_pose_test track_pose)
  set_tests_properties(examples_track_pose_test PROPERTIES LABELS "examples;integration")
endif()
