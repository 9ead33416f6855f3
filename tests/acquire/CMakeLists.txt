add_executable(acquire_test scene_test.cc tracer_test.cc)
target_link_libraries(acquire_test PRIVATE lf_acquire lf_render GTest::gtest_main)
gtest_discover_tests(acquire_test)
