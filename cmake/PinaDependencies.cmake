# All dependencies come from Debian 12 packages (see scripts/install_deps.sh).
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Ceres REQUIRED)
find_package(glog REQUIRED)
find_package(gflags REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgcodecs imgproc)
# PCL and FLANN: PCL's imported targets drag in VTK/HDF5/MPI link flags that Debian's
# packages do not resolve, so link the two PCL libraries we use directly (their own
# runtime dependencies come with them) and use FLANN's header-only C++ API.
find_package(PCL 1.12 REQUIRED COMPONENTS common filters)
find_library(PINA_PCL_COMMON_LIBRARY pcl_common REQUIRED)
find_library(PINA_PCL_FILTERS_LIBRARY pcl_filters REQUIRED)
find_path(PINA_FLANN_INCLUDE_DIR flann/flann.hpp REQUIRED)
find_library(PINA_LZ4_LIBRARY lz4 REQUIRED)
set(PINA_PCL_FLANN_LIBRARIES ${PINA_PCL_FILTERS_LIBRARY} ${PINA_PCL_COMMON_LIBRARY}
    ${PINA_LZ4_LIBRARY})
find_package(ZLIB REQUIRED)
# Debian's libtinygltf-dev: tinygltf built as a shared library (its JSON and
# image dependencies are inside it), used privately by the fit module.
find_package(TinyGLTF REQUIRED)
find_package(OpenMP REQUIRED)
if(PINA_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
