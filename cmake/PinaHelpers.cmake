include(GNUInstallDirs)

# pina_add_module(NAME [DEPS targets...] [PRIVATE_DEPS targets...] [PRIVATE_INCLUDES dirs...]
#                  [TEST_DEPS targets...])
# Builds the non-test *.cc of the current folder into the shared library pina_ceres_NAME
# (exported as pina_ceres::NAME) and every NAME/*_test.cc into a ctest target NAME_FOO_test
# (linked with the library and TEST_DEPS, e.g. a module the tests use to make their data).
function(pina_add_module name)
  cmake_parse_arguments(ARG "" "" "DEPS;PRIVATE_DEPS;PRIVATE_INCLUDES;TEST_DEPS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
  list(FILTER sources EXCLUDE REGEX "_test\\.cc$")
  set(target pina_ceres_${name})
  if(sources)
    add_library(${target} SHARED ${sources})
    target_include_directories(${target} PUBLIC
      $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
      $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/pina>)
    target_link_libraries(${target} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
    target_include_directories(${target} SYSTEM PRIVATE ${ARG_PRIVATE_INCLUDES})
    if(PINA_NATIVE_ARCH)
      # PUBLIC: Eigen's fixed-size types change alignment with the instruction set, so
      # everything that shares them across a library boundary (tools, tests, downstream
      # projects through the exported targets) must be built with the same flag.
      target_compile_options(${target} PUBLIC -march=native)
      # Caveat: Debian's libceres is built for baseline x86-64, where Eigen allocates
      # with plain malloc; with AVX Eigen allocates aligned blocks with its own header.
      # Eigen heap objects must therefore never be allocated on one side and freed on
      # the other (ceres::GradientChecker::ProbeResults is one: tests use central
      # differences instead). Ceres' API otherwise passes raw pointers, which is safe.
    endif()
    pina_project_warnings(${target})
    set_target_properties(${target} PROPERTIES
      VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}
      INSTALL_RPATH "$ORIGIN")
  else()
    # A module with headers only.
    add_library(${target} INTERFACE)
    target_include_directories(${target} INTERFACE
      $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
      $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/pina>)
    target_link_libraries(${target} INTERFACE ${ARG_DEPS})
  endif()
  add_library(pina_ceres::${name} ALIAS ${target})
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${name})
  install(TARGETS ${target} EXPORT pina_ceresTargets
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  set_property(GLOBAL APPEND PROPERTY PINA_MODULE_TARGETS ${target})

  if(PINA_BUILD_TESTS)
    file(GLOB tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
    foreach(test_source ${tests})
      get_filename_component(test_name ${test_source} NAME_WE)
      pina_add_test(${name}_${test_name} ${test_source} DEPS ${target} ${ARG_TEST_DEPS})
      set_tests_properties(${name}_${test_name} PROPERTIES LABELS ${name})
    endforeach()
  endif()
endfunction()

# pina_add_test(NAME SOURCES... [DEPS targets...]): one gtest executable, one ctest test.
function(pina_add_test name)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  add_executable(${name} ${ARG_UNPARSED_ARGUMENTS})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} pina_test_util GTest::gtest_main)
  pina_project_warnings(${name})
  add_test(NAME ${name} COMMAND ${name})
endfunction()

# pina_project_warnings(TARGET): the warnings of the project's own code, for every
# target built from it (modules, tests, tools, benchmarks, examples), and -Werror
# with PINA_WERROR (.ci/run turns it on, so that CI fails on a new warning). The
# third-party headers (Eigen, Ceres, glog, gflags, PCL, OpenCV, GoogleTest) are
# SYSTEM includes (imported targets, or a module's SYSTEM PRIVATE_INCLUDES) and
# report nothing.
#
# One narrow suppression, -Wno-init-self: GCC 12's AVX-512 intrinsics make undefined
# vectors by self-initialisation (`__m256d __Y = __Y;`, _mm256_undefined_pd in
# avxintrin.h), and where Eigen's packet code inlines them into ours GCC reports
# them as -Wmaybe-uninitialized / -Wuninitialized (348 of the build's 355 warnings
# with -march=native on this AVX-512 machine; GCC bug 105593, fixed in GCC 13).
# -Wno-init-self only stops counting a variable initialised with itself as
# uninitialised; every other use of an uninitialised value is still reported.
function(pina_project_warnings target)
  target_compile_options(${target} PRIVATE
    -Wall -Wextra -Wno-unused-parameter -Wno-init-self)
  if(PINA_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()
