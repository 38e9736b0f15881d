# tests for host/: every tests/host/test_*.cpp goes into one executable.
file(GLOB ERCUBE_HOST_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
add_executable(test_host ${ERCUBE_HOST_TESTS})
target_link_libraries(test_host PRIVATE ercube_host GTest::gtest GTest::gtest_main)
target_compile_definitions(test_host PRIVATE ERCUBE_BINARY="$<TARGET_FILE:ercube>"
                           ERCUBE_SOURCE_DIR="${ERCUBE_ROOT}")
add_dependencies(test_host ercube)
gtest_discover_tests(test_host TEST_PREFIX "host." DISCOVERY_TIMEOUT 60)
