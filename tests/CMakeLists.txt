# Tests mirror the source tree. Each folder adds its own executables with gtest_discover_tests.
# Long runs carry the ctest label "long" and are excluded from the default suite.
add_subdirectory(sim)
add_subdirectory(host)
add_subdirectory(rtl_model)
add_subdirectory(regress)
add_subdirectory(difftest)

# libFuzzer targets (docs/fuzzing.md): clang only, off by default; host/scripts/run_fuzzers.sh
# configures a separate build with -DERCUBE_FUZZ=ON and runs them.
option(ERCUBE_FUZZ "Build the libFuzzer targets in tests/fuzz (needs clang)" OFF)
if(ERCUBE_FUZZ)
  add_subdirectory(fuzz)
endif()
