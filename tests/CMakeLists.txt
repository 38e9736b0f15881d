# Tests mirror the source tree. Each folder adds its own executables with gtest_discover_tests.
# Long runs carry the ctest label "long" and are excluded from the default suite.
add_subdirectory(sim)
add_subdirectory(host)
add_subdirectory(rtl_model)
add_subdirectory(regress)
