add_executable(codec_test model_file_test.cc vq_test.cc image_codec_test.cc stencil_predicted_test.cc)
target_link_libraries(codec_test PRIVATE lf_codec GTest::gtest_main)
gtest_discover_tests(codec_test)
