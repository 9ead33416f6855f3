add_executable(render_test image_io_test.cc metrics_test.cc)
target_link_libraries(render_test PRIVATE lf_render GTest::gtest_main)
gtest_discover_tests(render_test)
