# tests for sim/: one executable, each semantic rule its own test.
add_executable(test_sim test_kernel.cpp test_vcd.cpp test_random_model.cpp test_queue.cpp test_kind.cpp)
target_link_libraries(test_sim PRIVATE ercube_sim GTest::gtest GTest::gtest_main)
gtest_discover_tests(test_sim TEST_PREFIX "sim." DISCOVERY_TIMEOUT 30)
