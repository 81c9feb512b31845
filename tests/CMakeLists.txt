# Integration tests (tools end to end, the installed CMake package) and shared test helpers.
add_library(pina_test_util STATIC test_util.cc)
target_link_libraries(pina_test_util PUBLIC pina_util GTest::gtest)
target_include_directories(pina_test_util PUBLIC ${PROJECT_SOURCE_DIR})

add_test(NAME tests_package_consumer
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/package_consumer_test.sh
                 ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(tests_package_consumer PROPERTIES LABELS integration)
