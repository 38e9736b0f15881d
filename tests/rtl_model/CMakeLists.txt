# tests for rtl_model/: every tests/rtl_model/test_*.cpp goes into one executable. The exhaustive
# bit-exact matrix is compiled in too but only runs with ERCUBE_LONG=1, as the ctest test
# rtl_long.exhaustive carrying the label "long" (ctest -L long).
file(GLOB ERCUBE_RTL_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
add_executable(test_rtl ${ERCUBE_RTL_TESTS})
target_link_libraries(test_rtl PRIVATE ercube_host GTest::gtest GTest::gtest_main)
gtest_discover_tests(test_rtl TEST_PREFIX "rtl." DISCOVERY_TIMEOUT 120 TEST_FILTER "-*Long*")
add_test(NAME rtl_long.exhaustive COMMAND test_rtl --gtest_filter=*Long*)
set_tests_properties(rtl_long.exhaustive PROPERTIES LABELS long ENVIRONMENT ERCUBE_LONG=1 TIMEOUT 3600)
