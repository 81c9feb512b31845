# Integration tests (tools end to end, the installed CMake package) and shared test helpers.
add_library(pina_test_util STATIC test_util.cc)
target_link_libraries(pina_test_util PUBLIC pina_util GTest::gtest)
target_include_directories(pina_test_util PUBLIC ${PROJECT_SOURCE_DIR})
