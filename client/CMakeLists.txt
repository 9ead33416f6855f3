# lf_client: connection, handshake, subscribe with resume, and the partial
# model renderers read while more arrives. lfview and lfload live in
# subdirectories.
add_library(lf_client STATIC lib/connection.cc lib/partial_model.cc lib/stream_client.cc)
target_include_directories(lf_client PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/lightfield>)
target_link_libraries(lf_client PUBLIC lf_protocol lf_codec lf_util OpenSSL::SSL OpenSSL::Crypto Threads::Threads
  PRIVATE $<BUILD_INTERFACE:lf_warnings>)

add_subdirectory(lfview)
add_subdirectory(lfload)
