# Integration tests (tools end to end, the installed CMake package) and shared test helpers.
add_library(pina_test_util STATIC test_util.cc)
target_link_libraries(pina_test_util PUBLIC pina_ceres_util Ceres::ceres GTest::gtest)
target_include_directories(pina_test_util PUBLIC ${PROJECT_SOURCE_DIR})
pina_project_warnings(pina_test_util)

add_test(NAME tests_package_consumer
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/package_consumer_test.sh
                 ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(tests_package_consumer PROPERTIES LABELS integration)

# pina_add_tool_test(NAME SOURCE TOOLS tool...): a gtest executable that runs
# the tools end to end (label "integration"). Each tool pina_foo is built first
# and its path is passed as the macro PINA_FOO_BINARY.
function(pina_add_tool_test name source)
  cmake_parse_arguments(ARG "" "" "TOOLS" ${ARGN})
  pina_add_test(${name} ${source} DEPS pina_ceres)
  foreach(tool ${ARG_TOOLS})
    string(TOUPPER ${tool} macro)
    target_compile_definitions(${name} PRIVATE
      ${macro}_BINARY="$<TARGET_FILE:${tool}>")
    add_dependencies(${name} ${tool})
  endforeach()
  set_tests_properties(${name} PROPERTIES LABELS integration)
endfunction()

if(PINA_BUILD_TOOLS)
  # pina_prepare on a generated sequence.
  pina_add_tool_test(tests_prepare_tool_test prepare_tool_test.cc
    TOOLS pina_prepare)
  # pina_eval and pina_bench.
  pina_add_tool_test(tests_eval_tool_test eval_tool_test.cc
    TOOLS pina_eval pina_bench)
  # pina_init on a generated sequence.
  pina_add_tool_test(tests_init_tool_test init_tool_test.cc TOOLS pina_init)
  # pina_synth: the written layout and bad flags.
  pina_add_tool_test(tests_pina_synth_tool_test pina_synth_tool_test.cc
    TOOLS pina_synth)
  # pina_animate on a tiny avatar.
  pina_add_tool_test(tests_animate_tool_test animate_tool_test.cc
    TOOLS pina_animate)
  # pina_export on a tiny avatar; reads the .glb back with tinygltf.
  pina_add_tool_test(tests_export_tool_test export_tool_test.cc
    TOOLS pina_export)
  target_link_libraries(tests_export_tool_test PRIVATE TinyGLTF::TinyGLTF)
  # pina_fit: the body fit when no poses are given, invalid frames, bad input.
  pina_add_tool_test(tests_fit_tool_test fit_tool_test.cc TOOLS pina_fit)
endif()
