# Integration tests (tools end to end, the installed CMake package) and shared test helpers.
add_library(pina_test_util STATIC test_util.cc)
target_link_libraries(pina_test_util PUBLIC pina_ceres_util Ceres::ceres GTest::gtest)
target_include_directories(pina_test_util PUBLIC ${PROJECT_SOURCE_DIR})

add_test(NAME tests_package_consumer
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/package_consumer_test.sh
                 ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(tests_package_consumer PROPERTIES LABELS integration)

# pina_prepare end to end on a generated sequence (helper "data").
if(PINA_BUILD_TOOLS)
  pina_add_test(tests_prepare_tool_test prepare_tool_test.cc DEPS pina_ceres)
  target_compile_definitions(tests_prepare_tool_test PRIVATE
    PINA_PREPARE_BINARY="$<TARGET_FILE:pina_prepare>")
  add_dependencies(tests_prepare_tool_test pina_prepare)
  set_tests_properties(tests_prepare_tool_test PROPERTIES LABELS integration)
endif()

# pina_eval and pina_bench end to end.
if(PINA_BUILD_TOOLS)
  pina_add_test(tests_eval_tool_test eval_tool_test.cc DEPS pina_ceres)
  target_compile_definitions(tests_eval_tool_test PRIVATE
    PINA_EVAL_BINARY="$<TARGET_FILE:pina_eval>"
    PINA_BENCH_BINARY="$<TARGET_FILE:pina_bench>")
  add_dependencies(tests_eval_tool_test pina_eval pina_bench)
  set_tests_properties(tests_eval_tool_test PROPERTIES LABELS integration)
endif()

# pina_init end to end on a generated sequence.
if(PINA_BUILD_TOOLS)
  pina_add_test(tests_init_tool_test init_tool_test.cc DEPS pina_ceres)
  target_compile_definitions(tests_init_tool_test PRIVATE
    PINA_INIT_BINARY="$<TARGET_FILE:pina_init>")
  add_dependencies(tests_init_tool_test pina_init)
  set_tests_properties(tests_init_tool_test PROPERTIES LABELS integration)
endif()

# pina_synth end to end: the written layout and bad flags.
if(PINA_BUILD_TOOLS)
  pina_add_test(tests_pina_synth_tool_test pina_synth_tool_test.cc DEPS pina_ceres)
  target_compile_definitions(tests_pina_synth_tool_test PRIVATE
    PINA_SYNTH_BINARY="$<TARGET_FILE:pina_synth>")
  add_dependencies(tests_pina_synth_tool_test pina_synth)
  set_tests_properties(tests_pina_synth_tool_test PROPERTIES LABELS integration)
endif()

# pina_animate end to end on a tiny avatar.
if(PINA_BUILD_TOOLS)
  pina_add_test(tests_animate_tool_test animate_tool_test.cc DEPS pina_ceres)
  target_compile_definitions(tests_animate_tool_test PRIVATE
    PINA_ANIMATE_BINARY="$<TARGET_FILE:pina_animate>")
  add_dependencies(tests_animate_tool_test pina_animate)
  set_tests_properties(tests_animate_tool_test PROPERTIES LABELS integration)
endif()

# pina_fit end to end: the body fit when no poses are given, invalid frames, bad input.
if(PINA_BUILD_TOOLS)
  pina_add_test(tests_fit_tool_test fit_tool_test.cc DEPS pina_ceres)
  target_compile_definitions(tests_fit_tool_test PRIVATE
    PINA_FIT_BINARY="$<TARGET_FILE:pina_fit>")
  add_dependencies(tests_fit_tool_test pina_fit)
  set_tests_properties(tests_fit_tool_test PROPERTIES LABELS integration)
endif()
