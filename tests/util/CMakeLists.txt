add_executable(util_test util_test.cc host_port_test.cc)
target_link_libraries(util_test PRIVATE lf_util GTest::gtest_main)
gtest_discover_tests(util_test)
