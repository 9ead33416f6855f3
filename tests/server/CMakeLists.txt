# Helpers shared with tests/client: synthetic models and a real lfserve process.
add_library(lf_serve_test_support STATIC test_support.cc)
target_link_libraries(lf_serve_test_support PUBLIC lfserve_lib lf_protocol lf_codec lf_geometry lf_util)
target_include_directories(lf_serve_test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(lf_serve_test_support PRIVATE LFSERVE_PATH="$<TARGET_FILE:lfserve>")
add_dependencies(lf_serve_test_support lfserve)

# Unit tests of the server's pieces (no sockets).
add_executable(lfserve_unit_test scheduler_test.cc config_test.cc model_store_test.cc view_priority_test.cc
  newcomer_mark_test.cc stream_start_frame_test.cc session_gate_test.cc)
target_link_libraries(lfserve_unit_test PRIVATE lfserve_lib lf_serve_test_support GTest::gtest_main)
gtest_discover_tests(lfserve_unit_test)

# Against a real lfserve process: bad input, limits, timeouts, metrics, reload, TLS, shutdown.
add_executable(lfserve_process_test process_test.cc newcomer_test.cc hardening_test.cc)
target_link_libraries(lfserve_process_test PRIVATE lf_client lf_serve_test_support GTest::gtest_main)
gtest_discover_tests(lfserve_process_test DISCOVERY_TIMEOUT 30)
target_compile_definitions(lfserve_process_test PRIVATE LFSERVE_PATH="$<TARGET_FILE:lfserve>")

# A raw-socket client written from protocol/README.md against a real lfserve:
# how much goes out in the old order after a ViewUpdate or Cancel, coalescing.
add_executable(lfserve_view_order_test view_order_test.cc)
target_link_libraries(lfserve_view_order_test PRIVATE lfserve_lib lf_client lf_serve_test_support GTest::gtest_main)
gtest_discover_tests(lfserve_view_order_test DISCOVERY_TIMEOUT 30)

# A measuring tool, not a test: a bystander's stream time alone and during a ViewUpdate flood.
add_executable(lfserve_view_flood view_flood_main.cc)
target_link_libraries(lfserve_view_flood PRIVATE lf_client lf_serve_test_support)
