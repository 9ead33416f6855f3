# One test executable per *_test.cc file in this directory (2SP: two_sphere*,
# SPP: spp*), each linked with every library the model parts use. Tools the
# tests run are passed as LFBUILD_PATH / LFTOOL_PATH.
file(GLOB LF_MODEL_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
foreach(src ${LF_MODEL_TESTS})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE lf_model lf_acquire lf_render lf_codec lf_geometry lf_util GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE LFBUILD_PATH="$<TARGET_FILE:lfbuild>" LFTOOL_PATH="$<TARGET_FILE:lftool>"
                             LF_MODEL_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data")
  add_dependencies(${name} lfbuild lftool)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endforeach()
