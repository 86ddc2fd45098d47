# Benchmarks (Google Benchmark; not part of ctest). IK: build with
#   cmake --build <build> --target twinpick_ik_bench && <build>/bench/twinpick_ik_bench
find_package(benchmark QUIET)
if(NOT benchmark_FOUND)
  message(STATUS "Google Benchmark not found (libbenchmark-dev): twinpick_ik_bench is not built")
  return()
endif()

add_executable(twinpick_ik_bench ik_bench.cc)
target_link_libraries(twinpick_ik_bench PRIVATE twinpick_control benchmark::benchmark
                      twinpick_warnings)
target_compile_definitions(twinpick_ik_bench PRIVATE TWINPICK_MODELS_DIR="${TWINPICK_MODELS_DIR}")

# perception pipelines on the rendered default scene: <build>/bench/twinpick_perception_bench
add_executable(twinpick_perception_bench perception_bench.cc)
target_link_libraries(twinpick_perception_bench PRIVATE twinpick_sim benchmark::benchmark
                      twinpick_warnings)
