# pina_ceres: personalized implicit neural avatars from one RGB-D video, on Ceres Solver.
cmake_minimum_required(VERSION 3.25)
project(pina_ceres VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")

option(PINA_NATIVE_ARCH "Build hot loops with -march=native (off for portable packages)" ON)
option(PINA_BUILD_TESTS "Build the unit and integration tests" ON)
option(PINA_BUILD_TOOLS "Build the command-line tools" ON)
option(PINA_BUILD_BENCHMARKS "Build the Google Benchmark programs in bench/" ON)
option(PINA_WERROR "Warnings in the project's own code are errors (.ci/run turns it on)" OFF)

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(PinaDependencies)
include(PinaHelpers)
if(PINA_BUILD_TESTS)
  enable_testing()
endif()

add_subdirectory(pina_ceres)
add_subdirectory(cost_functions)
get_property(pina_module_targets GLOBAL PROPERTY PINA_MODULE_TARGETS)
target_link_libraries(pina_ceres INTERFACE ${pina_module_targets})
if(PINA_BUILD_TOOLS)
  add_subdirectory(tools)
  add_subdirectory(examples)
endif()
if(PINA_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(PINA_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()

# Installation and the exported CMake package: find_package(pina_ceres).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
install(EXPORT pina_ceresTargets
        NAMESPACE pina_ceres::
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/pina_ceres)
configure_package_config_file(cmake/pina_ceresConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/pina_ceresConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/pina_ceres)
write_basic_package_version_file(
  ${CMAKE_CURRENT_BINARY_DIR}/pina_ceresConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/pina_ceresConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/pina_ceresConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/pina_ceres)
