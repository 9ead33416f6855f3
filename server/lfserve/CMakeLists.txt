# lfserve: the streaming daemon. Everything but main.cc is the library
# lfserve_lib so tests can use the scheduler, config and model store directly.
# The Asio/Beast translation units share one precompiled header.
add_library(lfserve_lib STATIC
  config.cc model_store.cc scheduler.cc view_priority.cc view_priority_geometry.cc stream_start_frame.cc
  metrics.cc session_registry.cc session_gate.cc
  transport.cc frame_reader.cc session.cc server.cc metrics_server.cc)
target_include_directories(lfserve_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lfserve_lib PUBLIC lf_protocol lf_codec lf_geometry lf_util glm::glm
  OpenSSL::SSL OpenSSL::Crypto PRIVATE lf_warnings PkgConfig::TOMLPP)
lf_use_asio(lfserve_lib)
target_link_libraries(lfserve_lib PUBLIC Boost::headers Threads::Threads)
target_precompile_headers(lfserve_lib PRIVATE
  $<$<COMPILE_LANGUAGE:CXX>:${CMAKE_CURRENT_SOURCE_DIR}/asio_pch.h>)

add_executable(lfserve main.cc)
target_link_libraries(lfserve PRIVATE lfserve_lib lf_warnings)
