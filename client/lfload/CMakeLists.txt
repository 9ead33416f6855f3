# lfload: the load-testing tool. lfload_lib holds everything but main.cc so the
# tests can use its parsers; load_runner.cc is the only Asio translation unit.
add_library(lfload_lib STATIC chunk_peek.cc server_probe.cc load_runner.cc load_report.cc)
target_include_directories(lfload_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lfload_lib PUBLIC lf_protocol lf_codec lf_util Threads::Threads PRIVATE lf_warnings)
lf_use_asio(lfload_lib)

add_executable(lfload main.cc)
target_link_libraries(lfload PRIVATE lfload_lib lf_warnings)
