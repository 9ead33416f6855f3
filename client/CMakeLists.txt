# lf_client: connection, handshake, subscribe with resume, and the partial
# model renderers read while more arrives. lfview and lfload (their own
# issues) live in subdirectories and are added when they exist.
add_library(lf_client STATIC lib/connection.cc lib/partial_model.cc lib/stream_client.cc)
target_include_directories(lf_client PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/lightfield>)
target_link_libraries(lf_client PUBLIC lf_protocol lf_codec lf_util OpenSSL::SSL OpenSSL::Crypto Threads::Threads)

foreach(sub lfview lfload)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
  endif()
endforeach()
