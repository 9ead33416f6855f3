add_executable(geometry_test patch_id_test.cc sphere_test.cc locator_test.cc ray_sphere_test.cc patch_map_test.cc
               shared_locator_test.cc)
target_link_libraries(geometry_test PRIVATE lf_geometry GTest::gtest_main)
gtest_discover_tests(geometry_test)
