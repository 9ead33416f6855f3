add_executable(render_test image_io_test.cc metrics_test.cc)
target_link_libraries(render_test PRIVATE lf_render GTest::gtest_main)
gtest_discover_tests(render_test)

# SPP frames with reused buffers and the worker pool: bit-identical images.
add_executable(render_spp_reuse_test render_spp_reuse_test.cc)
target_link_libraries(render_spp_reuse_test PRIVATE lf_render lf_acquire lf_model GTest::gtest_main)
gtest_discover_tests(render_spp_reuse_test)
