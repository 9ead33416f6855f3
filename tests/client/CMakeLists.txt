# The client library against a real lfserve: order, byte identity, resume, view priority.
add_executable(client_test stream_test.cc partial_model_test.cc hostile_server_test.cc)
target_link_libraries(client_test PRIVATE lf_client lf_serve_test_support lfserve_lib zstd::libzstd_shared GTest::gtest_main)
gtest_discover_tests(client_test DISCOVERY_TIMEOUT 30)

# A measuring tool, not a test: loopback throughput and connect-to-level-0 time.
add_executable(client_throughput throughput_main.cc)
target_link_libraries(client_throughput PRIVATE lf_client lf_serve_test_support)
