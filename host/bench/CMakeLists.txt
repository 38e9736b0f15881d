# host/bench: Google Benchmark microbenchmarks of the golden model and the array on N³ checker
# scenes (the figures of docs/performance.md come from `ercube bench`, which also measures memory).
find_package(benchmark QUIET)
if(benchmark_FOUND)
  add_executable(host_render_bench render_bench.cpp)
  target_link_libraries(host_render_bench PRIVATE ercube_host benchmark::benchmark)
else()
  message(STATUS "host_render_bench: Google Benchmark not found, not built")
endif()
