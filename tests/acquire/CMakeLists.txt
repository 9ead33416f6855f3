add_executable(acquire_test scene_test.cc tracer_test.cc)
target_link_libraries(acquire_test PRIVATE lf_acquire lf_render GTest::gtest_main)
gtest_discover_tests(acquire_test)

# The sharded build's part format (common/acquire/build_part.h).
add_executable(build_part_test build_part_test.cc)
target_link_libraries(build_part_test PRIVATE lf_acquire GTest::gtest_main)
target_include_directories(build_part_test PRIVATE ${PROJECT_SOURCE_DIR})
gtest_discover_tests(build_part_test)
