# lf_protocol: the wire schema (lfproto.proto), framing and message validation.
# protobuf_generate puts the .proto's own directory first on protoc's path, so
# the generated files land directly in PROTOC_OUT_DIR: <build>/protocol gives
# the include "protocol/lfproto.pb.h".
add_library(lf_protocol STATIC framing.cc validate.cc)
protobuf_generate(TARGET lf_protocol
  PROTOS ${CMAKE_CURRENT_SOURCE_DIR}/lfproto.proto
  IMPORT_DIRS ${PROJECT_SOURCE_DIR}
  PROTOC_OUT_DIR ${PROJECT_BINARY_DIR}/protocol)
target_include_directories(lf_protocol PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/lightfield>)
target_link_libraries(lf_protocol PUBLIC lf_util protobuf::libprotobuf PRIVATE $<BUILD_INTERFACE:lf_warnings>)
