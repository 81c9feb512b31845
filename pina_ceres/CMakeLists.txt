# The pina_ceres library. Modules, bottom to top (a module uses only those before it):
#   util -> io -> geometry -> body -> data -> (field -> deform -> fit -> eval, later)
# cost_functions/ (top level) is compiled into the same library.
set(PINA_MODULES util io geometry body data)

set(PINA_LIBRARY_SOURCES)
foreach(module ${PINA_MODULES})
  add_subdirectory(${module})
  list(APPEND PINA_LIBRARY_SOURCES ${PINA_${module}_SOURCES})
endforeach()
file(GLOB cost_function_sources CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/cost_functions/*.cc)
list(FILTER cost_function_sources EXCLUDE REGEX "_test\\.cc$")

add_library(pina_ceres SHARED ${PINA_LIBRARY_SOURCES} ${cost_function_sources})
add_library(pina_ceres::pina_ceres ALIAS pina_ceres)
target_include_directories(pina_ceres PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/pina>)
target_link_libraries(pina_ceres
  PUBLIC Eigen3::Eigen Ceres::ceres glog::glog gflags OpenMP::OpenMP_CXX
  PRIVATE ${OpenCV_LIBS} ${PINA_PCL_FLANN_LIBRARIES} ZLIB::ZLIB)
target_include_directories(pina_ceres SYSTEM PRIVATE ${PCL_INCLUDE_DIRS} ${OpenCV_INCLUDE_DIRS}
  ${PINA_FLANN_INCLUDE_DIR})
if(PINA_NATIVE_ARCH)
  target_compile_options(pina_ceres PRIVATE -march=native)
endif()
target_compile_options(pina_ceres PRIVATE -Wall -Wextra -Wno-unused-parameter)
set_target_properties(pina_ceres PROPERTIES
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}
  EXPORT_NAME pina_ceres)

include(GNUInstallDirs)
install(TARGETS pina_ceres EXPORT pina_ceresTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# Headers keep their in-tree paths: #include "pina_ceres/body/body_model.h".
install(DIRECTORY ${PROJECT_SOURCE_DIR}/pina_ceres ${PROJECT_SOURCE_DIR}/cost_functions
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/pina
  FILES_MATCHING PATTERN "*.h" PATTERN "*_test*" EXCLUDE)

