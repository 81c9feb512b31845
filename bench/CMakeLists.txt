# Benchmarks (Google Benchmark): every bench/NAME_bench.cc becomes the executable NAME_bench.
find_package(benchmark REQUIRED)
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cc)
foreach(bench_source ${bench_sources})
  get_filename_component(bench ${bench_source} NAME_WE)
  add_executable(${bench} ${bench_source})
  target_link_libraries(${bench} PRIVATE pina_ceres benchmark::benchmark)
  pina_project_warnings(${bench})
endforeach()
