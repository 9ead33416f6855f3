# Tests of the viewer (lfview). The integration tests start a real lfserve and
# run the lfview binary; they are added only when those targets exist.
if(TARGET lf_view_core)
  add_executable(lfview_core_test lfview_controller_test.cc lfview_core_test.cc)
  target_link_libraries(lfview_core_test PRIVATE lf_view_core GTest::gtest_main)
  gtest_discover_tests(lfview_core_test)
endif()
