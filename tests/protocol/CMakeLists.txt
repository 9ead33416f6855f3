add_executable(protocol_test framing_test.cc validate_test.cc)
target_link_libraries(protocol_test PRIVATE lf_protocol GTest::gtest_main)
gtest_discover_tests(protocol_test)
