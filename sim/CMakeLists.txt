# sim/: the cycle-based simulation kernel. Knows nothing of volumes.
add_library(ercube_sim STATIC kernel.cpp kind.cpp stats.cpp vcd.cpp)
target_include_directories(ercube_sim PUBLIC ${ERCUBE_ROOT})
target_link_libraries(ercube_sim PUBLIC nlohmann_json::nlohmann_json)
target_compile_features(ercube_sim PUBLIC cxx_std_20)

if(ERCUBE_BUILD_BENCH)
  add_subdirectory(bench)
endif()
