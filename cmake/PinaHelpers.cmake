# pina_add_test(NAME SOURCES...) builds one gtest executable and registers it with ctest.
function(pina_add_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE pina_ceres pina_test_util
                        GTest::gtest_main)
  add_test(NAME ${name} COMMAND ${name})
endfunction()

# pina_module_tests(MODULE) adds every *_test.cc in the current folder as a test named
# MODULE/NAME, like COLMAP's "<module>/<name>" test names.
function(pina_module_tests module)
  if(NOT PINA_BUILD_TESTS)
    return()
  endif()
  file(GLOB tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
  foreach(test_source ${tests})
    get_filename_component(test_name ${test_source} NAME_WE)
    pina_add_test(${module}_${test_name} ${test_source})
    set_tests_properties(${module}_${test_name} PROPERTIES LABELS ${module})
  endforeach()
endfunction()

# pina_module_sources(OUT) lists the non-test *.cc files of the current folder.
function(pina_module_sources out)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
  list(FILTER sources EXCLUDE REGEX "_test\\.cc$")
  set(${out} ${sources} PARENT_SCOPE)
endfunction()
