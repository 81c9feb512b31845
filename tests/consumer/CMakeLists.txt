# A tiny downstream project: proves the installed package works with find_package.
cmake_minimum_required(VERSION 3.25)
project(pina_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(pina_ceres REQUIRED)
add_executable(pina_consumer main.cc)
target_link_libraries(pina_consumer PRIVATE pina_ceres::pina_ceres)
