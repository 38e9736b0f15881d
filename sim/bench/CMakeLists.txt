# sim/bench: the token-ring benchmark, ercube kernel against SystemC 2.3 (when found).
add_executable(sim_ring_bench ring_bench.cpp)
target_link_libraries(sim_ring_bench PRIVATE ercube_sim)

find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(SYSTEMC IMPORTED_TARGET systemc)
endif()
if(SYSTEMC_FOUND)
  target_link_libraries(sim_ring_bench PRIVATE PkgConfig::SYSTEMC)
  # Debian builds libsystemc as C++17; its API-version symbol must match what we compile against.
  target_compile_definitions(sim_ring_bench PRIVATE ERCUBE_HAVE_SYSTEMC=1 SC_CPLUSPLUS=201703L)
  message(STATUS "sim_ring_bench: comparing against SystemC ${SYSTEMC_VERSION}")
else()
  message(STATUS "sim_ring_bench: SystemC not found, ercube only")
endif()
