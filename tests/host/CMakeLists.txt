# tests for host/, one folder per room of host/: every tests/host/<room>/test_*.cpp goes into one
# executable, except the golden library's own test, which links ercube_golden alone.
file(GLOB_RECURSE ERCUBE_HOST_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/test_*.cpp)
set(ERCUBE_GOLDEN_ALONE_TEST ${CMAKE_CURRENT_SOURCE_DIR}/golden/test_golden_library.cpp)
list(REMOVE_ITEM ERCUBE_HOST_TESTS ${ERCUBE_GOLDEN_ALONE_TEST})
add_executable(test_host ${ERCUBE_HOST_TESTS})
target_link_libraries(test_host PRIVATE ercube_host GTest::gtest GTest::gtest_main)
target_compile_definitions(test_host PRIVATE ERCUBE_BINARY="$<TARGET_FILE:ercube>"
                           ERCUBE_SOURCE_DIR="${ERCUBE_ROOT}")
add_dependencies(test_host ercube)
gtest_discover_tests(test_host TEST_PREFIX "host." DISCOVERY_TIMEOUT 60)

# The golden model renders a frame with nothing of ercube but its own library: a call into the
# scene parser, the image I/O, the array or anything else compiled into ercube_host fails to link here
# (header-only code, such as Error and the thread team, is not a link dependency).
add_executable(test_golden_library ${ERCUBE_GOLDEN_ALONE_TEST})
target_link_libraries(test_golden_library PRIVATE ercube_golden GTest::gtest GTest::gtest_main)
gtest_discover_tests(test_golden_library TEST_PREFIX "golden_library." DISCOVERY_TIMEOUT 60)
